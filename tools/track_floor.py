#!/usr/bin/env python3
"""The tracker's floor: where the final-scale pass ends when it starts at the truth pose.

For every frame of a synthetic dataset, the tracker's last joint pass (gradient steps,
valley line searches and quadratic refinement at ``TrackConfig.scale``, the final
increments, bounds ``search_*`` around the truth) starts at the truth pose. Its end point
is where the score, the body model and the search's noise leave a perfect tracker: no
search can be expected to do better on average. The end point and the truth are also
scored at ``--check-spp`` (averaged over ``--seeds`` render seeds), and with ``--run`` so is
that run's result for the field, which tells a search that stopped short (the run's score
higher than the floor's) from a flat or biased score (the truth scoring higher than both).

    python tools/track_floor.py --dataset DIR [--run RUN] [--out track_floor.json]
        [--config TRACK.toml] [--frames 0,1,...] [--check-spp 32] [--seeds 2]

JSON: ``{"frames": [...], "variables": {NAME: {"unit", "error": [per frame], "mean", "rms",
"max_error"}}, "scores": {"truth": [...], "floor": [...], "run": [...]}}`` (errors in mm or
deg, end point minus truth).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--run", default=None, help="a tracking run whose track.csv is scored beside the floor")
    ap.add_argument("--out", default="track_floor.json")
    ap.add_argument("--config", default=None, help="a TOML with a [track] table over the defaults")
    ap.add_argument("--frames", default=None, help="comma-separated frames (default: all)")
    ap.add_argument("--check-spp", type=int, default=32, help="samples per pixel of the scores compared")
    ap.add_argument("--seeds", type=int, default=2, help="render seeds averaged in the scores compared")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    from mitrack.optimise import descent as opt
    from mitrack.io.toml import InputError
    from mitrack.data.dataset import Dataset
    from mitrack.track.run import TrackConfig, Tracker

    try:
        ds = Dataset.load(args.dataset)
        cfg = TrackConfig.from_file(args.config) if args.config else TrackConfig()
        tr = Tracker(ds, cfg, log=lambda *a: None)
        truth = ds.truth(tr.body)
    except InputError as e:
        print(f"track_floor.py: {e}", file=sys.stderr)
        return 2
    truth_frames = [int(f) for f in truth.frames]
    frames = [int(f) for f in args.frames.split(",")] if args.frames else [int(f) for f in ds.frames]
    missing = sorted(set(frames) - set(truth_frames))
    if missing:
        print(f"track_floor.py: --frames {missing} are not in {ds.root / ds.truth_file} (frames)", file=sys.stderr)
        return 2
    run_q = {}
    if args.run:
        path = Path(args.run) / "track.csv"
        if not path.is_file():
            print(f"track_floor.py: --run {args.run}: no track.csv there", file=sys.stderr)
            return 2
        with open(path, newline="") as fh:
            for n, row in enumerate(csv.DictReader(fh), start=2):  # the truth's columns, score, flag, SEs
                q = np.zeros(len(tr.V.variables))
                for i, v in enumerate(tr.V.variables):
                    col = f"{v.name}_{v.display_unit}"
                    try:
                        x = float(row[col])
                    except (KeyError, TypeError, ValueError):
                        print(f"track_floor.py: {path}: row {n}: column {col!r}: expected a number, got "
                              f"{row.get(col)!r}", file=sys.stderr)  # fmt: skip
                        return 2
                    q[i] = math.radians(x) if v.is_angle else x
                if not str(row.get("frame", "")).isdigit():
                    print(f"track_floor.py: {path}: row {n}: frame: expected an integer, got {row.get('frame')!r}",
                          file=sys.stderr)  # fmt: skip
                    return 2
                run_q[int(row["frame"])] = q
    idx = tr.tracked
    names = [tr.V.variables[i].name for i in idx]
    to_unit = np.array([math.degrees(1.0) if tr.V.variables[i].is_angle else 1000.0 for i in idx])
    errors, scores = [], {"truth": [], "floor": [], "run": []}
    # the tracker's last joint pass: its increments (0.5**p), iterations and rounds
    last_pass = max(len(cfg.joint_passes), 1)
    t0 = time.perf_counter()
    for frame in frames:
        qt = truth.q[truth_frames.index(frame)]
        tr.bake(qt)
        obj = tr.objective(frame, cfg.scale, None, qt)
        lo, hi = opt.bound_around(qt, tr.search, tr.lower, tr.upper)
        tr._hinv = None
        # the tracker's last fine pass (its increments, iterations and rounds) from the truth
        p = last_pass
        q, _ = tr._optimise(obj, qt.copy(), idx, 0.5**p, lo, hi, cfg.seed + 1009 * frame + 101 * p,
                            cfg.joint_iterations, cfg.refine_rounds, [], {},
                            {"pass": p, "stage": "floor", "scale": cfg.scale})  # fmt: skip
        # (Tracker._optimise: the joint pass itself, without the field's start estimate or pass 0)
        errors.append((q - qt)[idx] * to_unit)

        def check(x, obj=obj):
            return float(np.mean([obj.value(x, 7000 + s, args.check_spp) for s in range(args.seeds)]))

        scores["truth"].append(check(qt))
        scores["floor"].append(check(q))
        if frame in run_q:
            scores["run"].append(check(run_q[frame]))
        line = " ".join(f"{n} {e:+.2f}" for n, e in zip(names, errors[-1]))
        print(f"frame {frame}: {line}; score truth {scores['truth'][-1]:.5f} floor {scores['floor'][-1]:.5f}"
              + (f" run {scores['run'][-1]:.5f}" if frame in run_q else ""), flush=True)  # fmt: skip
    E = np.array(errors)
    out = {"dataset": str(Path(args.dataset)), "run": args.run, "frames": frames, "check_spp": args.check_spp,
           "seeds": args.seeds, "backend": backend.describe(), "seconds": time.perf_counter() - t0,
           "variables": {n: {"unit": "deg" if tr.V.variables[i].is_angle else "mm", "error": E[:, k].tolist(),
                             "mean": float(E[:, k].mean()), "rms": float(np.sqrt((E[:, k] ** 2).mean())),
                             "max_error": float(np.abs(E[:, k]).max())}
                         for k, (n, i) in enumerate(zip(names, idx))},
           "scores": scores}  # fmt: skip
    Path(args.out).write_text(json.dumps(out, indent=1))
    for n, v in out["variables"].items():
        print(f"{n:20s} floor rms {v['rms']:6.2f} mean {v['mean']:+6.2f} max {v['max_error']:6.2f} {v['unit']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
