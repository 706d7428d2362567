"""Joint-centre errors of a run against known truth (``mitrack evaluate --joints``).

The tracked joint centres are the dataset's *tracking* body posed at the run's poses
(:func:`mitrack.report.export.run_landmarks`, the run's ``run.json`` names the dataset). The
truth joint centres are either the dataset's *truth* body (``[synthesis] body_truth`` of its
``dataset.toml``; the tracking body when absent) posed at the poses of ``truth.csv``, or the
points of a landmark file (mapped to the body's point names,
:func:`mitrack.body.landmark_names.read_body_landmarks`; only the joint centres both hold are
compared, and a landmark missing in a frame drops out of that frame). Each body poses itself,
so a tracking body with other segment lengths than the performer's shows that error here too.
Distances are in the lab frame, reported in millimetres.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..io.errors import InputError

__all__ = ["joint_errors", "joint_table"]


def _truth_centres(ds, truth: Path, names: tuple) -> tuple[np.ndarray, np.ndarray, str]:
    """Frames (F,) and joint centres (F, J, 3) of the truth body at the poses of ``truth``."""
    from ..body.model import load_body
    from ..body.points import body_points
    from ..data.dataset import DATASET_FILE
    from ..data.motion import read_motion_csv
    from ..io.toml import resolve_path

    ref = ds.synthesis.get("body_truth")
    body = load_body(resolve_path(ref, ds.root / DATASET_FILE)) if ref else ds.load_body()
    motion = read_motion_csv(truth, body)
    return np.asarray(motion.frames), body_points(body, motion.q, names), f"{truth} ({body.name} body)"


def joint_errors(run: str | os.PathLike, truth: str | os.PathLike | None = None,
                 landmarks: str | os.PathLike | None = None, map_spec: str | None = None,
                 up: str | None = None, common_frames: bool = False) -> dict:  # fmt: skip
    """RMS and maximum distance of every joint centre, tracked against truth.

    Parameters
    ----------
    run : str or Path
        Run folder (``track.csv``, ``run.json``) or its ``track.csv``.
    truth : str or Path, optional
        The dataset's ``truth.csv`` (poses of the truth body); not read when ``landmarks``
        is given.
    landmarks : str or Path, optional
        A landmark file of the truth joint centres (``.trc``, ``.c3d``, ``.csv``).
    map_spec : str, optional
        Its name map (built-in name or TOML file); default: none if it names body points,
        else the first built-in map that fits.
    up : {'y', 'z'}, optional
        Its up axis (TRC and C3D).
    common_frames : bool
        Compare the frames both hold; without it every tracked frame must be in the truth.

    Returns
    -------
    dict
        ``{"joints": {NAME: {"rms_mm", "max_mm"}}, "overall": {"rms_mm", "max_mm"},
        "frames": N, "truth": description}``, joints in
        :data:`mitrack.body.points.JOINT_CENTRES` order.

    Raises
    ------
    InputError
        A bad run, truth or landmark file, frames the truth lacks, no joint centre in common.
    """
    from ..body.points import JOINT_CENTRES
    from ..data.dataset import Dataset
    from .export import _run_files, run_landmarks

    tracked = run_landmarks(run)
    names = tuple(JOINT_CENTRES)
    if landmarks is not None:
        from ..body.landmark_names import read_body_landmarks

        lm = read_body_landmarks(landmarks, map_spec, up)
        names = tuple(n for n in JOINT_CENTRES if n in lm.names)
        if not names:
            raise InputError(f"{landmarks}: no joint centre of the body ({', '.join(JOINT_CENTRES)}) "
                             "among its points")  # fmt: skip
        t_frames, t_xyz, source = np.asarray(lm.frames), lm.xyz[:, [lm.names.index(n) for n in names]], str(landmarks)
    else:
        if truth is None:
            raise InputError("joint errors need a truth.csv or a landmark file")
        ds = Dataset.load(_run_files(Path(run))[1], check_images=False)
        t_frames, t_xyz, source = _truth_centres(ds, Path(truth), names)
    pos = {int(f): i for i, f in enumerate(t_frames)}
    rows = [i for i, f in enumerate(tracked.frames) if int(f) in pos]
    if not rows or (not common_frames and len(rows) != len(tracked.frames)):
        absent = [int(f) for f in tracked.frames if int(f) not in pos]
        raise InputError(f"{source}: no frame(s) {absent[:5]} of the run"
                         + ("" if not rows else f"; --common-frames compares the {len(rows)} in common"))  # fmt: skip
    track_xyz = tracked.xyz[rows][:, [list(JOINT_CENTRES).index(n) for n in names]]
    truth_xyz = np.asarray(t_xyz, float)[[pos[int(tracked.frames[i])] for i in rows]]
    d = 1000.0 * np.linalg.norm(track_xyz - truth_xyz, axis=2)  # (F, J), NaN where a landmark is missing
    joints = {}
    for j, n in enumerate(names):
        e = d[:, j][np.isfinite(d[:, j])]
        if e.size:
            joints[n] = {"rms_mm": float(math.sqrt(np.mean(e**2))), "max_mm": float(e.max())}
    if not joints:
        raise InputError(f"{source}: its joint centres are missing in every compared frame")
    e = d[np.isfinite(d)]
    return {"joints": joints, "overall": {"rms_mm": float(math.sqrt(np.mean(e**2))), "max_mm": float(e.max())},
            "frames": len(rows), "truth": source}  # fmt: skip


def joint_table(result: dict) -> str:
    """The joint-centre errors of :func:`joint_errors` as a text table (mm)."""
    head = f"{'joint centre':20s} {'unit':4s} {'max err':>8s} {'RMS err':>8s}"
    lines = [head, "-" * len(head)]
    for name, v in result["joints"].items():
        lines.append(f"{name:20s} {'mm':4s} {v['max_mm']:8.2f} {v['rms_mm']:8.2f}")
    o = result["overall"]
    lines.append(f"{'all':20s} {'mm':4s} {o['max_mm']:8.2f} {o['rms_mm']:8.2f}")
    lines.append(f"{result['frames']} frames; truth: {result['truth']}")
    return "\n".join(lines)
