"""Small, safe file I/O: atomic writes, images, pose tables.

Everything mitrack writes goes through an atomic write (temporary file in the same folder,
then ``os.replace``), so a killed process never leaves a half-written file that looks
complete.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from pathlib import Path

import numpy as np

from .toml import InputError


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (parents created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; finished files get normal permissions
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def write_npy(path: str | os.PathLike, array: np.ndarray) -> None:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array))
    atomic_write_bytes(path, buf.getvalue())


def encode_srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear RGB (H, W, 3) -> 8-bit sRGB, clipped."""
    import colour

    v = colour.cctf_encoding(np.clip(np.asarray(linear, np.float64), 0.0, 1.0), function="sRGB")
    return np.round(np.clip(v, 0, 1) * 255.0).astype(np.uint8)


def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write an 8-bit (H, W), (H, W, 3) RGB image as PNG atomically."""
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise TypeError(f"io.write_png(): expected uint8, got {img.dtype}")
    if img.ndim == 3:
        img = img[..., ::-1]  # RGB -> BGR for OpenCV
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise OSError(f"io.write_png(): could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an 8- or 16-bit RGB image as (H, W, 3) uint8/uint16, rows from the top.

    Decoded by :func:`mitrack.io.images.decode_image`: the decoder's own messages are kept
    off the terminal, and an unreadable, damaged or grey image is an :class:`InputError`
    naming the file.
    """
    from .images import decode_image

    return decode_image(path)


def write_table_csv(path: str | os.PathLike, header: list[str], rows: list[list]) -> None:
    """Write a CSV table atomically; floats with 9 significant digits."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row])
    atomic_write_text(path, buf.getvalue())


def read_csv_rows(path: str | os.PathLike) -> tuple[list[str], list[tuple[int, dict]]]:
    """Read a CSV with a header row: ``(header, [(line, row), ...])``.

    ``line`` is the row's line number in the file (the header is line 1), for messages;
    ``row`` maps every column to its text. A missing file, an empty file, a header with a
    blank or repeated column name, and a row with more or fewer cells than the header are
    :class:`InputError` naming the file (and the line). Cells stay text: turn them into
    numbers with :func:`mitrack.io.validate.parse_number` and friends.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, [])
            rows = [(reader.line_num, cells) for cells in reader if cells]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a readable CSV text file ({exc})") from None
    if not header:
        raise InputError(f"{path}: empty CSV (no header)")
    for name in header:
        if not name.strip():
            raise InputError(f"{path}: header: blank column name in {','.join(header)}")
        if header.count(name) > 1:
            raise InputError(f"{path}: header: column {name!r} appears twice")
    out = []
    for line, cells in rows:
        if len(cells) != len(header):
            raise InputError(f"{path}: line {line}: {len(cells)} cells, the header has {len(header)} columns")
        out.append((line, dict(zip(header, cells, strict=True))))
    return header, out


def read_table_csv(path: str | os.PathLike) -> tuple[list[str], list[dict]]:
    """Read a CSV with a header row into (header, rows as dicts of strings); checked as
    :func:`read_csv_rows`."""
    header, rows = read_csv_rows(path)
    return header, [row for _, row in rows]
