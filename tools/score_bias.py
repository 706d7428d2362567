#!/usr/bin/env python3
"""Where the tracker's score has its minimum, moved from the truth pose one variable at a time.

For every frame of a synthetic dataset and every named variable, the fine-scale score
(``TrackConfig().render.scale``, the tracker's window region) is evaluated at the truth pose with
that variable offset by ``--offsets`` (mm for positions, deg for angles), averaged over
``--seeds`` render seeds (common random numbers across offsets), and a parabola through
them gives the score's minimum. A perfect model of the target's rendering puts it at 0;
the offset is the bias that no search can remove. Each integrator in ``--integrators``
is measured in turn (``studio``: every lamp exact plus unoccluded ambient light;
``studio_indirect``: the same plus one path-traced bounce, as the target's ``path``
render has; a ``+baked`` suffix bakes the body's indirect light at the truth pose,
``track.render.indirect_samples`` directions per vertex, default 64 here).

    python tools/score_bias.py --dataset DIR [--out score_bias.json]
        [--integrators studio,studio_indirect,studio+baked] [--indirect-samples 64]
        [--variables pelvis_ap,pelvis_lateral,pelvis_vertical]
        [--offsets -6,-4,-2,0,2,4,6] [--spp 16] [--seeds 2] [--frames 0,1,...]

JSON: ``{"integrators": {NAME: {"seconds_per_evaluation": s, "variables": {VAR: {"unit",
"minimum": [per frame], "mean": x, "rms": x}}}}}`` (minimum in mm or deg from the truth).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np


def parabola_vertex(x, y) -> float:
    """The abscissa of the least-squares parabola's vertex through ``(x, y)`` (nan if it
    opens downwards)."""
    a, b, _ = np.polyfit(x, y, 2)
    return float(-b / (2 * a)) if a > 0 else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--out", default="score_bias.json")
    ap.add_argument("--integrators", default="studio,studio_indirect,studio+baked")
    ap.add_argument("--indirect-samples", type=int, default=64, help="directions per vertex for +baked")
    ap.add_argument("--variables", default="pelvis_ap,pelvis_lateral,pelvis_vertical")
    ap.add_argument("--offsets", default="-6,-4,-2,0,2,4,6", help="mm for positions, deg for angles")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--frames", default=None, help="comma-separated frames (default: all)")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    from mitrack.data.dataset import Dataset
    from mitrack.track.run import TrackConfig, Tracker

    ds = Dataset.load(args.dataset)
    offsets = np.array([float(x) for x in args.offsets.split(",")])
    frames = [int(f) for f in args.frames.split(",")] if args.frames else [int(f) for f in ds.frames]
    truth_frames = [int(f) for f in ds.truth().frames]
    missing = sorted(set(frames) - set(truth_frames))
    if missing:
        print(f"score_bias.py: --frames {missing} are not in {ds.root / ds.truth_file} (frames)", file=sys.stderr)
        return 2
    out = {"dataset": str(Path(args.dataset)), "frames": frames, "offsets": offsets.tolist(), "spp": args.spp,
           "seeds": args.seeds, "backend": backend.describe(), "integrators": {}}  # fmt: skip
    for label in args.integrators.split(","):
        integrator, _, suffix = label.partition("+")
        samples = args.indirect_samples if suffix == "baked" else 0
        base = TrackConfig()
        render = replace(base.render, integrator=integrator, indirect_samples=samples)
        cfg = replace(base, render=render, save_images=False)
        tr = Tracker(ds, cfg, log=lambda *a: None)
        truth = ds.truth(tr.body)
        names = args.variables.split(",")
        idx = tr.V.indices(names)
        minima = {n: [] for n in names}
        n_eval, seconds = 0, 0.0
        for frame in frames:
            qt = truth.q[truth_frames.index(frame)]
            tr.bake(qt)
            obj = tr.objective(frame, cfg.render.scale, None, qt)
            for name, i in zip(names, idx):
                unit = 1.0 if tr.V.variables[i].is_angle else 1e-3
                step = np.radians(offsets) if tr.V.variables[i].is_angle else offsets * unit
                values = []
                for d in step:
                    q = qt.copy()
                    q[i] += d
                    t = time.perf_counter()
                    values.append(np.mean([obj.value(q, 9000 + s, args.spp) for s in range(args.seeds)]))
                    seconds += time.perf_counter() - t
                    n_eval += args.seeds
                minima[name].append(parabola_vertex(offsets, values))
            print(label, frame, " ".join(f"{n} {minima[n][-1]:+.2f}" for n in names), flush=True)
        out["integrators"][label] = {
            "seconds_per_evaluation": seconds / max(n_eval, 1),
            "variables": {n: {"unit": "deg" if tr.V.variables[i].is_angle else "mm", "minimum": minima[n],
                              "mean": float(np.nanmean(minima[n])),
                              "rms": float(np.sqrt(np.nanmean(np.square(minima[n]))))}
                          for n, i in zip(names, idx)},
        }  # fmt: skip
    Path(args.out).write_text(json.dumps(out, indent=1))
    for integrator, r in out["integrators"].items():
        print(integrator, " ".join(f"{n}: mean {v['mean']:+.2f} rms {v['rms']:.2f} {v['unit']}"
                                   for n, v in r["variables"].items()))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
