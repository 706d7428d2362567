"""Point files for calibration and reconstruction, and the command-line values that name them.

Formats
-------
Control points (``name,x,y,z``)
    One row per point of the control object: a unique name and its world coordinates in
    metres (lab frame, Z up).
Image points (``[frame,]name,u,v``)
    Pixels in the OpenCV convention (origin at the centre of the top-left pixel, v down; or
    v up from the bottom row with ``v_up``); an optional integer ``frame`` column.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..io.toml import InputError


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``"768x576"`` -> ``(768, 576)``."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m or int(m.group(1)) == 0 or int(m.group(2)) == 0:
        raise InputError(f"{option}: expected WIDTHxHEIGHT in pixels (e.g. 768x576), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def parse_named_paths(items: list[str], option: str = "--image") -> list[tuple[str, Path]]:
    """``["cam1=a.csv", ...]`` -> ``[("cam1", Path("a.csv")), ...]``, order kept."""
    out: list[tuple[str, Path]] = []
    for item in items or []:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise InputError(f"{option}: expected NAME=POINTS.csv, got {item!r}")
        if any(name == n for n, _ in out):
            raise InputError(f"{option}: camera {name!r} given twice")
        out.append((name, Path(path)))
    if not out:
        raise InputError(f"{option}: give at least one NAME=POINTS.csv")
    return out


def _read_columns(path, columns, optional=()) -> list[tuple[int, dict]]:
    from ..io.files import read_csv_rows

    header, rows = read_csv_rows(path)
    header = [h.strip() for h in header]
    missing = [c for c in columns if c not in header]
    unknown = [h for h in header if h not in columns and h not in optional]
    if missing or unknown:
        raise InputError(
            f"{path}: header: expected columns {','.join(list(optional) + list(columns))}, got {','.join(header)}"
        )
    return [(line, {k.strip(): (v or "").strip() for k, v in r.items()}) for line, r in rows]


def _number(path, lineno, row, key) -> float:
    from ..io.validate import parse_number

    return parse_number(row[key], f"{path}: line {lineno}: point {row.get('name')!r}: {key}")


def read_control_csv(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Control points ``name,x,y,z`` (metres, lab frame): names and (N, 3) array."""
    names, xyz = [], []
    for lineno, row in _read_columns(path, ("name", "x", "y", "z")):
        if not row["name"]:
            raise InputError(f"{path}: line {lineno}: empty point name")
        if row["name"] in names:
            raise InputError(f"{path}: line {lineno}: point {row['name']!r} appears twice")
        names.append(row["name"])
        xyz.append([_number(path, lineno, row, k) for k in ("x", "y", "z")])
    if not names:
        raise InputError(f"{path}: no control points")
    return names, np.array(xyz, dtype=np.float64).reshape(-1, 3)


def read_points_csv(path: str | os.PathLike, size, v_up=False, frames=False):
    """Image points ``[frame,]name,u,v`` (pixels) -> list of ``(frame, name, (u, v))``.

    Parameters
    ----------
    path : str or Path
    size : (int, int)
        Image ``(width, height)``; points must lie in the image, ``[-0.5, W - 0.5]``.
    v_up : bool
        v measured upward from the bottom row: converted to ``v = H - 1 - v``.
    frames : bool
        Accept an optional ``frame`` column (integers); without it the frame is 0.
    """
    w, h = size
    out, seen = [], set()
    for lineno, row in _read_columns(path, ("name", "u", "v"), ("frame",) if frames else ()):
        frame = 0
        if "frame" in row:
            from ..io.validate import parse_integer

            frame = parse_integer(row["frame"], f"{path}: line {lineno}: frame")
        name = row["name"]
        if not name:
            raise InputError(f"{path}: line {lineno}: empty point name")
        if (frame, name) in seen:
            raise InputError(
                f"{path}: line {lineno}: point {name!r} appears twice"
                + (f" in frame {frame}" if "frame" in row else "")
            )
        seen.add((frame, name))
        u, v = _number(path, lineno, row, "u"), _number(path, lineno, row, "v")
        if v_up:
            v = h - 1 - v
        if not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
            raise InputError(
                f"{path}: line {lineno}: point {name!r} at ({u:g}, {v:g}) px is outside the "
                f"{w}x{h} image (wrong --size or --v-up?)"
            )
        out.append((frame, name, (u, v)))
    return out
