"""Camera files users already have: Calib.toml, OpenCV YAML, plain DLT coefficients.

Formats
-------
``Calib.toml`` (Pose2Sim/anipose)
    One table per camera (``name``, ``size``, ``matrix``, ``distortions`` ``k1 k2 p1 p2
    [k3]`` (or 8 rational-model numbers; fisheye: ``k1..k4``), ``rotation`` as a Rodrigues
    vector world->camera, ``translation`` in metres world->camera, ``fisheye``), optional
    ``[metadata]``. Pose2Sim's variants all read: the Qualisys conversion (sizes as floats
    such as ``1088.0``), the checkerboard calibration (``rotation`` and ``translation`` as
    3x1 columns ``[[x], [y], [z]]``) and anipose's (a 3x3 ``rotation`` is accepted too).
    Read by :func:`read_calib` and written by :func:`write_calib`
    (the one reader and writer of this format); the ``[metadata]`` table is kept, so a file
    written by :func:`write_calib` comes back byte-identical from :func:`read_calib` ->
    :func:`write_calib`.
OpenCV YAML (``cv2.FileStorage``, EasyMocap layout)
    ``names`` (sequence of camera names), and per camera ``K_<name>`` (3x3),
    ``dist_<name>`` (1xN), ``R_<name>`` (Rodrigues 3x1, or a 3x3 matrix), ``Rot_<name>``
    (3x3, written for readers that want it), ``T_<name>`` (3x1, metres), ``W_<name>``,
    ``H_<name>`` (image size in pixels). ``.xml`` and ``.json`` work the same way.
DLT coefficient files (``.dlt``, ``.txt``)
    One camera per line: an optional name, then the 11 coefficients ``L1..L11``
    (whitespace or commas); ``#`` starts a comment. Coefficients map world metres to pixels
    in the OpenCV convention (origin at the top-left pixel centre, v down).

mitrack scene files (a ``[scene]`` table and ``[[camera]]`` tables)
    :func:`read_cameras` reads their cameras (:func:`read_scene_cameras`).

Control-point and image-point CSVs are read by :mod:`mitrack.calibration.points`.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import cv2
import numpy as np

from ..io.toml import InputError, Table, load_toml
from ..io.validate import parse_number
from .camera import Camera, check_rotation

# The point-file readers live in mitrack.calibration.points; importable from here as before.
from .points import parse_named_paths, parse_size, read_control_csv, read_points_csv  # noqa: F401

TOML_SUFFIXES = (".toml",)
YAML_SUFFIXES = (".yml", ".yaml", ".xml", ".json")
DLT_SUFFIXES = (".dlt", ".txt")
#: Keys of a Calib.toml camera table.
CAMERA_KEYS = ("name", "size", "matrix", "distortions", "rotation", "translation", "fisheye")
_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


# ---------------------------------------------------------------------------- dispatch
def read_cameras(path: str | os.PathLike, size=None) -> list[Camera]:
    """Read cameras from a Calib.toml, OpenCV YAML/XML/JSON or DLT file (by suffix).

    Parameters
    ----------
    path : str or Path
    size : (int, int), optional
        Image ``(width, height)``; needed for DLT files and YAML files without ``W_/H_``.
    """
    suffix = Path(path).suffix.lower()
    if suffix in TOML_SUFFIXES:
        if "scene" in load_toml(path):
            return read_scene_cameras(path)
        return read_calib(path)[0]
    if suffix in YAML_SUFFIXES:
        return read_opencv_yaml(path, size=size)
    if suffix in DLT_SUFFIXES:
        if size is None:
            raise InputError(f"{path}: a DLT file has no image size; give it (--size WxH)")
        return cameras_from_dlt(read_dlt(path), size, path)
    raise InputError(
        f"{path}: unknown camera file type {suffix!r} (use {', '.join(TOML_SUFFIXES + YAML_SUFFIXES + DLT_SUFFIXES)})"
    )


def write_cameras(cameras: list[Camera], path: str | os.PathLike) -> None:
    """Write cameras in the format given by the suffix of ``path`` (as :func:`read_cameras`)."""
    suffix = Path(path).suffix.lower()
    if suffix in TOML_SUFFIXES:
        write_calib(cameras, path)
    elif suffix in YAML_SUFFIXES:
        write_opencv_yaml(cameras, path)
    elif suffix in DLT_SUFFIXES:
        write_dlt(dlt_from_cameras(cameras, path), path)
    else:
        raise InputError(f"{path}: unknown camera file type {suffix!r}")


# ---------------------------------------------------------------------------- Calib.toml
def read_calib(path: str | os.PathLike) -> tuple[list[Camera], dict | None]:
    """Read a Pose2Sim/anipose Calib.toml: cameras (file order kept) and ``[metadata]`` (or None).

    Every table with a camera key (:data:`CAMERA_KEYS`) is a camera (read by
    :meth:`Camera.from_table`, its table key the default name), so a camera table without
    ``matrix`` is an error naming that key; the only other table allowed is ``[metadata]``.
    """
    data = load_toml(path)
    for key, value in data.items():
        if not isinstance(value, dict):
            raise InputError(f"{path}: {key}: expected a camera table or [metadata], got {value!r}")
        if key != "metadata" and not set(value) & set(CAMERA_KEYS):
            raise InputError(f"{path}: {key}: not a camera table (none of the keys "
                             f"{', '.join(CAMERA_KEYS)}) and not [metadata]")  # fmt: skip
    # a table with any camera key is a camera: one without `matrix` is reported as such
    cameras = [Camera.from_table(Table(value, path, key), default_name=key)
               for key, value in data.items() if key != "metadata"]  # fmt: skip
    if not cameras:
        raise InputError(f"{path}: no camera tables found")
    seen = set()
    for cam in cameras:
        if cam.name in seen:
            raise InputError(f"{path}: camera name {cam.name!r} appears twice")
        seen.add(cam.name)
    return cameras, data.get("metadata")


def read_scene_cameras(path: str | os.PathLike) -> list[Camera]:
    """The ``[[camera]]`` tables of a mitrack scene file (file order), without their exposures.

    Only the cameras are read (by :meth:`Camera.from_table`); the rest of the scene is the
    scene reader's (:func:`mitrack.render.scene_file.load_scene`).
    """
    top = Table(load_toml(path), path)
    cams = []
    for t in top.subs("camera"):
        ct = Table({k: v for k, v in t.data.items() if k != "exposure"}, t.file, t.where)
        ct.check_keys(CAMERA_KEYS, ("name", "size", "matrix", "rotation", "translation"))
        cam = Camera.from_table(ct)
        if any(c.name == cam.name for c in cams):
            raise ct.error("name", f"duplicate camera {cam.name!r}")
        cams.append(cam)
    if not cams:
        raise top.error("camera", "a scene file without [[camera]] tables has no cameras")
    return cams


def write_calib(cameras: list[Camera], path: str | os.PathLike, metadata=None) -> None:
    """Write a Pose2Sim/anipose Calib.toml (atomically) with an optional ``[metadata]``.

    Each camera is written under its original table key (or its name), in list order.
    """
    import tomli_w

    from ..io.files import atomic_write_bytes

    doc = {cam.table_key or cam.name: cam.to_calib_table() for cam in cameras}
    if metadata:
        doc["metadata"] = dict(metadata)
    atomic_write_bytes(Path(path), tomli_w.dumps(doc).encode())


# ---------------------------------------------------------------------------- OpenCV YAML
def _node_name(cam: Camera, path) -> str:
    if not _NODE_NAME.match(cam.name):
        raise InputError(
            f"{path}: camera name {cam.name!r} cannot be an OpenCV FileStorage key "
            "(letters, digits, '_' and '-' only, not starting with a digit)"
        )
    return cam.name


def write_opencv_yaml(cameras: list[Camera], path: str | os.PathLike) -> None:
    """Write cameras as OpenCV FileStorage nodes (layout in the module docstring)."""
    from ..io.files import atomic_write_text

    path = Path(path)
    fmt = {".xml": cv2.FILE_STORAGE_FORMAT_XML, ".json": cv2.FILE_STORAGE_FORMAT_JSON}.get(
        path.suffix.lower(), cv2.FILE_STORAGE_FORMAT_YAML
    )
    fs = cv2.FileStorage(path.name, cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | fmt)
    names = [_node_name(c, path) for c in cameras]
    fs.startWriteStruct("names", cv2.FileNode_SEQ)
    for n in names:
        fs.write("", n)
    fs.endWriteStruct()
    for n, cam in zip(names, cameras, strict=True):
        if cam.fisheye:
            raise InputError(f"{path}: camera {n!r}: fisheye cameras cannot be written as YAML")
        fs.write(f"K_{n}", np.asarray(cam.matrix, np.float64))
        fs.write(f"dist_{n}", np.asarray(cam.distortions, np.float64).reshape(1, -1))
        fs.write(f"R_{n}", np.asarray(cam.rotation, np.float64).reshape(3, 1))
        fs.write(f"Rot_{n}", cam.R)
        fs.write(f"T_{n}", np.asarray(cam.translation, np.float64).reshape(3, 1))
        fs.write(f"W_{n}", int(cam.size[0]))
        fs.write(f"H_{n}", int(cam.size[1]))
    atomic_write_text(path, fs.releaseAndGetString())


def read_opencv_yaml(path: str | os.PathLike, size=None) -> list[Camera]:
    """Read cameras from OpenCV FileStorage nodes (layout in the module docstring).

    Without a ``names`` sequence the cameras are those with a ``K_<name>`` node, in file
    order. ``size`` is the fallback image size when ``W_<name>``/``H_<name>`` are missing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        msg = str(exc.__cause__ or exc).strip().splitlines()[-1]
        raise InputError(f"{path}: malformed OpenCV file: {msg}") from None
    if not fs.isOpened():
        raise InputError(f"{path}: cannot be opened by cv2.FileStorage")
    node = fs.getNode("names")
    if not node.empty():
        if not node.isSeq():
            raise InputError(f"{path}: names: expected a sequence of camera names")
        names = [node.at(i).string() for i in range(node.size())]
    else:
        names = [k[2:] for k in fs.root().keys() if k.startswith("K_")]
    if not names:
        raise InputError(f"{path}: no cameras (no 'names' sequence and no K_<name> nodes)")
    if len(set(names)) != len(names):
        raise InputError(f"{path}: names: a camera name appears twice: {names}")

    def mat(key, shapes, required=True):
        n = fs.getNode(key)
        if n.empty():
            if required:
                raise InputError(f"{path}: {key}: missing node")
            return None
        try:
            m = n.mat()
        except cv2.error:
            m = None
        if m is None:
            raise InputError(f"{path}: {key}: expected an opencv-matrix of numbers")
        if m.shape not in shapes:
            raise InputError(f"{path}: {key}: expected a matrix of shape {' or '.join(map(str, shapes))}, "
                             f"got {m.shape}")  # fmt: skip
        if not np.isfinite(m).all():
            bad = np.asarray(m, np.float64).ravel()[~np.isfinite(np.asarray(m, np.float64).ravel())][0]
            raise InputError(f"{path}: {key}: must hold finite numbers, got {float(bad)!r}")
        return np.asarray(m, np.float64)

    cams = []
    for n in names:
        K = mat(f"K_{n}", [(3, 3)])
        dist = mat(f"dist_{n}", [(1, k) for k in (4, 5, 8)] + [(k, 1) for k in (4, 5, 8)], required=False)
        R = mat(f"R_{n}", [(3, 3), (3, 1), (1, 3)], required=False)
        if R is None:
            R = mat(f"Rot_{n}", [(3, 3)])
        if R.shape == (3, 3):
            check_rotation(R, str(path), f"R_{n}")
            R = cv2.Rodrigues(R)[0]
        T = mat(f"T_{n}", [(3, 1), (1, 3)])
        wh = []
        for key in (f"W_{n}", f"H_{n}"):
            v = fs.getNode(key)
            if not v.empty() and not (v.isInt() or v.isReal()):
                raise InputError(f"{path}: {key}: expected a number of pixels, got {v.string()!r}")
            wh.append(None if v.empty() else v.real())
        if None in wh:
            if size is None:
                raise InputError(f"{path}: W_{n}/H_{n}: missing image size; give it (--size WxH)")
            wh = list(size)
        if any(not (math.isfinite(v) and v > 0 and v == int(v)) for v in wh):
            raise InputError(f"{path}: W_{n}/H_{n}: not positive integers: {wh}")
        cams.append(
            Camera(n, (int(wh[0]), int(wh[1])), K, np.zeros(4) if dist is None else dist.ravel(), R.ravel(), T.ravel())
        )
    fs.release()
    return cams


