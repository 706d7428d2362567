"""Footage in: camera videos and image sequences, their common frames, and interlaced fields.

A camera's footage is a :class:`Source`: a video that OpenCV's ``cv2.VideoCapture`` opens
(any container and codec its backend reads; frames decoded BGR and returned RGB), or a
sequence of image files (a folder, a ``printf`` pattern such as ``cam1/%04d.png``, or a glob
such as ``cam1/*.jpg``; in natural order, so ``img10`` follows ``img9``). Any size and
orientation: a portrait video is ``1080x1920`` as decoded (OpenCV applies the file's rotation
tag).

Synchronisation (``docs/footage.md``)
--------------------------------------
The cameras share one *common timeline* of frame numbers ``t``; camera ``c`` with offset
``o_c`` shows common frame ``t`` in its own frame ``t + o_c`` (the first frame of a file is
0). The usable frames are those every camera has: ``max(-o_c) <= t < min(n_c - o_c)``.

Fields
------
An interlaced frame holds two fields exposed half a frame period apart: the *top* field is
rows 0, 2, 4, ... and the *bottom* field rows 1, 3, 5, ...; the field order (``top``: the top
field is the earlier one; ``bottom``: the bottom field is) is a property of the camera and is
a setting. Field ``k`` (0: earlier, 1: later) of common frame ``t`` is at ``(t + k / 2) / fps``
and becomes dataset frame ``2 t + k`` at twice the frame rate.

Row ``r`` of the field with parity ``p`` (0 top, 1 bottom) is frame row ``v = 2 r + p``, so a
frame camera ``(fy, cy)`` seen on field rows is ``v_field = (v - p) / 2``: ``fy / 2`` and
``(cy - p) / 2``, with ``fx`` and ``cx`` unchanged, a camera whose pixels are not square and
whose ``cy`` differs by half a field row between the two fields. mitrack instead
*line-doubles* each field back onto the frame's rows (:func:`line_double`): output row ``R``
samples the field at field row ``(R - p) / 2``, linearly between the field's two nearest rows,
so that each field's own rows stay where they were exposed and the frame's camera describes
both fields exactly. This keeps one camera per view for all dataset frames (a dataset has
one scene camera per name) with the square pixels Mitsuba needs; the interpolated rows hold
no more detail than the field, and the tracker renders at a fraction of the size anyway.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
FIELD_ORDERS = ("none", "top", "bottom")
_PRINTF = re.compile(r"%(0?)(\d*)d")


def natural_key(text: str) -> list:
    """Sort key that orders the digits in names by value (``img9`` before ``img10``)."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", text)]


@dataclass(frozen=True)
class Source:
    """One camera's footage.

    Attributes
    ----------
    camera : str
        The camera's name in the calibration file.
    where : str
        How the user named it (``--video CAM=FILE``), for messages.
    path : Path
        The video file, or the first image.
    files : tuple of Path
        The image files in frame order (empty for a video).
    n_frames : int
    fps : float or None
        Frame rate from the video file (None for images or an unknown rate).
    size : (int, int)
        ``(width, height)`` of the decoded frames, pixels.
    """

    camera: str
    where: str
    path: Path
    files: tuple
    n_frames: int
    fps: float | None
    size: tuple

    @property
    def is_video(self) -> bool:
        return not self.files


def _capture(path: Path, where: str):
    """An opened ``cv2.VideoCapture`` (its backend's messages kept off the terminal)."""
    import cv2

    from ..io.images import captured_stderr

    if not path.is_file():
        raise InputError(f"{where}: file does not exist")
    with captured_stderr() as said:
        cap = cv2.VideoCapture(str(path))
        ok = cap.isOpened()
    if not ok:
        detail = "; ".join(line.strip() for line in said[0].splitlines() if line.strip())
        raise InputError(f"{where}: cannot open the video ({detail or 'not a video OpenCV reads'})")
    return cap


