"""Background plates at import: the room without the performer, per camera.

A plate comes from ``--plate CAM=FILE`` (one image, or a video / image sequence of the empty
room whose per-pixel median is taken) or, with ``--plate-median``, from the imported frames
themselves: the per-pixel median over up to :data:`MEDIAN_FRAMES` frames spread over the
trial, which shows the room wherever the performer left a pixel free in more than half of
them (a performer who stays in one place for most of the trial stays in the plate: give a
clean frame instead). Plates are undistorted with their camera's maps and written
``plates/camCAM.png`` in the footage's encoding (interlaced footage: one plate per field,
line-doubled like the fields, ``plates/camCAM-field0.png`` and ``-field1.png``); how the tracker uses them:
:mod:`mitrack.score.plate`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import InputError
from .footage import IMAGE_SUFFIXES, Source, open_images, open_video, read_frames

#: Most frames whose per-pixel median makes a plate (evenly spread over the footage).
MEDIAN_FRAMES = 25
#: Plate file of a camera, relative to the dataset folder.
PLATE_PATTERN = "plates/cam{camera}.png"


@dataclass(frozen=True)
class PlateSource:
    """Where a camera's plate comes from.

    Attributes
    ----------
    camera : str
    where : str
        How the user named it, for messages (``--plate CAM=FILE`` or ``--plate-median``).
    image : Path or None
        A single image file; else ``source`` gives frames whose median is the plate.
    source : Source or None
    indices : tuple of int
        The frames of ``source`` to take the median over.
    """

    camera: str
    where: str
    image: Path | None
    source: Source | None
    indices: tuple


def _spread(indices, n: int = MEDIAN_FRAMES) -> tuple:
    """At most ``n`` of ``indices`` (sorted), evenly spread, first and last included."""
    indices = sorted(int(i) for i in indices)
    if len(indices) <= n:
        return tuple(indices)
    return tuple(indices[round(k)] for k in np.linspace(0, len(indices) - 1, n))


def plan_plates(settings, sources: list, frames: dict) -> list[PlateSource]:
    """The plate of every camera that has one, checked (the footage's size; nothing read yet).

    Parameters
    ----------
    settings : ImportSettings
    sources : list of Source
        The cameras' footage, in the dataset's camera order.
    frames : dict of str to list of int
        Per camera, the indices of its footage that are imported (for ``plate_median``).

    Raises
    ------
    InputError
        Naming ``--plate CAM=FILE``: a file that does not open, or whose size is not the
        camera's footage's.
    """
    from ..io.images import decode_image

    out = []
    for src in sources:
        cam, spec = src.camera, settings.plate.get(src.camera)
        if spec is None:
            if settings.plate_median:
                out.append(PlateSource(cam, "--plate-median", None, src, _spread(frames[cam])))
            continue
        where, path = f"--plate {cam}={spec}", Path(spec)
        if path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES:
            try:
                h, w = decode_image(path).shape[:2]
            except InputError as exc:
                raise InputError(f"{where}: {str(exc).replace(str(path) + ': ', '')}") from None
            plate = PlateSource(cam, where, path, None, ())
        else:
            try:
                s = open_images(cam, spec) if path.is_dir() or not path.is_file() else open_video(cam, path)
            except InputError as exc:
                raise InputError(f"{where}: {str(exc).split(': ', 1)[-1]}") from None
            (w, h), plate = s.size, PlateSource(cam, where, None, s, _spread(range(s.n_frames)))
        if (w, h) != tuple(src.size):
            raise InputError(f"{where}: is {w}x{h}, the camera's footage is {src.size[0]}x{src.size[1]}")
        out.append(plate)
    return out


def plate_image(plate: PlateSource) -> np.ndarray:
    """The plate as encoded (H, W, 3), uint8 or uint16: the image, or the per-pixel median
    of the source's frames (each channel on its own)."""
    from ..io.images import decode_image

    if plate.image is not None:
        return decode_image(plate.image)
    stack = np.stack([img for _, img in read_frames(plate.source, plate.indices)])
    return np.median(stack, axis=0).round().astype(stack.dtype)


def write_plates(plates: list[PlateSource], undistorters: dict, root: Path, write_image, parities=None) -> dict:
    """Undistort and write every plate; returns camera name -> file relative to ``root``.

    ``undistorters``: camera name -> its :class:`~mitrack.calibration.undistort.Undistorter`;
    ``write_image(path, rgb)`` writes one image atomically. With ``parities`` (interlaced
    footage: the row parities of the earlier and the later field) each plate is written
    twice, line-doubled from each field's rows as the frames are (before undistortion), and
    the camera's entry is the list of the two files, earlier field first: a field's target
    and its plate then show the room's fine detail alike.
    """
    from .footage import line_double

    out = {}
    for plate in plates:
        image, und = plate_image(plate), undistorters[plate.camera]
        (root / PLATE_PATTERN.format(camera=plate.camera)).parent.mkdir(parents=True, exist_ok=True)
        if parities is None:
            rel = PLATE_PATTERN.format(camera=plate.camera)
            write_image(root / rel, und.apply(image))
            out[plate.camera] = rel
            continue
        out[plate.camera] = []
        for k, parity in enumerate(parities):
            rel = PLATE_PATTERN.format(camera=plate.camera).replace(".png", f"-field{k}.png")
            write_image(root / rel, und.apply(line_double(image, parity)))
            out[plate.camera].append(rel)
    return out


def read_plate(path: Path, transfer: str, size: tuple[int, int]) -> np.ndarray:
    """A plate file decoded with the footage's ``transfer`` curve to linear RGB and resized
    (``cv2.INTER_AREA``, after decoding) to ``size`` ``(width, height)``, float32 (H, W, 3)."""
    import cv2

    from ..io.colour import decode
    from ..io.images import decode_image

    lin = decode(decode_image(path), transfer)
    if tuple(size) != lin.shape[1::-1]:
        lin = cv2.resize(lin, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(lin, dtype=np.float32)
