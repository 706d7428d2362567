"""3D landmarks: named points per frame in the lab frame, and their files.

A :class:`Landmarks` holds ``xyz`` (T, M, 3) in metres in mitrack's lab frame (x forward, y
left, z up), NaN where a landmark is missing in a frame. Readers of TRC, C3D and CSV files and
the matching writers convert into and out of it; the names are the file's until a name map
(:mod:`mitrack.body.landmark_names`) turns them into the body's points
(:mod:`mitrack.body.points`).

Files (``docs/formats.md``, *Landmark files*):

- **TRC** (OpenSim, Pose2Sim): tab-separated, five header lines (``PathFileType``, the
  names and values of ``DataRate ... Units ...``, the marker names, ``X1 Y1 Z1 ...``),
  then ``Frame#``, ``Time`` and three coordinates per marker. Units ``mm``, ``cm`` or ``m``.
  Pose2Sim writes its TRC files Y-up: for mitrack's Z-up lab frame, TRC (X, Y, Z) = lab
  (y, z, x); ``up="y"`` (the default) reads and writes that, ``up="z"`` takes the TRC axes
  as the lab axes.
- **C3D** through ``ezc3d``: ``POINT:LABELS``, ``POINT:UNITS``, ``POINT:RATE``; a point
  with a negative residual is invalid (missing). Axes are the lab axes (``up="z"``, the
  default); ``up="y"`` applies the TRC rule, for C3D files written Y-up by OpenSim tools.
- **CSV**: ``frame,time_s,NAME_x_m,NAME_y_m,NAME_z_m,...``, lab frame, metres.

Empty cells, ``NaN`` and invalid points are missing (NaN), never zeros. Every bad file is
an :class:`~mitrack.io.errors.InputError` naming the file and the line or field.

(Over 400 lines: the readers and writers of three formats share their checks in one module.)
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = ["Landmarks", "read_landmarks", "read_trc", "read_c3d", "read_landmarks_csv",
           "write_landmarks", "write_trc", "write_c3d", "write_landmarks_csv", "UNITS_M"]  # fmt: skip

#: Length units of landmark files -> metres per unit.
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: ``up`` -> (file axes as lab columns on reading, lab axes as file columns on writing).
_AXES = {"z": ([0, 1, 2], [0, 1, 2]), "y": ([2, 0, 1], [1, 2, 0])}


@dataclass(frozen=True)
class Landmarks:
    """Named 3D points per frame.

    Attributes
    ----------
    names : tuple of str
        Landmark names, in the file's order (M of them).
    frames : ndarray of int, shape (T,)
        Frame numbers.
    times : ndarray of float, shape (T,)
        Seconds.
    xyz : ndarray of float, shape (T, M, 3)
        Positions in the lab frame, metres; NaN where missing.
    rate_hz : float
        Frames per second.
    source : str
        Where they came from (a file path, or a description), for messages.
    """

    names: tuple
    frames: np.ndarray
    times: np.ndarray
    xyz: np.ndarray
    rate_hz: float
    source: str = ""

    def __post_init__(self):
        xyz = np.asarray(self.xyz, float)
        T = len(self.frames)
        if xyz.shape != (T, len(self.names), 3) or len(self.times) != T:
            raise ValueError(f"Landmarks(): xyz has shape {xyz.shape}, expected ({T}, {len(self.names)}, 3) "
                             f"with {len(self.times)} times")  # fmt: skip
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"Landmarks(): repeated names in {self.names}")

    def index(self, name: str) -> int:
        """Column of ``name``; a :class:`KeyError` naming the source if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.source or 'landmarks'}: no landmark {name!r}") from None

    def point(self, name: str) -> np.ndarray:
        """Positions of one landmark, shape (T, 3), metres (NaN where missing)."""
        return np.asarray(self.xyz, float)[:, self.index(name)]


# ---------------------------------------------------------------------------- helpers
def _check_up(up: str, fn: str) -> None:
    if up not in _AXES:
        raise ValueError(f"{fn}(): up must be 'y' or 'z', got {up!r}")


def _units(value, where: str) -> float:
    text = str(value).strip().lower()
    if text not in UNITS_M:
        raise InputError(f"{where}: unknown units {value!r} (expected one of {', '.join(UNITS_M)})")
    return UNITS_M[text]