# ---------------------------------------------------------------------------- DLT files
def read_dlt(path: str | os.PathLike) -> list[tuple[str, np.ndarray]]:
    """Read a DLT coefficient file: ``[(name, L (11,)), ...]`` in file order.

    A line that starts with a non-number, or has 12 fields, starts with the camera name;
    a line of 11 numbers has none and the camera is called ``cam<k>`` (k counts cameras).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    out: list[tuple[str, np.ndarray]] = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        fields = [f for f in re.split(r"[\s,]+", line.split("#", 1)[0].strip()) if f]
        if not fields:
            continue
        named = len(fields) == 12 or not _is_number(fields[0])
        name, numbers = (fields[0], fields[1:]) if named else (f"cam{len(out) + 1}", fields)
        if len(numbers) != 11:
            raise InputError(
                f"{path}: line {lineno}: expected 11 DLT coefficients (optionally after a "
                f"name), got {len(numbers)}" + (f" after the name {name!r}" if named else "")
            )
        L = np.array([parse_number(text, f"{path}: line {lineno}: L{i + 1}") for i, text in enumerate(numbers)])
        if any(name == n for n, _ in out):
            raise InputError(f"{path}: line {lineno}: camera name {name!r} appears twice")
        out.append((name, L))
    if not out:
        raise InputError(f"{path}: no DLT coefficient lines")
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_dlt(items: list[tuple[str, np.ndarray]], path: str | os.PathLike) -> None:
    """Write ``[(name, L (11,)), ...]`` one camera per line, 17 significant digits."""
    from ..io.files import atomic_write_text

    lines = ["# name L1 L2 L3 L4 L5 L6 L7 L8 L9 L10 L11 (world metres -> pixels, v down)"]
    for name, L in items:
        L = np.asarray(L, np.float64).ravel()
        if L.shape != (11,) or re.search(r"[\s,#]", name) or not name:
            raise InputError(f"{path}: camera {name!r}: need a name without spaces and 11 numbers")
        lines.append(" ".join([name] + [f"{v:.17g}" for v in L]))
    atomic_write_text(path, "\n".join(lines) + "\n")


def cameras_from_dlt(items, size, path="DLT") -> list[Camera]:
    """Cameras (general K, no distortion) back-computed from DLT coefficients."""
    from .dlt import camera_from_projection, projection_from_dlt

    cams = []
    for name, L in items:
        cam = camera_from_projection(projection_from_dlt(L), size, name)
        if not cam:
            raise InputError(f"{path}: camera {name!r}: {cam.reason}")
        cams.append(cam)
    return cams


def dlt_from_cameras(cameras: list[Camera], path="DLT") -> list[tuple[str, np.ndarray]]:
    """The 11 DLT coefficients of each camera's ``K [R | t]``; lens distortion is refused."""
    from .dlt import dlt_from_projection

    out = []
    for cam in cameras:
        if np.any(np.asarray(cam.distortions, float) != 0):
            raise InputError(
                f"{path}: camera {cam.name!r}: has lens distortion, which the 11-parameter "
                "DLT cannot hold (calibrate with --model restricted or dlt)"
            )
        try:
            out.append((cam.name, dlt_from_projection(cam.projection_matrix)))
        except ValueError as exc:
            raise InputError(f"{path}: camera {cam.name!r}: {exc}") from None
    return out
