"""Name maps: a landmark file's marker names -> the body's points.

A name map says, for each body point it knows (:data:`mitrack.body.points.JOINT_CENTRES`
and :data:`~mitrack.body.points.END_POINTS`), which marker of the file it is, or which
markers' mean it is (an anatomical joint centre as the mid-point of two skin markers:
``r_knee = ["RKNE", "RKNM"]``). Built-in maps cover the keypoints Pose2Sim triangulates
for its skeletons (``HALPE_26``, ``BODY_25``, ``COCO_17`` and the body part of
``COCO_133``) and the joints of the CMU motion-capture BVH files (``CMU_BVH``, read by
:mod:`mitrack.io.bvh`; ``mitrack/configs/landmark_maps.toml``); a user map is a TOML file of the
same form, one ``point = "MARKER"`` or ``point = ["A", "B"]`` line each.

A keypoint detector's hip, shoulder or neck is where the detector was trained to put it,
not the origin of the body's segment; ``docs/formats.md`` (*Landmark files*) lists the
approximations the built-in maps make.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import InputError
from .points import END_POINTS, JOINT_CENTRES

__all__ = ["NameMap", "BUILTIN_MAPS", "POINTS", "builtin_map", "load_map", "name_map", "apply_map",
           "detect_map", "pose2sim_names", "read_body_landmarks"]  # fmt: skip

#: Every body point a map may name, joint centres first.
POINTS = (*JOINT_CENTRES, *END_POINTS)

#: Built-in maps, most specific first (the order :func:`detect_map` tries them in).
BUILTIN_MAPS = ("HALPE_26", "BODY_25", "COCO_133", "COCO_17", "CMU_BVH")


@dataclass(frozen=True)
class NameMap:
    """Body point -> the marker names whose mean it is.

    Attributes
    ----------
    points : dict of str -> tuple of str
        In :data:`POINTS` order; one name for a marker that is the point, two or more for a
        mid-point.
    source : str
        The map file (and table) or ``built-in map NAME``, for messages.
    """

    points: dict
    source: str

    def markers(self) -> tuple:
        """Every marker the map reads, once each, in the map's order."""
        return tuple(dict.fromkeys(m for ms in self.points.values() for m in ms))


def _maps_file() -> Path:
    from importlib.resources import files

    return Path(str(files("mitrack") / "configs" / "landmark_maps.toml"))


def _parse(table, file: str, where: str = "") -> NameMap:
    """A map from a parsed TOML table (``point = "M"`` or ``point = ["A", "B"]``)."""
    loc = f"{file}: {where + '.' if where else ''}"
    if not isinstance(table, dict) or not table:
        raise InputError(f"{file}: {where or 'top level'}: expected a table of body point = marker name(s)")
    points = {}
    for key, value in table.items():
        if key not in POINTS:
            raise InputError(f"{loc}{key}: unknown body point (known: {', '.join(POINTS)})")
        names = [value] if isinstance(value, str) else value
        if not isinstance(names, list) or not names or not all(isinstance(n, str) and n.strip() for n in names):
            raise InputError(f"{loc}{key}: expected a marker name or a list of marker names, got {value!r}")
        if len(set(names)) != len(names):
            raise InputError(f"{loc}{key}: a marker named twice in {value!r}")
        points[key] = tuple(n.strip() for n in names)
    ordered = {p: points[p] for p in POINTS if p in points}
    return NameMap(ordered, f"{file}: {where}" if where else file)


def builtin_map(name: str) -> NameMap:
    """The built-in map of a Pose2Sim skeleton (one of :data:`BUILTIN_MAPS`)."""
    from ..io.toml import load_toml

    if name not in BUILTIN_MAPS:
        raise InputError(f"name map {name!r}: not a built-in map (built-in: {', '.join(BUILTIN_MAPS)})")
    out = _parse(load_toml(_maps_file())[name], str(_maps_file()), name)
    return NameMap(out.points, f"built-in map {name}")


def load_map(path: str | os.PathLike) -> NameMap:
    """Read a user map: a TOML file of ``point = "MARKER"`` / ``point = ["A", "B"]`` lines."""
    from ..io.toml import load_toml

    return _parse(load_toml(path), str(path))


