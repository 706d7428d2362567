#!/usr/bin/env python3
"""The tracker's floor: where the final-scale pass ends when it starts at the truth pose.

For every frame of a synthetic dataset, the tracker's last joint pass (gradient steps,
valley step and quadratic refinement at ``track.render.scale``, the final increments, bounds
``track.start.search_*`` around the truth) starts at the truth pose
(:func:`mitrack.track.floor.track_floor`). Its end point
is where the score, the body model and the search's noise leave a perfect tracker: no
search can be expected to do better on average. The end point and the truth are also
scored at ``--check-spp`` (averaged over ``--seeds`` render seeds), and with ``--run`` so is
that run's result for the field, which tells a search that stopped short (the run's score
higher than the floor's) from a flat or biased score (the truth scoring higher than both).

    python tools/track_floor.py --dataset DIR [--run RUN [--line]] [--out track_floor.json]
        [--config TRACK.toml] [--frames 0,1,...] [--check-spp 32] [--seeds 2]

With ``--line`` the run's pose is also scored along the straight line to the truth (t = 0,
0.25, ..., 1.25 of the way) in a window made at the run's pose
(:func:`mitrack.track.floor.line_scores`): a line that descends all the way says the search
stopped in a flat valley; one that climbs first, that a barrier parts two minima.

JSON: ``{"frames": [...], "variables": {NAME: {"unit", "error": [per frame], "mean", "rms",
"max_error"}}, "scores": {"truth": [...], "floor": [...], "run": [...]}}`` (errors in mm or
deg, end point minus truth), with ``--line`` also ``"line": {"t": [...], "scores": [per frame,
one per t]}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--run", default=None, help="a tracking run whose track.csv is scored beside the floor")
    ap.add_argument("--out", default="track_floor.json")
    ap.add_argument("--config", default=None, help="a TOML with [track] tables over the defaults")
    ap.add_argument("--frames", default=None, help="comma-separated frames (default: all)")
    ap.add_argument("--check-spp", type=int, default=32, help="samples per pixel of the scores compared")
    ap.add_argument("--seeds", type=int, default=2, help="render seeds averaged in the scores compared")
    ap.add_argument("--line", action="store_true", help="with --run: scores on the line from its pose to the truth")
    args = ap.parse_args(argv)
    if args.line and not args.run:
        ap.error("--line needs --run (the line goes from the run's pose to the truth)")
    from mitrack.render import backend

    backend.init()
    from mitrack.data.dataset import Dataset
    from mitrack.io.toml import InputError
    from mitrack.track.floor import track_floor
    from mitrack.track.run import TrackConfig, Tracker

    try:
        ds = Dataset.load(args.dataset)
        cfg = TrackConfig.from_file(args.config) if args.config else TrackConfig()
        tr = Tracker(ds, cfg, log=lambda *a: None)
        frames = [int(f) for f in args.frames.split(",")] if args.frames else None
        result = track_floor(tr, frames, args.run, check_spp=args.check_spp, seeds=args.seeds,
                             log=lambda line: print(line, flush=True), line=args.line)  # fmt: skip
    except InputError as e:
        print(f"track_floor.py: {e}", file=sys.stderr)
        return 2
    out = {"dataset": str(Path(args.dataset)), "run": args.run, **result, "backend": backend.describe()}
    Path(args.out).write_text(json.dumps(out, indent=1))
    for n, v in out["variables"].items():
        print(f"{n:20s} floor rms {v['rms']:6.2f} mean {v['mean']:+6.2f} max {v['max_error']:6.2f} {v['unit']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
