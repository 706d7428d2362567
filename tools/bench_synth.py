"""Benchmark ``mitrack synth``: render time per frame and truth-vs-tracking silhouette IoU.

Example::

    python tools/bench_synth.py --motion half-twist --scene scenes/synthetic-3view.toml \\
        --spp 64 --frames 0:3 --out /tmp/bench_synth.json

Synthesises into a temporary folder (removed afterwards unless ``--keep DIR``) and writes a
JSON record: settings, backend, seconds per frame, IoU per frame and camera, mean and min.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--motion", default="half-twist")
    p.add_argument("--scene", default="scenes/synthetic-3view.toml")
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--scale", type=float, default=1.0)
    p.add_argument("--frames", default=None, metavar="FIRST:STOP")
    p.add_argument("--keep", default=None, metavar="DIR", help="synthesise here and keep it")
    p.add_argument("--out", default="bench_synth.json", metavar="RESULT.json")
    args = p.parse_args(argv)

    from mitrack.render import backend

    backend.init()
    from mitrack.data.synth import SynthSettings, parse_frames, synthesise
    from mitrack.io.files import atomic_write_text

    settings = SynthSettings(spp=args.spp, scale=args.scale)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or os.path.join(tmp, "ds")
        t0 = time.perf_counter()
        rep = synthesise(args.motion, args.scene, out, settings=settings,
                         frames=parse_frames(args.frames), progress=True)  # fmt: skip
        wall = time.perf_counter() - t0
    ds = rep.dataset
    record = {
        "motion": args.motion, "scene": args.scene, "spp": args.spp, "scale": args.scale,
        "frames": int(ds.n_frames), "cameras": list(ds.cameras),
        "image_size": list(ds.image_sizes[0]), "images_rendered": rep.rendered,
        "seconds_per_frame": rep.seconds_per_frame, "wall_s": wall,
        "iou_mean": float(rep.iou.mean()), "iou_min": float(rep.iou.min()),
        "iou_per_camera": dict(zip(ds.cameras, rep.iou.mean(0).tolist(), strict=True)),
        "iou": rep.iou.tolist(), "backend": backend.describe(),
        "cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
    }  # fmt: skip
    atomic_write_text(args.out, json.dumps(record, indent=1))
    print(json.dumps({k: record[k] for k in ("seconds_per_frame", "iou_mean", "iou_min")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