def name_map(spec: str | os.PathLike) -> NameMap:
    """A built-in map by its name (``HALPE_26`` ...) or a user map by its file path."""
    return builtin_map(spec) if str(spec) in BUILTIN_MAPS else load_map(spec)


def apply_map(landmarks, mapping: NameMap):
    """The landmarks of the body's points: each the mean of its markers, frame by frame.

    Parameters
    ----------
    landmarks : mitrack.io.landmarks.Landmarks
        With the file's marker names.
    mapping : NameMap

    Returns
    -------
    Landmarks
        Names: the map's body points (:data:`POINTS` order); a point is missing (NaN) in a
        frame where any of its markers is.

    Raises
    ------
    InputError
        When the file lacks a marker the map reads (a file of another marker set), naming
        the map, the point and the markers.
    """
    from ..io.landmarks import Landmarks

    missing = {p: [m for m in ms if m not in landmarks.names] for p, ms in mapping.points.items()}
    missing = {p: ms for p, ms in missing.items() if ms}
    if missing:
        point, names = next(iter(missing.items()))
        more = f" (and {len(missing) - 1} more points)" if len(missing) > 1 else ""
        raise InputError(f"{mapping.source}: {point}: {landmarks.source or 'the landmarks'} has no marker "
                         f"{', '.join(map(repr, names))}{more}: a file of another marker set?")  # fmt: skip
    xyz = np.asarray(landmarks.xyz, float)
    cols = [xyz[:, [landmarks.names.index(m) for m in ms]].mean(axis=1) for ms in mapping.points.values()]
    out = np.stack(cols, axis=1) if cols else np.zeros((len(landmarks.frames), 0, 3))
    return Landmarks(tuple(mapping.points), np.asarray(landmarks.frames), np.asarray(landmarks.times), out,
                     landmarks.rate_hz, f"{landmarks.source} ({mapping.source})")  # fmt: skip


def detect_map(landmarks) -> NameMap:
    """The first built-in map (:data:`BUILTIN_MAPS` order) whose markers ``landmarks`` all has.

    Raises
    ------
    InputError
        When none fits, naming the file and a few of its markers.
    """
    for name in BUILTIN_MAPS:
        m = builtin_map(name)
        if all(n in landmarks.names for n in m.markers()):
            return m
    shown = ", ".join(landmarks.names[:6]) + (" ..." if len(landmarks.names) > 6 else "")
    raise InputError(f"{landmarks.source or 'landmarks'}: markers {shown} fit no built-in name map "
                     f"({', '.join(BUILTIN_MAPS)}); give a TOML name map")  # fmt: skip


def pose2sim_names() -> dict:
    """Body point -> its HALPE_26 keypoint name, where the built-in map has one marker for it."""
    return {p: ms[0] for p, ms in builtin_map("HALPE_26").points.items() if len(ms) == 1}


def read_body_landmarks(path: str | os.PathLike, map_spec: str | os.PathLike | None = None, up: str | None = None):
    """Read a landmark file and name its points as the body's (:data:`mitrack.body.points.POINT_NAMES`).

    Parameters
    ----------
    path : str or Path
        ``.trc``, ``.c3d`` or ``.csv`` (:func:`mitrack.io.landmarks.read_landmarks`).
    map_spec : str or Path, optional
        A built-in map's name or a TOML map (:func:`name_map`). None: no map when the file
        already names body points, else the first built-in map that fits (:func:`detect_map`).
    up : {'y', 'z'}, optional
        The file's up axis (TRC and C3D; default as :func:`~mitrack.io.landmarks.read_landmarks`).

    Returns
    -------
    Landmarks
        Lab frame, metres, named as body points.
    """
    from ..io.landmarks import read_landmarks
    from .points import POINT_NAMES

    lm = read_landmarks(path, up=up)
    if map_spec is None and all(n in POINT_NAMES for n in lm.names):
        return lm
    return apply_map(lm, name_map(map_spec) if map_spec else detect_map(lm))