def open_video(camera: str, path: str | os.PathLike) -> Source:
    """A video :class:`Source`: its frame count, rate and decoded size (the first frame is read).

    Raises
    ------
    InputError
        The file is missing, does not open, or has no frame that decodes.
    """
    import cv2

    path, where = Path(path), f"--video {camera}={path}"
    cap = _capture(path, where)
    ok, frame = cap.read()
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    cap.release()
    if not ok or frame is None:
        raise InputError(f"{where}: the video has no frame OpenCV decodes")
    if n <= 0:  # a container without a frame count: count by decoding
        n = sum(1 for _ in _video_frames(path, where, None))
    size = (int(frame.shape[1]), int(frame.shape[0]))
    return Source(camera, where, path, (), n, fps if np.isfinite(fps) and fps > 0 else None, size)


def image_files(spec: str) -> list[Path]:
    """The image files of a folder, a ``printf`` pattern (``%04d``) or a glob, in frame order.

    A folder gives its files with an image suffix (:data:`IMAGE_SUFFIXES`) in natural order;
    a ``printf`` pattern the files whose number fits, in numeric order (the numbers must be
    consecutive); a glob (``*``, ``?``, ``[...]``) its matches in natural order.
    """
    p = Path(spec)
    if p.is_dir():
        return sorted((f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES), key=lambda f: natural_key(f.name))
    m = _PRINTF.search(p.name)
    if m:
        head, tail = p.name[: m.start()], p.name[m.end() :]
        rx = re.compile(re.escape(head) + r"(\d+)" + re.escape(tail) + "$")
        found = {}
        for f in p.parent.glob(head.replace("[", "[[]") + "*" + tail) if p.parent.is_dir() else ():
            hit = rx.match(f.name)
            if hit and (not m.group(2) or len(hit.group(1)) >= int(m.group(2))):
                found[int(hit.group(1))] = f
        numbers = sorted(found)
        gaps = [k for k in range(numbers[0], numbers[-1]) if k not in found] if numbers else []
        if gaps:
            raise InputError(f"{spec}: image number {gaps[0]} is missing (found {numbers[0]}..{numbers[-1]})")
        return [found[k] for k in numbers]
    if any(ch in p.name for ch in "*?["):
        return sorted(p.parent.glob(p.name), key=lambda f: natural_key(f.name))
    return []


def open_images(camera: str, spec: str) -> Source:
    """An image-sequence :class:`Source` (:func:`image_files`); the first image gives the size."""
    from ..io.images import decode_image

    where = f"--images {camera}={spec}"
    files = image_files(spec)
    if not files:
        raise InputError(f"{where}: no image files (a folder, a printf pattern such as "
                         "frames/%04d.png, or a glob such as frames/*.png)")  # fmt: skip
    h, w = decode_image(files[0]).shape[:2]
    return Source(camera, where, files[0], tuple(files), len(files), None, (int(w), int(h)))


def _video_frames(path: Path, where: str, wanted):
    """``(index, BGR frame)`` of a video, read in order; only ``wanted`` indices (a sorted
    sequence) are decoded (None: all)."""
    cap = _capture(path, where)
    try:
        wanted = None if wanted is None else list(wanted)
        last = None if wanted is None else (wanted[-1] if wanted else -1)
        keep = None if wanted is None else set(wanted)
        i = 0
        while last is None or i <= last:
            if keep is None or i in keep:
                ok, frame = cap.read()
            else:
                ok, frame = cap.grab(), None
            if not ok:
                if last is not None:
                    raise InputError(f"{where}: the video ends after {i} frames (frame {last} is needed)")
                return
            if frame is not None:
                yield i, frame
            i += 1
    finally:
        cap.release()


def read_frames(source: Source, indices):
    """``(index, RGB image (H, W, 3))`` for the sorted frame ``indices`` of ``source``.

    Video frames are 8-bit; image files keep their depth (8 or 16 bits). Every frame must
    have the source's size.
    """
    from ..io.images import decode_image

    if source.is_video:
        frames = ((i, np.ascontiguousarray(f[..., ::-1])) for i, f in _video_frames(source.path, source.where, indices))
    else:
        frames = ((i, decode_image(source.files[i])) for i in indices)
    for i, img in frames:
        h, w = img.shape[:2]
        if (w, h) != tuple(source.size):
            name = source.files[i] if source.files else f"{source.where}: frame {i}"
            raise InputError(f"{name}: is {w}x{h}, the camera's first frame is "
                             f"{source.size[0]}x{source.size[1]}")  # fmt: skip
        yield i, img


