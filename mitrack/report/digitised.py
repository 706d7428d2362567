"""Digitised data for a comparison report (``mitrack report --digitised``), read into one form.

Manual digitising gives either pose variables or points. Three inputs are accepted:

- **pose variables**: a motion CSV (``frame,time_s,NAME_m|NAME_deg,...``; ``docs/formats.md``,
  *Motion files*), e.g. a synthetic dataset's ``truth.csv``; the variables are its columns;
- **3D landmarks**: a TRC, C3D or landmark CSV (``frame,time_s,NAME_x_m,...``), named as the
  body's points or through a name map (:func:`mitrack.body.landmark_names.read_body_landmarks`).
  They are compared as joint centres and, through inverse kinematics
  (:func:`mitrack.body.ik.solve_ik`) of the variables the run tracked (the others held at
  0, the neutral pose), as variables;
- **2D points per camera**: triangulated to 3D landmarks by the caller (``mitrack report``
  uses :func:`mitrack.calibration.triangulate.triangulate_named`) and given here as a
  :class:`~mitrack.io.landmarks.Landmarks`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import InputError

__all__ = ["Digitised", "read_digitised", "from_landmarks", "LANDMARK_SUFFIXES"]

#: File suffixes read as 3D landmarks (a ``.csv`` is a landmark file when it has ``NAME_x_m`` columns).
LANDMARK_SUFFIXES = (".trc", ".c3d")


@dataclass(frozen=True)
class Digitised:
    """One digitisation of a movement.

    Attributes
    ----------
    source : str
        The file (or a description), for messages and the report.
    kind : {'variables', 'landmarks'}
        What was digitised: pose variables, or points (3D landmarks, also from 2D points).
    frames : ndarray of int, shape (F,)
    times : ndarray, shape (F,)
        Seconds.
    q : ndarray, shape (F, n_variables)
        Poses in internal units (metres, radians) of the body's variables; NaN in a frame
        inverse kinematics could not solve.
    variables : tuple of str
        The variables it gives: a motion CSV's columns, or those solved by inverse kinematics.
    landmarks : Landmarks or None
        The body points (lab frame, metres; NaN where missing) of a landmark input.
    ik_rms_mm : ndarray, shape (F,), or None
        Inverse kinematics' RMS residual per frame (mm) of a landmark input.
    """

    source: str
    kind: str
    frames: np.ndarray
    times: np.ndarray
    q: np.ndarray
    variables: tuple
    landmarks: object = None
    ik_rms_mm: np.ndarray | None = None


def _is_landmark_csv(path: Path) -> bool:
    """Whether a CSV holds landmarks (``NAME_x_m`` columns) rather than pose variables."""
    from ..io.files import read_csv_rows

    header, _ = read_csv_rows(path)
    return any(c.endswith("_x_m") for c in header)


def _motion_variables(path: Path, body) -> tuple:
    """The variables a motion CSV gives (its columns, in the body's order)."""
    from ..io.files import read_csv_rows

    header, _ = read_csv_rows(path)
    var = body.variables
    given = set()
    for col in header:
        for suffix in ("_m", "_deg", ""):
            if col.endswith(suffix) and col[: len(col) - len(suffix)] in var.index:
                given.add(col[: len(col) - len(suffix)])
                break
    return tuple(n for n in var.names if n in given)


def read_digitised(source, body, tracked, map_spec: str | None = None, up: str | None = None) -> Digitised:
    """Read digitised data: a motion CSV, a landmark file, or landmarks already made.

    Parameters
    ----------
    source : str, Path or Landmarks
        A motion CSV, a ``.trc``/``.c3d``/landmark ``.csv``, or triangulated landmarks
        (:class:`~mitrack.io.landmarks.Landmarks`, named as body points or as the map reads).
    body : BodyModel
        The run's tracking body (its variables; it is posed by inverse kinematics).
    tracked : sequence of str
        The variables the run tracked: those inverse kinematics solves for a landmark input.
    map_spec : str, optional
        Name map of a landmark input (built-in name or TOML file; default: none if it names
        body points, else the first built-in map that fits).
    up : {'y', 'z'}, optional
        The up axis of a TRC or C3D file.

    Returns
    -------
    Digitised

    Raises
    ------
    InputError
        Naming the file and the field: an unknown variable column, bad numbers, a landmark
        file of another marker set (no usable map), no joint centre among its points.
    """
    from ..io.landmarks import Landmarks

    if isinstance(source, Landmarks):
        return from_landmarks(_body_named(source, map_spec), body, tracked, source.source)
    path = Path(source)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist (digitised data)")
    if path.suffix.lower() in LANDMARK_SUFFIXES or (path.suffix.lower() == ".csv" and _is_landmark_csv(path)):
        from ..body.landmark_names import read_body_landmarks

        return from_landmarks(read_body_landmarks(path, map_spec, up), body, tracked, str(path))
    if map_spec is not None or up is not None:
        raise InputError(f"{path}: --map and --up describe a landmark file; this is a motion CSV")
    from ..data.motion import read_motion_csv

    motion = read_motion_csv(path, body)
    names = _motion_variables(path, body)
    if not names:
        raise InputError(f"{path}: no pose-variable column (expected NAME_m or NAME_deg columns)")
    return Digitised(str(path), "variables", np.asarray(motion.frames), np.asarray(motion.times, float),
                     np.asarray(motion.q, float), names)  # fmt: skip


def _body_named(landmarks, map_spec):
    """Landmarks named as the body's points: as they are, or through a (given or detected) map."""
    from ..body.landmark_names import apply_map, detect_map, name_map
    from ..body.points import POINT_NAMES

    if map_spec is None and all(n in POINT_NAMES for n in landmarks.names):
        return landmarks
    return apply_map(landmarks, name_map(map_spec) if map_spec else detect_map(landmarks))


def from_landmarks(landmarks, body, tracked, source: str | os.PathLike = "") -> Digitised:
    """Digitised data from body-point landmarks: the points, and the tracked variables by IK.

    Parameters
    ----------
    landmarks : Landmarks
        Named as body points (:data:`mitrack.body.points.POINT_NAMES`), lab frame, metres.
    body : BodyModel
    tracked : sequence of str
        Variables to solve (the others stay 0).
    source : str
        For messages.

    The variables are those inverse kinematics solved: none when no frame holds enough
    points (:data:`mitrack.body.ik.MIN_LANDMARKS`), and then only the joint centres compare.

    Raises
    ------
    InputError
        No joint centre among the points.
    """
    from ..body.ik import solve_ik
    from ..body.points import JOINT_CENTRES

    source = str(source or landmarks.source)
    if not any(n in JOINT_CENTRES for n in landmarks.names):
        raise InputError(f"{source}: no joint centre of the body ({', '.join(JOINT_CENTRES)}) among its points "
                         f"({', '.join(landmarks.names[:6])}{' ...' if len(landmarks.names) > 6 else ''})")  # fmt: skip
    result = solve_ik(body, landmarks, variables=list(tracked))
    solved = tuple(tracked) if result.ok.any() else ()  # too few points in every frame: joint centres only
    return Digitised(source, "landmarks", np.asarray(landmarks.frames), np.asarray(landmarks.times, float),
                     np.asarray(result.q, float), solved, landmarks, result.rms_mm())  # fmt: skip