def _checked(path: Path, names, frames, times, xyz, rate: float) -> Landmarks:
    """The :class:`Landmarks` of a file, after the checks every format shares."""
    seen = set()
    for name in names:
        if not name:
            raise InputError(f"{path}: blank marker name")
        if name in seen:
            raise InputError(f"{path}: marker {name!r} appears twice")
        seen.add(name)
    for i in range(1, len(frames)):
        if frames[i] <= frames[i - 1]:
            raise InputError(f"{path}: frame {frames[i]} does not follow frame {frames[i - 1]}")
    xyz = np.asarray(xyz, float).reshape(len(frames), len(names), 3)
    if len(frames) == 0 or not np.isfinite(xyz).all(axis=2).any():
        raise InputError(f"{path}: no usable frame (no marker with three finite coordinates)")
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"{path}: frame rate must be a positive number, got {rate!r}")
    xyz[~np.isfinite(xyz).all(axis=2)] = np.nan  # a point is missing as a whole
    return Landmarks(tuple(names), np.asarray(frames, int), np.asarray(times, float), xyz, float(rate), str(path))


def _cell(text: str, where: str) -> float:
    """A coordinate cell: empty or NaN is missing; anything else must be a finite number."""
    s = text.strip()
    if not s or s.lower() == "nan":
        return math.nan
    from .validate import parse_number

    return parse_number(s, where)