# ---------------------------------------------------------------------------- timeline
def parse_frames(text: str | None) -> tuple[int | None, int | None, int]:
    """``FIRST:STOP[:STEP]`` (either bound may be empty) -> ``(first, stop, step)``; None: all."""
    if text is None:
        return None, None, 1
    parts = str(text).split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        first, stop = (int(p) if p.strip() else None for p in parts[:2])
        step = int(parts[2]) if len(parts) == 3 and parts[2].strip() else 1
    except ValueError:
        raise InputError(f"--frames {text!r}: expected FIRST:STOP[:STEP] with integers") from None
    if step < 1 or (first is not None and stop is not None and stop <= first):
        raise InputError(f"--frames {text!r}: needs FIRST < STOP and STEP >= 1")
    return first, stop, step


def common_range(sources: list[Source], offsets: dict) -> tuple[int, int]:
    """``[lo, hi)`` of the common frames every camera has (module notes), given ``offsets``.

    Raises
    ------
    InputError
        When the offsets leave no common frame, listing each camera's frames.
    """
    lo = max(-int(offsets.get(s.camera, 0)) for s in sources)
    hi = min(s.n_frames - int(offsets.get(s.camera, 0)) for s in sources)
    if hi <= lo:
        spans = ", ".join(f"{s.camera} {-offsets.get(s.camera, 0)}..{s.n_frames - offsets.get(s.camera, 0) - 1}"
                          for s in sources)  # fmt: skip
        raise InputError(f"--offset: the offsets leave no common frame (common frames per camera: {spans})")
    return lo, hi


def select_frames(frames: tuple[int | None, int | None, int], lo: int, hi: int) -> list[int]:
    """The common frames ``FIRST, FIRST + STEP, ... < STOP`` within ``[lo, hi)``.

    Raises
    ------
    InputError
        When ``FIRST`` or ``STOP`` lies outside the common frames.
    """
    first, stop, step = frames
    first = lo if first is None else first
    stop = hi if stop is None else stop
    if not lo <= first < hi or not first < stop <= hi:
        raise InputError(f"--frames {first}:{stop}: outside the frames every camera has ({lo}:{hi})")
    return list(range(first, stop, step))


# ---------------------------------------------------------------------------- fields
def field_parities(order: str) -> tuple[int, int]:
    """Row parities (0: top field, rows 0, 2, ...; 1: bottom) of the earlier and later field."""
    if order not in ("top", "bottom"):
        raise ValueError(f"field_parities(): order must be 'top' or 'bottom', got {order!r}")
    return (0, 1) if order == "top" else (1, 0)


def line_double(frame: np.ndarray, parity: int) -> np.ndarray:
    """The field of ``parity`` of an interlaced ``frame``, line-doubled onto the frame's rows.

    Parameters
    ----------
    frame : ndarray, shape (H, W, ...) uint8, uint16 or float
    parity : {0, 1}
        0: the top field (rows 0, 2, ...), 1: the bottom field (rows 1, 3, ...).

    Returns
    -------
    ndarray, the shape and dtype of ``frame``
        Row ``R`` is the field sampled at field row ``(R - parity) / 2`` (linear between its
        two nearest rows, the first or last row beyond the ends): the field's own rows are
        copied unchanged, the rows between them are the mean of their neighbours.
    """
    field = np.asarray(frame)[parity::2]
    n, H = len(field), len(frame)
    r = np.clip((np.arange(H) - parity) / 2.0, 0.0, n - 1)
    i0 = np.floor(r).astype(int)
    i1 = np.minimum(i0 + 1, n - 1)
    w = (r - i0).reshape((-1,) + (1,) * (field.ndim - 1))
    out = field[i0] * (1.0 - w) + field[i1] * w
    if np.issubdtype(frame.dtype, np.integer):
        return np.rint(out).astype(frame.dtype)
    return out.astype(frame.dtype)


def split_fields(frame: np.ndarray, order: str) -> tuple[np.ndarray, np.ndarray]:
    """The earlier and the later field of an interlaced frame, each line-doubled (:func:`line_double`)."""
    return tuple(line_double(frame, p) for p in field_parities(order))
