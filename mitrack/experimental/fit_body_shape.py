"""Fit the tracking body's ellipsoids to a tracked run's images (experimental).

    python -m mitrack.experimental.fit_body_shape DATASET RUN --out BODY.toml [--frames 0,2,4]
        [--free widths,lengths,offsets] [--iterations 20] [--prior-weight 1e-6]
        [--at-truth | --flight] [--json FILE]

Starts from the poses in ``RUN/track.csv`` (or, with ``--at-truth``, holds the dataset's
true poses; with ``--flight``, starts from ``RUN/track-flight.csv`` and moves the airborne
fields' translations together along the flight parabola), fits the shape variables of
:mod:`mitrack.experimental.customise` with the tracker's default final-scale score, and
writes the body file. With a truth file it prints how the jointly fitted poses moved against
the truth (pelvis in mm, angles in deg), the check that matters: a lower score alone does not
mean a better body. ``tools/fit_body_shape.py`` runs the same :func:`main`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..data.dataset import Dataset
from ..io.files import atomic_write_text, read_table_csv
from ..io.toml import InputError
from ..render import backend
from ..track.run import TrackConfig, Tracker
from . import customise

SHOWN = ("pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "l_thigh_elevation")


def tracked_poses(path: Path, V) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Frames, times (s) and poses (internal units) of a ``track.csv``-like file."""
    header, rows = read_table_csv(path)
    cols = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in V]]
    absent = [c for c in cols if c not in header]
    if absent or not rows:
        raise InputError(f"{path}: " + (f"missing column {absent[0]!r}" if absent else "no rows"))
    try:
        num = np.array([[float(r[c]) for c in cols] for r in rows])
    except ValueError as e:
        raise InputError(f"{path}: a value is not a number ({e})") from None
    Q = V.from_display(num[:, 2:])
    return [int(f) for f in num[:, 0]], num[:, 1], Q


def _fail(message: str) -> int:
    print(f"fit_body_shape: {message}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("run", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="body file to write")
    ap.add_argument("--frames", default="", help="comma-separated fields (default: every tracked one)")
    ap.add_argument("--free", default="widths,lengths,offsets")
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--prior-weight", type=float, default=1e-6)
    how = ap.add_mutually_exclusive_group()
    how.add_argument("--at-truth", action="store_true", help="hold the true poses; fit the shape only")
    how.add_argument("--flight", action="store_true", help="start from track-flight.csv, translations on a parabola")
    ap.add_argument("--json", type=Path, help="write the per-field pose errors before/after")
    a = ap.parse_args(argv)
    backend.init()
    try:
        ds = Dataset.load(a.dataset)
        start_file = a.run / ("track-flight.csv" if a.flight else "track.csv")
        tr = Tracker(ds, TrackConfig(save_images=False), log=lambda s: None)
        frames, times, Q = tracked_poses(start_file, tr.V)
    except InputError as e:
        return _fail(str(e))
    V = tr.V
    if a.frames:
        try:
            wanted = [int(f) for f in a.frames.split(",")]
        except ValueError:
            return _fail(f"--frames: {a.frames!r} is not a comma-separated list of frame numbers")
        missing = sorted(set(wanted) - set(frames))
        if missing:
            return _fail(f"--frames: {a.run}: frames {missing} were not tracked (tracked: {frames[0]}-{frames[-1]})")
        keep = [frames.index(f) for f in wanted]
        frames, times, Q = wanted, times[keep], Q[keep]
    free = tuple(a.free.split(","))
    if set(free) - set(customise.FREE_KINDS):
        return _fail(f"--free: {a.free!r}: choose from {','.join(customise.FREE_KINDS)}")
    truth = None
    if ds.has_truth:
        t = ds.truth()
        truth = np.array([t.q[list(t.frames).index(f)] for f in frames])
    if a.at_truth and truth is None:
        return _fail(f"--at-truth: {a.dataset}: the dataset has no truth file (dataset.truth)")
    start = truth if a.at_truth else Q
    fit = customise.fit_shape(tr, frames, start, iterations=a.iterations, prior_weight=a.prior_weight,
                              free=free, fit_poses=not a.at_truth,
                              times=times if a.flight else None)  # fmt: skip
    shape = customise.ShapeModel(tr.body, tr.scene(tr.config.render.scale).measured_mesh)
    customise.write_body(ds.body_path, shape, fit.theta, a.out,
                         note=f"Fitted to {a.dataset.name} fields {frames[0]}-{frames[-1]}.")  # fmt: skip
    print(f"score {fit.score_start:.6f} -> {fit.score_end:.6f} in {fit.seconds:.0f} s; wrote {a.out}")
    report = {"frames": frames, "score_start": fit.score_start, "score_end": fit.score_end, "errors": {}}
    if truth is not None:
        for name in SHOWN:
            i = V.indices([name])[0]
            f = 1000.0 if not V.variables[i].is_angle else 180.0 / np.pi
            before, after = (Q[:, i] - truth[:, i]) * f, (fit.poses[:, i] - truth[:, i]) * f
            report["errors"][name] = {"before": before.round(2).tolist(), "after": after.round(2).tolist()}
            print(f"{name:18s} {V.variables[i].display_unit:3s} before {np.round(before, 1)}\n"
                  f"{'':22s} after  {np.round(after, 1)}")  # fmt: skip
    names = [e.name for e in tr.body.ellipsoids]
    for e in np.argsort(-np.abs(fit.theta[:, :3]).max(1))[:8]:
        ratio = np.round(np.exp(fit.theta[e, :3]), 2)
        print(f"  {names[e]:22s} semi-axes x{ratio} offset {1000 * fit.theta[e, 3]:+.1f} mm")
    if a.json:
        atomic_write_text(a.json, json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