def _file(path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    return path


# ---------------------------------------------------------------------------- readers
def read_landmarks(path: str | os.PathLike, up: str | None = None) -> Landmarks:
    """Read a landmark file by its suffix (``.trc``, ``.c3d``, ``.csv``).

    Parameters
    ----------
    path : str or Path
    up : {'y', 'z'}, optional
        The file's up axis (TRC and C3D only): default ``'y'`` for TRC (Pose2Sim's), ``'z'``
        for C3D. CSV files are in the lab frame.

    Returns
    -------
    Landmarks
        Lab frame, metres, NaN where missing; the file's marker names.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".trc":
        return read_trc(path, up="y" if up is None else up)
    if suffix == ".c3d":
        return read_c3d(path, up="z" if up is None else up)
    if suffix == ".csv":
        if up not in (None, "z"):
            raise ValueError(f"read_landmarks(): a CSV landmark file is in the lab frame, up={up!r} does not apply")
        return read_landmarks_csv(path)
    raise InputError(f"{path}: unknown landmark file type {suffix!r} (expected .trc, .c3d or .csv)")


def read_trc(path: str | os.PathLike, up: str = "y") -> Landmarks:
    """Read a TRC file (OpenSim's and Pose2Sim's layout; see the module docstring).

    Parameters
    ----------
    path : str or Path
    up : {'y', 'z'}
        ``'y'``: TRC (X, Y, Z) = lab (y, z, x) (Pose2Sim); ``'z'``: TRC axes = lab axes.
    """
    _check_up(up, "read_trc")
    path = _file(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a TRC text file ({exc})") from None
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputError(f"{path}: line 1: not a TRC file (expected 'PathFileType' and four more header lines)")
    keys = [c.strip() for c in lines[1].split("\t")]
    values = [c.strip() for c in lines[2].split("\t")]
    head = dict(zip(keys, values))
    for key in ("DataRate", "NumMarkers", "Units"):
        if key not in head:
            raise InputError(f"{path}: line 2: missing header field {key!r}")
    from .validate import parse_integer, parse_number

    rate = parse_number(head["DataRate"], f"{path}: line 3: DataRate", positive=True)
    n_markers = parse_integer(head["NumMarkers"], f"{path}: line 3: NumMarkers", minimum=1)
    scale = _units(head["Units"], f"{path}: line 3: Units")
    cells = lines[3].split("\t")
    if [c.strip() for c in cells[:2]] != ["Frame#", "Time"]:
        raise InputError(f"{path}: line 4: expected 'Frame#' and 'Time' before the marker names")
    names = [c.strip() for c in cells[2:] if c.strip()]
    if len(names) != n_markers:
        raise InputError(f"{path}: line 4: {len(names)} marker names, NumMarkers says {n_markers}")
    n_cols = 2 + 3 * n_markers
    frames, times, rows = [], [], []
    for k, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.split("\t")
        if len(cells) == n_cols + 1 and not cells[-1].strip():
            cells = cells[:-1]  # a trailing tab
        if len(cells) != n_cols:
            raise InputError(f"{path}: line {k}: {len(cells)} cells, expected {n_cols} "
                             f"(Frame#, Time and 3 x {n_markers} markers)")  # fmt: skip
        frames.append(parse_integer(cells[0], f"{path}: line {k}: Frame#"))
        times.append(parse_number(cells[1], f"{path}: line {k}: Time"))
        rows.append([_cell(c, f"{path}: line {k}: {names[(i // 3)]} {'XYZ'[i % 3]}") for i, c in enumerate(cells[2:])])
    xyz = np.array(rows, float).reshape(len(rows), n_markers, 3)[..., _AXES[up][0]] * scale
    return _checked(path, names, frames, times, xyz, rate)


def read_c3d(path: str | os.PathLike, up: str = "z") -> Landmarks:
    """Read the 3D points of a C3D file through ``ezc3d``.

    Parameters
    ----------
    path : str or Path
    up : {'z', 'y'}
        ``'z'``: C3D axes = lab axes; ``'y'``: C3D (X, Y, Z) = lab (y, z, x), as TRC.

    Notes
    -----
    A point whose residual is negative (the C3D mark of an invalid point), or whose
    coordinates are not finite, is missing. Frame numbers count from the header's first
    frame; C3D holds no times, so ``time = frame / rate``.
    """
    _check_up(up, "read_c3d")
    path = _file(path)
    import ezc3d

    try:
        c = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises bare RuntimeErrors and others on damaged files
        raise InputError(f"{path}: not a readable C3D file ({exc})") from None
    point = c["parameters"]["POINT"]
    for key in ("LABELS", "RATE", "UNITS"):
        if key not in point or not point[key]["value"]:
            raise InputError(f"{path}: POINT:{key}: missing")
    names = [str(n).strip() for n in point["LABELS"]["value"]]
    units = {str(u).strip().lower() for u in point["UNITS"]["value"]}
    if len(units) > 1:
        raise InputError(f"{path}: POINT:UNITS: mixed units {sorted(units)}")
    scale = _units(point["UNITS"]["value"][0], f"{path}: POINT:UNITS")
    rate = float(point["RATE"]["value"][0])
    pts = np.asarray(c["data"]["points"], float)  # (4, M, T)
    if pts.ndim != 3 or pts.shape[1] != len(names):
        raise InputError(f"{path}: POINT:LABELS: {len(names)} labels for {pts.shape[1] if pts.ndim == 3 else 0} points")
    xyz = np.transpose(pts[:3], (2, 1, 0)).copy()  # (T, M, 3)
    res = c["data"].get("meta_points", {}).get("residuals")
    if res is not None and np.size(res):
        xyz[np.transpose(np.asarray(res, float)[0]) < 0] = np.nan
    first = int(c["header"]["points"]["first_frame"])
    frames = first + np.arange(xyz.shape[0])
    return _checked(path, names, frames, frames / rate, xyz[..., _AXES[up][0]] * scale, rate)


def read_landmarks_csv(path: str | os.PathLike) -> Landmarks:
    """Read ``frame,time_s,NAME_x_m,NAME_y_m,NAME_z_m,...`` (lab frame, metres).

    The rate is the reciprocal of the median time step (1 Hz for a single frame).
    """
    from .files import read_csv_rows
    from .validate import parse_integer, parse_number

    path = _file(path)
    header, rows = read_csv_rows(path)
    if header[:2] != ["frame", "time_s"]:
        raise InputError(f"{path}: header: expected 'frame,time_s' first, got {','.join(header[:2])}")
    cols = header[2:]
    if not cols or len(cols) % 3:
        raise InputError(f"{path}: header: expected NAME_x_m,NAME_y_m,NAME_z_m for each landmark")
    names = []
    for i in range(0, len(cols), 3):
        name = cols[i][: -len("_x_m")] if cols[i].endswith("_x_m") else None
        if name is None or cols[i : i + 3] != [f"{name}_{a}_m" for a in "xyz"]:
            other = [c for c in cols[i : i + 3] if c.rsplit("_", 1)[-1] in UNITS_M and not c.endswith("_m")]
            why = f"units must be metres ('_m'), got {other[0]!r}" if other else \
                f"expected NAME_x_m,NAME_y_m,NAME_z_m, got {','.join(cols[i:i + 3])}"  # fmt: skip
            raise InputError(f"{path}: header: {why}")
        names.append(name)
    frames = [parse_integer(r["frame"], f"{path}: row {n}: frame") for n, r in rows]
    times = [parse_number(r["time_s"], f"{path}: row {n}: time_s") for n, r in rows]
    xyz = np.array([[_cell(r[c], f"{path}: row {n}: {c}") for c in cols] for n, r in rows], float)
    steps = np.diff(times)
    rate = 1.0 / float(np.median(steps)) if len(steps) else 1.0
    return _checked(path, names, frames, times, xyz, rate)


# ---------------------------------------------------------------------------- writers
def _coord(v: float) -> str:
    return f"{v:.9g}" if math.isfinite(v) else ""


def write_landmarks(landmarks: Landmarks, path: str | os.PathLike, up: str | None = None,
                    units: str | None = None) -> None:  # fmt: skip
    """Write ``landmarks`` in the format of ``path``'s suffix (``.trc``, ``.c3d``, ``.csv``).

    ``up`` and ``units`` default to each writer's own (TRC: Y-up, metres; C3D: Z-up,
    millimetres); a CSV file is always lab frame and metres.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        if up not in (None, "z") or units not in (None, "m"):
            raise ValueError("write_landmarks(): a CSV landmark file is lab frame and metres")
        return write_landmarks_csv(landmarks, path)
    if suffix not in (".trc", ".c3d"):
        raise ValueError(f"write_landmarks(): unknown landmark file type {suffix!r} (expected .trc, .c3d or .csv)")
    write = write_trc if suffix == ".trc" else write_c3d
    kwargs = {k: v for k, v in (("up", up), ("units", units)) if v is not None}
    return write(landmarks, path, **kwargs)


