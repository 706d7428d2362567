"""The settings of ``mitrack import``: an ``IMPORT.toml`` and the command line over it.

An ``IMPORT.toml`` holds the command's options as keys (``docs/footage.md``): the scalars at
the top level and one table per repeated option, ``[video]``, ``[images]``, ``[offset]`` and
``[plate]``, keyed by camera name. It is read strictly (unknown keys are errors); its paths are relative
to its own folder. A value on the command line replaces the file's; ``--video``, ``--images``
``--offset`` and ``--plate`` replace the file's entry for that camera and add the others.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ..io.colour import TRANSFERS
from ..io.errors import InputError
from ..io.toml import Table, load_toml, resolve_path
from .footage import FIELD_ORDERS, parse_frames

#: Keys of an IMPORT.toml whose values are paths (relative to the file).
PATH_KEYS = ("calib", "out", "room", "landmarks", "body", "initial_pose")
#: Boolean keys.
FLAG_KEYS = ("plate_median",)
#: Scalar keys besides the paths.
OTHER_KEYS = ("name", "frames", "fields", "transfer", "fps", "landmarks_map", "landmarks_up")
#: Tables of per-camera values.
CAMERA_TABLES = ("video", "images", "offset", "plate")


@dataclass(frozen=True)
class ImportSettings:
    """What ``mitrack import`` does (defaults in one place; ``docs/footage.md``).

    Attributes
    ----------
    calib : str
        Calibration file (Calib.toml, OpenCV YAML/XML/JSON, DLT coefficients, a scene file).
    out : str
        Dataset folder to write (must be new or empty).
    video, images : dict of str to str
        Camera name -> video file / image folder or pattern, in the order given.
    offset : dict of str to int
        Camera name -> sync offset in frames (the camera's frame ``t + offset`` is common
        frame ``t``; missing: 0).
    plate : dict of str to str
        Camera name -> its background plate: an image of the room without the performer, or
        a video / image sequence of it (the per-pixel median of its frames).
    plate_median : bool
        Every camera without a ``plate``: the per-pixel median of the imported frames (the
        performer must have left each background pixel free in most of them).
    frames : str or None
        ``FIRST:STOP[:STEP]`` of the common frames (None: all of them).
    fields : str
        ``none`` (progressive), ``top`` or ``bottom`` (interlaced, that field first).
    transfer : str
        The footage's encoding (``sRGB``, ``BT.709`` or ``linear``), recorded in the dataset.
    fps : float or None
        Frame rate (needed for image sequences; overrides the videos' own).
    room : str or None
        Scene-format TOML whose lighting and surfaces the dataset's scene takes (None: default room).
    landmarks, landmarks_map, landmarks_up : str or None
        3D landmark file (TRC, C3D, CSV), its name map and up axis: body and initial pose.
    body : str or None
        Tracking body file (default: scaled from the landmarks, else the shipped body).
    initial_pose : str or None
        Motion CSV whose row of the first frame is the initial pose (instead of landmarks).
    name : str or None
        Dataset name (default: the output folder's name).
    """

    calib: str
    out: str
    video: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)
    offset: dict = field(default_factory=dict)
    plate: dict = field(default_factory=dict)
    plate_median: bool = False
    frames: str | None = None
    fields: str = "none"
    transfer: str = "sRGB"
    fps: float | None = None
    room: str | None = None
    landmarks: str | None = None
    landmarks_map: str | None = None
    landmarks_up: str | None = None
    body: str | None = None
    initial_pose: str | None = None
    name: str | None = None

    @property
    def cameras(self) -> list[str]:
        """Camera names in the order given (videos first, then image sequences)."""
        return list(self.video) + [c for c in self.images if c not in self.video]

    def check(self) -> "ImportSettings":
        """Refuse settings that contradict each other; returns self.

        Raises
        ------
        InputError
            Naming the option.
        """
        if not self.cameras:
            raise InputError("--video/--images: give at least one CAM=FILE")
        both = [c for c in self.images if c in self.video]
        if both:
            raise InputError(f"--images {both[0]}: camera {both[0]!r} also has a --video")
        unknown = [c for c in self.offset if c not in self.cameras]
        if unknown:
            raise InputError(f"--offset {unknown[0]}: no --video or --images for camera {unknown[0]!r}")
        unknown = [c for c in self.plate if c not in self.cameras]
        if unknown:
            raise InputError(f"--plate {unknown[0]}: no --video or --images for camera {unknown[0]!r}")
        if self.fields not in FIELD_ORDERS:
            raise InputError(f"--fields: {self.fields!r} is not one of {', '.join(FIELD_ORDERS)}")
        if self.transfer not in TRANSFERS:
            raise InputError(f"--transfer: {self.transfer!r} is not one of {', '.join(TRANSFERS)}")
        if self.fps is not None and not (self.fps > 0 and self.fps < float("inf")):
            raise InputError(f"--fps: must be a positive number, got {self.fps!r}")
        if self.landmarks_up not in (None, "y", "z"):
            raise InputError(f"--landmarks-up: {self.landmarks_up!r} is not one of y, z")
        if self.landmarks and self.initial_pose:
            raise InputError("--initial-pose: give --landmarks or --initial-pose, not both")
        if not self.landmarks and not self.initial_pose:
            raise InputError("--landmarks/--initial-pose: the first frame's pose is needed: give a landmark "
                             "file, or --initial-pose POSE.csv (with --body)")  # fmt: skip
        if parse_frames(self.frames)[2] != 1 and self.fields != "none":
            raise InputError(f"--frames {self.frames}: STEP must be 1 with --fields {self.fields} "
                             "(fields are equally spaced only in consecutive frames)")  # fmt: skip
        return self


def read_import_config(path: str | os.PathLike) -> dict:
    """The settings an ``IMPORT.toml`` gives (module notes), paths resolved against its folder.

    Returns
    -------
    dict
        Keys of :class:`ImportSettings` present in the file.
    """
    path = Path(path)
    top = Table(load_toml(path), path)
    top.check_keys(PATH_KEYS + OTHER_KEYS + FLAG_KEYS + CAMERA_TABLES)
    out: dict = {}
    for key in PATH_KEYS:
        if top.has(key):
            out[key] = str(resolve_path(top.str(key), path))
    for key in ("name", "fields", "transfer", "landmarks_map", "landmarks_up"):
        if top.has(key):
            out[key] = top.str(key)
    if top.has("frames"):
        out["frames"] = top.str("frames")
    if top.has("fps"):
        out["fps"] = top.num("fps", positive=True)
    lm_map = out.get("landmarks_map")
    if lm_map and lm_map.endswith(".toml"):  # a map file, not a built-in map's name
        out["landmarks_map"] = str(resolve_path(lm_map, path))
    for key in FLAG_KEYS:
        if top.has(key):
            out[key] = top.bool(key)
    for key in ("video", "images", "plate"):
        t = top.sub(key, required=False)
        out[key] = {cam: str(resolve_path(t.str(cam), path)) for cam in t.data}
    t = top.sub("offset", required=False)
    out["offset"] = {cam: t.int(cam) for cam in t.data}
    return out


def merge_settings(config: dict, cli: dict) -> ImportSettings:
    """Command-line values (``cli``: keys of :class:`ImportSettings`, None when not given)
    over an ``IMPORT.toml``'s (:func:`read_import_config`), checked (:meth:`ImportSettings.check`)."""
    merged = {k: v for k, v in config.items() if k not in CAMERA_TABLES}
    merged.update({k: v for k, v in cli.items() if v is not None and k not in CAMERA_TABLES})
    for key in CAMERA_TABLES:
        merged[key] = {**config.get(key, {}), **(cli.get(key) or {})}
    for key in ("calib", "out"):
        if not merged.get(key):
            raise InputError(f"--{key}: required (on the command line or in the --config file)")
    known = {f.name for f in fields(ImportSettings)}
    return replace(ImportSettings(merged["calib"], merged["out"]),
                   **{k: v for k, v in merged.items() if k in known}).check()  # fmt: skip
