"""Reading images safely: whole files only, RGB only, and no decoder chatter on the terminal.

A PNG is checked here without a decoder (:func:`check_png`): every chunk's CRC, the
header, and the whole compressed image stream inflated and measured against the size the
header promises, so a truncated file or damaged image data is an
:class:`~mitrack.io.errors.InputError` naming the file before any tracking starts. Other
formats (and PNGs, when their pixels are needed) are decoded by OpenCV from the file's
bytes with the process's standard error redirected for the call, because libpng and
OpenCV print their own lines (``libpng error: IDAT: CRC error``) straight to file
descriptor 2; what they said becomes part of mitrack's one-line message instead.

Images must be RGB: a one-channel (grey) or grey-and-alpha image is refused, as the
dataset format says RGB; an alpha channel of an RGBA image is ignored.
"""

from __future__ import annotations

import contextlib
import os
import struct
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np

from .errors import InputError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Samples per pixel of each PNG colour type (palette images decode to RGB).
_PNG_SAMPLES = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}
#: Adam7 passes: (x start, y start, x step, y step).
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2))


def _png_raw_size(width: int, height: int, bits_per_pixel: int, interlaced: bool) -> int:
    """Bytes of the inflated PNG stream: every scanline's filter byte plus its pixels."""

    def rows(w: int, h: int) -> int:
        return 0 if w == 0 or h == 0 else h * (1 + (w * bits_per_pixel + 7) // 8)

    if not interlaced:
        return rows(width, height)
    return sum(rows((width - x0 + dx - 1) // dx, (height - y0 + dy - 1) // dy) for x0, y0, dx, dy in _ADAM7)


def check_png(path: str | os.PathLike) -> tuple[int, int, int]:
    """Check a PNG file's structure and image data without decoding its pixels.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    (int, int, int)
        ``(width, height, channels)``, channels as OpenCV decodes them (palette: 3).

    Raises
    ------
    InputError
        Naming the file: not a PNG, truncated, a chunk with a wrong CRC, no image data, image
        data that does not inflate or holds fewer or more bytes than the header says, or a
        scanline with an unknown filter type.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read image ({exc.strerror})") from None
    if data[:8] != PNG_SIGNATURE:
        raise InputError(f"{path}: not a PNG file (no PNG signature)")
    pos, header, idat, ended = 8, None, [], False
    while pos < len(data):
        if pos + 8 > len(data):
            raise InputError(f"{path}: truncated PNG (chunk header cut at byte {pos})")
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        end = pos + 12 + length
        if end > len(data):
            raise InputError(f"{path}: truncated PNG (a chunk at byte {pos} runs past the end, {len(data)} bytes)")
        body = data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(kind + body) != crc:
            raise InputError(f"{path}: damaged PNG ({kind.decode('latin-1')!r} chunk fails its CRC check)")
        if header is None and kind != b"IHDR":
            raise InputError(f"{path}: damaged PNG (first chunk is not IHDR)")
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body[:13]) if length == 13 else None
            if header is None:
                raise InputError(f"{path}: damaged PNG (IHDR of {length} bytes)")
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            ended = True
            break
        pos = end
    if not ended:
        raise InputError(f"{path}: truncated PNG (no IEND chunk)")
    width, height, depth, colour, _, _, interlace = header
    if colour not in _PNG_SAMPLES or width == 0 or height == 0:
        raise InputError(f"{path}: damaged PNG (header: {width}x{height}, colour type {colour})")
    if not idat:
        raise InputError(f"{path}: damaged PNG (no image data)")
    expected = _png_raw_size(width, height, _PNG_SAMPLES[colour] * depth, bool(interlace))
    inflater = zlib.decompressobj()
    try:
        raw = inflater.decompress(b"".join(idat), expected + 1)
    except zlib.error as exc:
        raise InputError(f"{path}: damaged PNG image data ({exc})") from None
    if len(raw) != expected or not inflater.eof:
        raise InputError(f"{path}: damaged PNG image data ({len(raw)} bytes where the header "
                         f"needs {expected}{'' if inflater.eof else ', stream not finished'})")  # fmt: skip
    if not interlace:
        filters = np.frombuffer(raw, np.uint8)[:: expected // height]
        if np.any(filters > 4):
            row = int(np.flatnonzero(filters > 4)[0])
            raise InputError(f"{path}: damaged PNG image data (row {row}: filter type {int(filters[row])})")
    return int(width), int(height), _PNG_CHANNELS[colour]


def png_size(path: str | os.PathLike) -> tuple[int, int] | None:
    """``(width, height)`` of a whole, undamaged PNG (:func:`check_png`),
    None otherwise."""
    try:
        return check_png(path)[:2]
    except InputError:
        return None


@contextlib.contextmanager
def captured_stderr():
    """Redirect file descriptor 2 (C libraries' stderr) for a block; yields a list that
    receives what was written, as text, when the block ends.

    Meant for short decoder calls: whatever another thread writes to stderr meanwhile is
    captured too (mitrack reads images from one thread).
    """
    out: list[str] = []
    if sys.stderr is not None:
        sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no file descriptor 2: nothing to keep quiet
        yield out
        out.append("")
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def decode_image(path: str | os.PathLike) -> np.ndarray:
    """Decode an 8- or 16-bit image file to RGB, shape (H, W, 3), uint8 or uint16.

    The bytes are decoded by ``cv2.imdecode`` with the decoder's messages captured; a file
    that does not decode, or a grey image, is an :class:`InputError` naming the file (and
    what the decoder said).
    """
    import cv2

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read image ({exc.strerror})") from None
    with captured_stderr() as said:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if img is None:
        if data[:8] == PNG_SIGNATURE:
            check_png(path)  # raises with the precise reason
        detail = "; ".join(line.strip() for line in said[0].splitlines() if line.strip())
        raise InputError(f"{path}: cannot decode image ({detail or 'not an image file OpenCV reads'})")
    channels = 1 if img.ndim == 2 else img.shape[2]
    check_channels(path, channels)
    if img.shape[2] == 4:
        img = img[..., :3]
    return np.ascontiguousarray(img[..., ::-1])


def check_channels(path, channels: int) -> None:
    """Refuse images that are not RGB (3 channels, or 4 with an ignored alpha)."""
    if channels not in (3, 4):
        kind = {1: "one-channel (grey)", 2: "grey-and-alpha"}.get(channels, f"{channels}-channel")
        raise InputError(f"{path}: {kind} image; mitrack needs RGB images (convert it to RGB)")


def check_image(path: str | os.PathLike) -> tuple[int, int]:
    """Check that an image file is whole and RGB; returns its ``(width, height)`` in pixels.

    PNGs (by their signature, whatever the suffix) are checked by :func:`check_png`, without
    decoding pixels; other formats are decoded by :func:`decode_image`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: image file does not exist")
    with open(path, "rb") as f:
        png = f.read(8) == PNG_SIGNATURE
    if png:
        w, h, channels = check_png(path)
        check_channels(path, channels)
        return w, h
    h, w = decode_image(path).shape[:2]
    return w, h