def _check_units(units: str, fn: str) -> float:
    if units not in UNITS_M:
        raise ValueError(f"{fn}(): units must be one of {', '.join(UNITS_M)}, got {units!r}")
    return UNITS_M[units]


def write_trc(landmarks: Landmarks, path: str | os.PathLike, up: str = "y", units: str = "m") -> None:
    """Write a TRC file in Pose2Sim's layout (which OpenSim reads), atomically.

    Parameters
    ----------
    landmarks : Landmarks
        Lab frame, metres.
    path : str or Path
    up : {'y', 'z'}
        ``'y'`` (Pose2Sim, OpenSim): TRC (X, Y, Z) = lab (y, z, x); ``'z'``: the lab axes.
    units : {'m', 'cm', 'mm'}
        Missing points are written as empty cells.
    """
    from .files import atomic_write_text

    _check_up(up, "write_trc")
    scale = _check_units(units, "write_trc")
    xyz = np.asarray(landmarks.xyz, float)[..., _AXES[up][1]] / scale
    T, M = xyz.shape[:2]
    rate = f"{landmarks.rate_hz:.9g}"
    first = int(landmarks.frames[0]) if T else 0
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{rate}\t{rate}\t{T}\t{M}\t{units}\t{rate}\t{first}\t{T}",
             "Frame#\tTime\t" + "\t\t\t".join(landmarks.names) + "\t\t",
             "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, M + 1))]  # fmt: skip
    for f, t, row in zip(landmarks.frames, landmarks.times, xyz):
        lines.append(f"{int(f)}\t{float(t):.9g}\t" + "\t".join(_coord(v) for v in row.ravel()))
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_c3d(landmarks: Landmarks, path: str | os.PathLike, up: str = "z", units: str = "mm") -> None:
    """Write the points of a C3D file through ``ezc3d``, atomically.

    C3D frames are contiguous at one rate: frames between the first and the last that
    ``landmarks`` lacks are written as invalid points (residual -1, coordinates 0), as are
    missing points.

    Parameters
    ----------
    landmarks : Landmarks
        Lab frame, metres; increasing frame numbers.
    path : str or Path
    up : {'z', 'y'}
        ``'z'``: C3D axes = lab axes; ``'y'``: C3D (X, Y, Z) = lab (y, z, x).
    units : {'mm', 'cm', 'm'}
    """
    import ezc3d

    from .files import atomic_write_bytes

    _check_up(up, "write_c3d")
    scale = _check_units(units, "write_c3d")
    frames = np.asarray(landmarks.frames, int)
    if frames.size == 0 or np.any(np.diff(frames) <= 0):
        raise ValueError(f"write_c3d(): {landmarks.source or 'landmarks'}: frames must be increasing and not empty")
    M = len(landmarks.names)
    xyz = np.full((frames[-1] - frames[0] + 1, M, 3), np.nan)
    xyz[frames - frames[0]] = np.asarray(landmarks.xyz, float)[..., _AXES[up][1]] / scale
    valid = np.isfinite(xyz).all(axis=2)  # (T, M)
    points = np.ones((4, M, xyz.shape[0]))
    points[:3] = np.transpose(np.where(valid[..., None], xyz, 0.0), (2, 1, 0))
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(landmarks.rate_hz)]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(landmarks.names)
    c.add_parameter("POINT", "UNITS", [units])
    c["header"]["points"]["first_frame"] = int(frames[0])
    c["data"]["points"] = points
    c["data"]["meta_points"] = {"residuals": np.where(valid.T, 0.0, -1.0)[None],
                                "camera_masks": np.zeros((7, M, xyz.shape[0]), bool)}  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        c.write(str(Path(tmp) / "out.c3d"))
        data = (Path(tmp) / "out.c3d").read_bytes()
    atomic_write_bytes(path, data)


def write_landmarks_csv(landmarks: Landmarks, path: str | os.PathLike) -> None:
    """Write ``frame,time_s,NAME_x_m,NAME_y_m,NAME_z_m,...`` (lab frame, metres; missing: empty)."""
    from .files import write_table_csv

    header = ["frame", "time_s", *[f"{n}_{a}_m" for n in landmarks.names for a in "xyz"]]
    rows = [[int(f), float(t), *[_coord(v) for v in row.ravel()]]
            for f, t, row in zip(landmarks.frames, landmarks.times, np.asarray(landmarks.xyz, float))]  # fmt: skip
    write_table_csv(path, header, rows)
