#!/usr/bin/env python3
"""Track the synthetic half-twist with both optimisers and write their figures as JSON.

``gradient`` (gradient direction + line search, then quadratic refinement) and ``stepping``
(the paper's derivative-free downhill stepping) run in the same process on the same
dataset: RMS and max error per variable (mm, deg), seconds, renders and score evaluations
per field, and (``flight_fit``) the pelvis errors after the flight fit (``track-flight.csv``).

    python tools/bench_track.py --out bench_track.json [--frames 11] [--dataset DIR] [--config TRACK.toml]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_track.json")
    ap.add_argument("--frames", type=int, default=11, help="frames to synthesise (without --dataset)")
    ap.add_argument("--dataset", default=None, help="existing half-twist dataset (default: synthesise one)")
    ap.add_argument("--optimizers", default="gradient,stepping")
    ap.add_argument("--config", default=None, help="a TOML with a [track] table over the defaults")
    args = ap.parse_args(argv)
    from mitrack import backend

    backend.init()
    from mitrack.body import default_body_path
    from mitrack.config import scenes_dir
    from mitrack.dataset import Dataset
    from mitrack.evaluate import evaluate
    from mitrack.synth import SynthSettings, synthesise
    from mitrack.track import TrackConfig, track

    work = Path(tempfile.mkdtemp(prefix="mitrack-bench-"))
    data = Path(args.dataset) if args.dataset else work / "dataset"
    if not args.dataset:
        synthesise("half-twist", scenes_dir() / "synthetic-3view.toml", data, body_track=default_body_path(),
                   settings=SynthSettings(spp=32, scale=0.5), frames=(0, args.frames), progress=False)
    ds = Dataset.load(data)
    out = {"dataset": str(data), "frames": len(ds.frames), "backend": backend.describe(), "runs": {}}
    for name in args.optimizers.split(","):
        base = TrackConfig.from_file(args.config) if args.config else TrackConfig()
        cfg = replace(base, optimizer=name, save_images=False)
        t = time.perf_counter()
        results = track(ds, work / f"run-{name}", cfg, progress=False)
        ev = evaluate(work / f"run-{name}", data / "truth.csv")
        out["runs"][name] = {
            "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()},
            "wall_s": time.perf_counter() - t,
            "seconds_per_field": ev["seconds_per_frame"],
            "renders_per_field": ev["renders_per_frame"],
            "evaluations_per_field": sum(r.evaluations for r in results) / len(results),
            "variables": ev["variables"],
        }
        if "flight_fit" in ev:  # the airborne fields moved onto one mass-centre parabola
            out["runs"][name]["flight_fit"] = ev["flight_fit"]
        print(name, json.dumps({k: v for k, v in out["runs"][name].items() if k != "config"}, indent=1))
        Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
