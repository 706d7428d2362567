"""A run's joint centres as a landmark file (``mitrack export``).

Each tracked field of a run (a row of its ``track.csv``) poses the dataset's tracking body
(:meth:`mitrack.body.kinematics.Kinematics.joint_centres`); the segment origins named in
:data:`mitrack.body.points.JOINT_CENTRES` are written in the lab frame as TRC, C3D or CSV
(:mod:`mitrack.io.landmarks`), under mitrack's names or, where one exists, Pose2Sim's
HALPE_26 keypoint names (:func:`mitrack.body.landmark_names.pose2sim_names`). Segment end
points (toes, heels, head top) are the inverse-kinematics module's and are not exported here.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..io.errors import InputError

__all__ = ["FORMATS", "NAMES", "run_landmarks", "export_run"]

#: Output formats (the file suffixes).
FORMATS = ("trc", "c3d", "csv")
#: Naming schemes of the exported points.
NAMES = ("mitrack", "pose2sim")


def _run_files(run: Path) -> tuple[Path, Path]:
    """``track.csv`` and the dataset folder of a run folder (or of its ``track.csv``)."""
    track_csv = run / "track.csv" if run.is_dir() else run
    if not track_csv.is_file():
        raise InputError(f"{track_csv}: file does not exist (not a mitrack run folder?)")
    run_json = track_csv.parent / "run.json"
    if not run_json.is_file():
        raise InputError(f"{run_json}: file does not exist (it names the run's dataset)")
    try:
        info = json.loads(run_json.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{run_json}: malformed JSON: {exc}") from None
    dataset = info.get("dataset") if isinstance(info, dict) else None
    if not isinstance(dataset, str) or not dataset:
        raise InputError(f"{run_json}: dataset: missing (expected the dataset folder)")
    path = Path(dataset)
    if not path.is_absolute() and not path.exists():
        path = track_csv.parent / path  # a run folder moved together with its dataset
    return track_csv, path


def _poses(track_csv: Path, var) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames (F,), times (F,) and poses (F, n_variables; metres, radians) of a ``track.csv``."""
    from ..io.files import read_csv_rows
    from ..io.validate import parse_integer, parse_number

    header, rows = read_csv_rows(track_csv)
    cols = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in var]]
    missing = [c for c in cols if c not in header]
    if missing:
        raise InputError(f"{track_csv}: missing column {missing[0]!r} (a run of another body?)")
    if not rows:
        raise InputError(f"{track_csv}: no rows (no tracked field)")
    frames = np.array([parse_integer(r["frame"], f"{track_csv}: row {n}: frame") for n, r in rows])
    times = np.array([parse_number(r["time_s"], f"{track_csv}: row {n}: time_s") for n, r in rows])
    disp = np.array([[parse_number(r[c], f"{track_csv}: row {n}: {c}") for c in cols[2:]] for n, r in rows])
    return frames, times, var.from_display(disp)


def run_landmarks(run: str | os.PathLike, names: str = "mitrack"):
    """The joint centres and segment end points of every tracked field of a run.

    Parameters
    ----------
    run : str or Path
        Run folder (``track.csv`` and ``run.json``, which names the dataset) or its
        ``track.csv``.
    names : {'mitrack', 'pose2sim'}
        ``mitrack``: :data:`~mitrack.body.points.JOINT_CENTRES` names; ``pose2sim``: the
        HALPE_26 keypoint name where one exists, mitrack's name otherwise.

    Returns
    -------
    mitrack.io.landmarks.Landmarks
        Shape (F, len(POINT_NAMES), 3): the joint centres in the order of
        :data:`~mitrack.body.points.JOINT_CENTRES`, then the end points
        (:data:`~mitrack.body.points.END_POINTS`); lab frame, metres; the dataset's frame rate.
    """
    from ..body.landmark_names import pose2sim_names
    from ..body.points import JOINT_CENTRES, POINT_NAMES, body_points
    from ..data.dataset import Dataset
    from ..io.landmarks import Landmarks

    if names not in NAMES:
        raise InputError(f"names: {names!r} is not one of {', '.join(NAMES)}")
    track_csv, dataset_path = _run_files(Path(run))
    ds = Dataset.load(dataset_path, check_images=False)
    body = ds.load_body()
    frames, times, q = _poses(track_csv, body.variables)
    segments = [s.name for s in body.segments]
    absent = [s for s in JOINT_CENTRES.values() if s not in segments]
    if absent:
        raise InputError(f"{ds.body_path}: no segment {absent[0]!r} (the body's joint centres need it)")
    xyz = np.asarray(body_points(body, np.asarray(q), POINT_NAMES), float).reshape(len(frames), len(POINT_NAMES), 3)
    rename = pose2sim_names() if names == "pose2sim" else {}
    labels = tuple(rename.get(p, p) for p in POINT_NAMES)
    return Landmarks(labels, frames, times, xyz, float(ds.fps), f"{track_csv} (body points)")


def export_run(run: str | os.PathLike, out: str | os.PathLike, fmt: str | None = None, names: str = "mitrack",
               up: str | None = None):  # fmt: skip
    """Write a run's joint centres (:func:`run_landmarks`) as a landmark file.

    Parameters
    ----------
    run : str or Path
    out : str or Path
        The file to write; its suffix must agree with ``fmt``.
    fmt : {'trc', 'c3d', 'csv'}, optional
        Default: ``out``'s suffix.
    names : {'mitrack', 'pose2sim'}
    up : {'y', 'z'}, optional
        The file's up axis (TRC: ``y`` by default, Pose2Sim's; C3D: ``z``).

    Returns
    -------
    Landmarks
        What was written.
    """
    from ..io.landmarks import write_landmarks

    out = Path(out)
    suffix = out.suffix.lower().lstrip(".")
    fmt = fmt or suffix
    if fmt not in FORMATS:
        raise InputError(f"{out}: format {fmt!r} is not one of {', '.join(FORMATS)}")
    if suffix != fmt:
        raise InputError(f"{out}: the file name does not end in .{fmt}")
    if up is not None and fmt == "csv":
        raise InputError(f"{out}: a CSV landmark file is in the lab frame (no --up)")
    landmarks = run_landmarks(run, names)
    write_landmarks(landmarks, out, up=up)
    return landmarks
