#!/usr/bin/env python3
"""Track the synthetic half-twist with both optimisers and write their figures as JSON.

``gradient`` (gradient direction + line search, then quadratic refinement) and ``stepping``
(the paper's derivative-free downhill stepping) run in the same process on the same
dataset: RMS and max error per variable (mm, deg), seconds, renders and score evaluations
per field, and (``flight_fit``) the pelvis errors after the flight fit (``track-flight.csv``).
With ``--seeds 0,1,2`` each optimiser runs once per render seed (``TrackConfig.seed``;
runs after the first are named ``NAME-seedK``) and ``spread`` gives each variable's
smallest, mean and largest RMS error over the seeds: where the score is flat (pelvis
height in the upright fields) the end point follows the noise, and one run is one sample.

    python tools/bench_track.py --out bench_track.json [--frames 11] [--dataset DIR] [--config TRACK.toml]
        [--optimizers gradient,stepping] [--seeds 0]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_track.json")
    ap.add_argument("--frames", type=int, default=11, help="frames to synthesise (without --dataset)")
    ap.add_argument("--dataset", default=None, help="existing half-twist dataset (default: synthesise one)")
    ap.add_argument("--optimizers", default="gradient,stepping")
    ap.add_argument("--config", default=None, help="a TOML with [track] tables over the defaults")
    ap.add_argument("--seeds", default="0", help="comma-separated render seeds (one run per optimiser and seed)")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    from mitrack.body.model import default_body_path
    from mitrack.data.dataset import Dataset
    from mitrack.data.synth import SynthSettings, synthesise
    from mitrack.io.toml import scenes_dir
    from mitrack.report.evaluate import evaluate
    from mitrack.report.machine import machine
    from mitrack.track.run import TrackConfig, track

    work = Path(tempfile.mkdtemp(prefix="mitrack-bench-"))
    data = Path(args.dataset) if args.dataset else work / "dataset"
    if not args.dataset:
        synthesise(
            "half-twist",
            scenes_dir() / "synthetic-3view.toml",
            data,
            body_track=default_body_path(),
            settings=SynthSettings(spp=32, scale=0.5),
            frames=(0, args.frames),
            progress=False,
        )
    ds = Dataset.load(data)
    out = {
        "dataset": str(data),
        "frames": len(ds.frames),
        "machine": machine(),
        "backend": backend.describe(),
        "runs": {},
    }
    seeds = [int(x) for x in args.seeds.split(",")]
    for name in args.optimizers.split(","):
        for k, seed in enumerate(seeds):
            base = TrackConfig.from_file(args.config) if args.config else TrackConfig()
            cfg = replace(base, optimizer=name, save_images=False, seed=base.seed + seed)
            key = name if k == 0 else f"{name}-seed{seed}"
            t = time.perf_counter()
            results = track(ds, work / f"run-{key}", cfg, progress=False)
            ev = evaluate(work / f"run-{key}", data / "truth.csv")
            out["runs"][key] = {
                "config": cfg.to_dict(),
                "wall_s": time.perf_counter() - t,
                "seconds_per_field": ev["seconds_per_frame"],
                "renders_per_field": ev["renders_per_frame"],
                "evaluations_per_field": sum(r.evaluations for r in results) / len(results),
                "variables": ev["variables"],
            }
            if "flight_fit" in ev:  # the airborne fields moved onto one mass-centre parabola
                out["runs"][key]["flight_fit"] = ev["flight_fit"]
            print(key, json.dumps({k: v for k, v in out["runs"][key].items() if k != "config"}, indent=1))
            Path(args.out).write_text(json.dumps(out, indent=2))
        if len(seeds) > 1:
            runs = [out["runs"][name if k == 0 else f"{name}-seed{s}"] for k, s in enumerate(seeds)]
            out.setdefault("spread", {})[name] = {
                v: {"unit": runs[0]["variables"][v]["unit"],
                    "rms_error": [min(r["variables"][v]["rms_error"] for r in runs),
                                  sum(r["variables"][v]["rms_error"] for r in runs) / len(runs),
                                  max(r["variables"][v]["rms_error"] for r in runs)]}
                for v in runs[0]["variables"]
            }  # fmt: skip
            Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
