"""The tracker's floor: where the last fine pass ends when it starts at the truth pose.

For every frame of a synthetic dataset, the tracker's last joint pass (gradient steps, valley
step and quadratic refinement at ``render.scale``, the last pass's increments, the search
bounds around the truth) starts at the truth pose (:func:`floor_pass`). Its end point is where
the score, the body model and the search's noise leave a perfect tracker. :func:`track_floor`
also scores the end point and the truth at a check sample count (averaged over render
seeds), and a run's result for the field, which tells a search that stopped short (the run
scoring higher than the floor) from a flat or biased score (the truth scoring higher than
both). Where the run scores higher, :func:`line_scores` tells the two kinds of search failure
apart: a line from the run's pose to the truth that descends all the way (the search stopped
in a flat valley) from one that climbs first (a barrier between two minima).
``tools/track_floor.py`` writes the result as JSON.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from .. import optimise as opt
from ..io.toml import InputError
from .config import JointPass
from .phases import FieldState

__all__ = ["floor_pass", "line_scores", "read_run_poses", "track_floor"]

#: Points of :func:`line_scores`' line, as fractions of the way from the run's pose to the truth.
LINE_STEPS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25)


def read_run_poses(run, variables) -> dict:
    """Poses of a tracking run's ``track.csv`` (the truth's columns, display units) by frame,
    internal units; a missing file or a bad cell is an :class:`InputError`."""
    path = Path(run) / "track.csv"
    if not path.is_file():
        raise InputError(f"{run}: no track.csv there")
    poses = {}
    with open(path, newline="") as fh:
        for n, row in enumerate(csv.DictReader(fh), start=2):  # the truth's columns, score, flag, SEs
            q = np.zeros(len(variables.variables))
            for i, v in enumerate(variables.variables):
                col = f"{v.name}_{v.display_unit}"
                try:
                    x = float(row[col])
                except (KeyError, TypeError, ValueError):
                    raise InputError(f"{path}: row {n}: column {col!r}: expected a number, got "
                                     f"{row.get(col)!r}") from None  # fmt: skip
                q[i] = math.radians(x) if v.is_angle else x
            if not str(row.get("frame", "")).isdigit():
                raise InputError(f"{path}: row {n}: frame: expected an integer, got {row.get('frame')!r}")
            poses[int(row["frame"])] = q
    return poses


def floor_pass(tracker, frame: int, q_truth: np.ndarray):
    """The tracker's last fine pass (its number's increments, ``fine.iterations``,
    ``refine.rounds``, its seed) from ``q_truth`` in ``frame``'s view made there, without the
    field's start estimate or pass 0, and without the motion prior (its reference would be
    the truth itself).

    Returns the end pose (shape (n,), internal units) and the pass's objective.
    """
    cfg = tracker.config
    tracker.bake(q_truth)
    obj = tracker.objective(frame, cfg.render.scale, None, q_truth)
    lo, hi = opt.bound_around(q_truth, tracker.search, tracker.lower, tracker.upper)
    state = FieldState(0, frame, [], cfg.seed + 1009 * frame, q_truth, lo, hi)
    p = max(len(cfg.joint_passes), 1)
    last = JointPass(p, cfg.render.scale, cfg.fine.iterations, cfg.refine.rounds)
    return tracker.passes.run(state, obj, q_truth.copy(), last, state.seed + 101 * p, stage="floor"), obj


def line_scores(tracker, frame: int, q_from: np.ndarray, q_to: np.ndarray, ts=LINE_STEPS, check_spp: int = 32,
                seeds: int = 2) -> list:  # fmt: skip
    """Scores along the straight line ``q_from + t (q_to - q_from)`` for each ``t`` of ``ts``,
    in ``frame``'s window at ``render.scale`` made (and its indirect light baked) at
    ``q_from``, as a field's fine pass would see it started there; each the mean over
    ``seeds`` render seeds at ``check_spp``. Only the tracked variables move (the others keep
    ``q_from``'s values)."""
    cfg = tracker.config
    q_from = np.asarray(q_from, float)
    d = np.zeros_like(q_from)
    d[tracker.tracked] = (np.asarray(q_to, float) - q_from)[tracker.tracked]
    tracker.bake(q_from)
    tracker.forget_view(frame, cfg.render.scale)  # a view cached for the field (at the truth) has other windows
    obj = tracker.objective(frame, cfg.render.scale, None, q_from)
    out = [float(np.mean([obj.value(q_from + t * d, 7000 + s, check_spp) for s in range(seeds)])) for t in ts]
    tracker.forget_view(frame, cfg.render.scale)  # nothing after it is scored in the run pose's windows
    return out


def track_floor(tracker, frames=None, run=None, check_spp: int = 32, seeds: int = 2, log=print,
                line: bool = False) -> dict:  # fmt: skip
    """:func:`floor_pass` for each frame of ``tracker``'s dataset, with the checks' scores.

    Parameters
    ----------
    tracker : mitrack.track.tracker.Tracker
        Of a dataset with a truth.
    frames : list of int, optional
        Default: every frame of the dataset.
    run : str or Path, optional
        A tracking run whose ``track.csv`` is scored beside the floor.
    check_spp, seeds : int
        Samples per pixel and render seeds (averaged) of the scores compared.
    log : callable
        Takes one line per frame.
    line : bool
        With ``run``: also :func:`line_scores` from the run's pose to the truth, per frame.

    Returns
    -------
    dict
        ``frames``; ``variables``: name -> ``unit`` (mm or deg), ``error`` (per frame, end
        point minus truth), ``mean``, ``rms``, ``max_error``; ``scores``: ``truth``,
        ``floor`` and ``run`` (per frame); ``check_spp``, ``seeds``, ``seconds``; with
        ``line``, ``line``: ``t`` (:data:`LINE_STEPS`) and ``scores`` (per frame, one per ``t``).

    Raises
    ------
    InputError
        A frame the truth lacks, or a bad ``run``.
    """
    ds = tracker.dataset
    truth = ds.truth(tracker.body)
    truth_frames = [int(f) for f in truth.frames]
    frames = [int(f) for f in (ds.frames if frames is None else frames)]
    missing = sorted(set(frames) - set(truth_frames))
    if missing:
        raise InputError(f"frames {missing} are not in {ds.root / ds.truth_file} (frames)")
    run_q = read_run_poses(run, tracker.V) if run else {}
    idx = tracker.tracked
    V = tracker.V.variables
    names = [V[i].name for i in idx]
    to_unit = np.array([math.degrees(1.0) if V[i].is_angle else 1000.0 for i in idx])
    errors, scores, lines = [], {"truth": [], "floor": [], "run": []}, []
    t0 = time.perf_counter()
    for frame in frames:
        qt = truth.q[truth_frames.index(frame)]
        q, obj = floor_pass(tracker, frame, qt)
        errors.append((q - qt)[idx] * to_unit)

        def check(x, obj=obj):
            return float(np.mean([obj.value(x, 7000 + s, check_spp) for s in range(seeds)]))

        scores["truth"].append(check(qt))
        scores["floor"].append(check(q))
        if frame in run_q:
            scores["run"].append(check(run_q[frame]))
        if line and frame in run_q:
            lines.append(line_scores(tracker, frame, run_q[frame], qt, LINE_STEPS, check_spp, seeds))
        text = " ".join(f"{n} {e:+.2f}" for n, e in zip(names, errors[-1]))
        log(f"frame {frame}: {text}; score truth {scores['truth'][-1]:.5f} floor {scores['floor'][-1]:.5f}"
            + (f" run {scores['run'][-1]:.5f}" if frame in run_q else "")
            + (" line " + " ".join(f"{x:.5f}" for x in lines[-1]) if line and frame in run_q else ""))  # fmt: skip
    E = np.array(errors)
    variables = {n: {"unit": "deg" if V[i].is_angle else "mm", "error": E[:, k].tolist(),
                     "mean": float(E[:, k].mean()), "rms": float(np.sqrt((E[:, k] ** 2).mean())),
                     "max_error": float(np.abs(E[:, k]).max())}
                 for k, (n, i) in enumerate(zip(names, idx))}  # fmt: skip
    out = {"frames": frames, "check_spp": check_spp, "seeds": seeds, "seconds": time.perf_counter() - t0,
           "variables": variables, "scores": scores}  # fmt: skip
    if line:
        out["line"] = {"t": list(LINE_STEPS), "scores": lines}
    return out
