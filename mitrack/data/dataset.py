"""Datasets on disk: camera images of a movement, its scene, body, start pose and stage plan.

A dataset is a folder with a ``dataset.toml`` (format in ``docs/formats.md``, *Datasets*),
one image per frame and camera (``image_pattern``, e.g. ``cam{camera}/{frame:04d}.png``)
and optionally a ``truth.csv`` (synthetic data: the known pose of every frame). The same
folder can be assembled by hand from real footage. ``mitrack synth`` writes
``dataset.toml`` last, so a folder without it is an unfinished synthesis, never a dataset.

The tracker reads a dataset with :meth:`Dataset.load` and asks it for
:meth:`Dataset.target` images (linear RGB at render resolution), :meth:`Dataset.initial_q`
and :attr:`Dataset.stages` (a :class:`~mitrack.data.stages.StagePlan`).

The checks of ``dataset.toml``'s field groups live in :mod:`mitrack.data.dataset_fields`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.toml import InputError, Table, load_toml, resolve_path
from .dataset_fields import (
    DEFAULT_PATTERN,  # noqa: F401  (also importable from here)
    check_dataset_images,
    check_tracking_variables,
    initial_pose_from_landmarks,
    landmark_file,
    read_cameras,
    read_flight,
    read_landmark_ref,
    read_plates,
    read_shading_body,
    scene_camera_sizes,
)
from .stages import STAGE_GROUPS, Stage, StagePlan  # noqa: F401  (also importable from here)

DATASET_FILE = "dataset.toml"
FORMAT_VERSION = 1
TRANSFERS = ("sRGB", "BT.709", "linear")
_DATASET_KEYS = ("name", "description", "format_version", "fps", "frames", "first_frame",
                 "image_pattern", "cameras", "image_size", "transfer", "scene", "body", "truth", "flight",
                 "initial_pose_from", "initial_pose_from_map", "initial_pose_from_up",
                 "landmarks", "landmarks_map", "landmarks_up", "plates", "shading_body")  # fmt: skip
_SYNTH_KEYS = ("motion", "body_truth", "spp", "scale", "noise", "noise_space", "seed",
               "integrator", "max_depth", "iou_mean", "iou_min", "seconds_per_frame",
               "mitrack_version")  # fmt: skip


# ---------------------------------------------------------------------------- dataset
@dataclass(frozen=True)
class Dataset:
    """A dataset folder (see the module notes and ``docs/formats.md``).

    Attributes
    ----------
    root : Path
        The folder holding ``dataset.toml``.
    name : str
    fps : float
        Frames (or fields) per second.
    n_frames : int
    first_frame : int
        Frame numbers are ``first_frame .. first_frame + n_frames - 1``.
    cameras : tuple of str
        Camera names in the scene's order of use (images, per-camera lists).
    image_sizes : tuple of (int, int)
        ``(width, height)`` of each camera's images, pixels.
    image_pattern : str
        Image path relative to ``root``, with ``{camera}`` (name) and ``{frame}`` fields.
    transfer : str
        Encoding of the images: ``sRGB``, ``BT.709`` or ``linear``.
    scene, body : str
        Scene file and *tracking* body file as written in ``dataset.toml``.
    truth_file : str or None
        Truth CSV (key ``truth``; synthetic datasets), relative to ``root``.
    initial_pose : dict of str to float
        Pose of the first frame, metres and degrees (missing variables are 0).
    stages : StagePlan
    description : str
    synthesis : dict
        How ``mitrack synth`` made the data (provenance; empty for real footage).
    camera_sizes : tuple of (int, int)
        The scene cameras' ``(width, height)``; the images are these or a uniformly scaled
        copy (e.g. ``mitrack synth --scale 0.5``). Empty: same as ``image_sizes``.
    flight : tuple of (int, int) or None
        First and last frame (inclusive) in which the performer is airborne (key
        ``flight``): there the mass centre follows a parabola under gravity, which the
        tracker's start estimates use. None: unknown (linear extrapolation throughout).
    initial_pose_from : (str, str or None, str or None) or None
        ``initial_pose_from``, ``initial_pose_from_map`` and ``initial_pose_from_up`` as
        written: the landmark file whose first-frame landmarks gave ``initial_pose`` by
        inverse kinematics (None: ``initial_pose`` is the ``[initial_pose]`` table).
    landmarks : (str, str or None, str or None) or None
        ``landmarks``, ``landmarks_map`` and ``landmarks_up`` as written: 3D landmarks of the
        dataset's frames (:meth:`load_landmarks`), for start estimates by inverse kinematics.
    plates : dict of str to str (or list of two str)
        Camera name -> background plate (key ``plates``; interlaced: the two fields', for even
        and odd frames): the room without the performer (:meth:`plate`, :mod:`mitrack.score.plate`).
    shading_body : str or None
        Key ``shading_body``: a smooth body posed like the tracking body, whose renders give
        the shading ``mitrack colours`` divides out (:mod:`mitrack.score.photometric`).
    """

    root: Path
    name: str
    fps: float
    n_frames: int
    first_frame: int
    cameras: tuple
    image_sizes: tuple
    image_pattern: str
    transfer: str
    scene: str
    body: str
    truth_file: str | None
    initial_pose: dict
    stages: StagePlan
    description: str = ""
    synthesis: dict = field(default_factory=dict)
    camera_sizes: tuple = ()
    flight: tuple | None = None
    initial_pose_from: tuple | None = None
    landmarks: tuple | None = None
    plates: dict = field(default_factory=dict)
    shading_body: str | None = None

    # ------------------------------------------------------------------ reading
    @classmethod
    def load(cls, path: str | os.PathLike, check_images: bool = True) -> "Dataset":
        """Read and validate a dataset folder (or its ``dataset.toml``).

        Every key is checked (unknown keys are errors), the scene and tracking body are
        loaded, cameras must exist in the scene with the stated image size, stage and
        initial-pose variables must belong to the body, and with ``check_images`` every
        image must exist, be whole and RGB, and have the stated size (:meth:`check_images`).

        Raises
        ------
        InputError
            Naming the file and the field (or the image file).
        """
        path = Path(path)
        file = path / DATASET_FILE if path.is_dir() or path.suffix != ".toml" else path
        if not file.is_file() and file.parent.is_dir() and any(file.parent.iterdir()):
            raise InputError(f"{file}: missing: {file.parent} is not a complete dataset "
                             "(an unfinished mitrack synth? run it again to resume)")  # fmt: skip
        top = Table(load_toml(file), file)
        top.check_keys(("dataset", "initial_pose", "tracking", "stage", "synthesis"),
                       ("dataset", "stage"))  # fmt: skip
        d = top.sub("dataset")
        d.check_keys(_DATASET_KEYS, ("name", "fps", "frames", "cameras", "image_size", "scene", "body"))
        cams, sizes, pattern = read_cameras(d, FORMAT_VERSION)
        root = file.parent
        scene_ref, body_ref = d.str("scene"), d.str("body")
        truth = d.str("truth", "") or None
        if truth is not None and not (root / truth).is_file():
            raise d.error("truth", f"{root / truth}: file does not exist")

        from ..body.model import load_body
        from ..render.scene import load_scene

        spec = load_scene(resolve_path(scene_ref, file))
        body = load_body(resolve_path(body_ref, file))
        shading_ref = read_shading_body(d, file, body)
        camera_sizes = scene_camera_sizes(d, spec, cams, sizes)
        init = top.sub("initial_pose", required=False)
        init.check_keys(body.variables.names)
        initial = {k: init.num(k) for k in init.data}
        n_frames, first = d.int("frames", minimum=1), d.int("first_frame", 0)
        pose_from = read_landmark_ref(d, "initial_pose_from")
        if pose_from is not None:
            if top.has("initial_pose"):
                raise d.error("initial_pose_from", "and an [initial_pose] table: give one of them")
            initial = initial_pose_from_landmarks(d, pose_from, body, first)
        landmarks = read_landmark_ref(d, "landmarks")
        tracking = top.sub("tracking", required=False)
        tracking.check_keys(("variables",))
        stages = StagePlan.from_tables(top.subs("stage"), body, top)
        check_tracking_variables(tracking, stages.variables)
        synth = top.sub("synthesis", required=False)
        synth.check_keys(_SYNTH_KEYS)
        flight = read_flight(d, first, n_frames)
        ds = cls(root, d.str("name"), d.num("fps", positive=True), n_frames,
                 first, tuple(cams), tuple(tuple(s) for s in sizes), pattern,
                 d.str("transfer", "sRGB", choices=TRANSFERS), scene_ref, body_ref, truth,
                 initial, stages, d.str("description", ""), dict(synth.data),
                 tuple(camera_sizes), flight, pose_from, landmarks, read_plates(d, cams, sizes),
                 shading_ref)  # fmt: skip
        if check_images:
            ds.check_images()
        return ds

    def check_images(self) -> None:
        """Check every image before anything is tracked: it exists, is whole, is RGB and has
        its camera's size.

        PNGs are checked to the last byte of their image data (chunk CRCs, the inflated
        stream's length and filter bytes: :func:`mitrack.io.images.check_png`); other formats
        are decoded. No decoder message reaches the terminal. :meth:`load` calls this (unless
        ``check_images=False``); the tracker calls it again before it writes a run folder.

        Raises
        ------
        InputError
            Naming the image file (and its frame and camera when it is missing).
        """
        check_dataset_images([(f, c, name, self.image_path(f, c)) for f in self.frames
                              for c, name in enumerate(self.cameras)], self.image_sizes)  # fmt: skip

    # ------------------------------------------------------------------ access
    @property
    def frames(self) -> np.ndarray:
        """Frame numbers, shape (n_frames,)."""
        return np.arange(self.first_frame, self.first_frame + self.n_frames)

    def in_flight(self, frame: int) -> bool:
        """Whether the performer is airborne in ``frame`` (see ``flight``)."""
        return self.flight is not None and self.flight[0] <= frame <= self.flight[1]

    def time(self, frame: int) -> float:
        """Seconds since the first frame."""
        return (frame - self.first_frame) / self.fps

    @property
    def scene_path(self) -> Path:
        return resolve_path(self.scene, self.root / DATASET_FILE)

    @property
    def body_path(self) -> Path:
        return resolve_path(self.body, self.root / DATASET_FILE)

    def load_scene(self):
        """The :class:`~mitrack.render.scene.SceneSpec` of the dataset."""
        from ..render.scene import load_scene

        return load_scene(self.scene_path)

    def load_body(self):
        """The tracking :class:`~mitrack.body.model.BodyModel`."""
        from ..body.model import load_body

        return load_body(self.body_path)

    def load_shading_body(self):
        """The :class:`~mitrack.body.model.BodyModel` of key ``shading_body``, or None."""
        from ..body.model import load_body

        ref = self.shading_body
        return None if ref is None else load_body(resolve_path(ref, self.root / DATASET_FILE))

    def camera_index(self, cam: int | str) -> int:
        if isinstance(cam, str):
            if cam not in self.cameras:
                raise InputError(f"{self.root / DATASET_FILE}: no camera {cam!r} "
                                 f"(cameras: {', '.join(self.cameras)})")  # fmt: skip
            return self.cameras.index(cam)
        if not 0 <= int(cam) < len(self.cameras):
            raise IndexError(f"Dataset.camera_index(): camera {cam} out of range 0..{len(self.cameras) - 1}")
        return int(cam)

    def image_path(self, frame: int, cam: int | str) -> Path:
        """File of camera ``cam`` (index or name) at ``frame``."""
        if not self.first_frame <= int(frame) < self.first_frame + self.n_frames:
            raise IndexError(f"Dataset.image_path(): frame {frame} outside {self.first_frame}.."
                             f"{self.first_frame + self.n_frames - 1}")  # fmt: skip
        return self.root / self.image_pattern.format(camera=self.cameras[self.camera_index(cam)],
                                                     frame=int(frame))  # fmt: skip

    def image(self, frame: int, cam: int | str) -> np.ndarray:
        """The stored (encoded) image, RGB (H, W, 3) uint8 or uint16."""
        from ..io.files import read_image

        return read_image(self.image_path(frame, cam))

    def target(self, frame: int, cam: int | str, scale: float | None = None,
               size: tuple[int, int] | None = None) -> np.ndarray:  # fmt: skip
        """Target image for the score: decoded *linear* RGB, float32 (H, W, 3).

        Parameters
        ----------
        frame : int
        cam : int or str
        scale : float, optional
            Render scale relative to the scene camera's size ``(W, H)``, as
            :meth:`mitrack.calibration.camera.Camera.scaled`: the result is
            ``(round(H * scale), round(W * scale), 3)``. None: the stored image size.
        size : (int, int), optional
            Explicit ``(width, height)`` instead of ``scale``.

        Decoding happens before resizing (``cv2.INTER_AREA``), so pixels average radiance.
        """
        import cv2

        from ..io.colour import decode

        c = self.camera_index(cam)
        lin = decode(self.image(frame, c), self.transfer)
        h, w = lin.shape[:2]
        if size is None and scale is not None:
            W, H = (self.camera_sizes or self.image_sizes)[c]
            size = (max(1, round(W * scale)), max(1, round(H * scale)))
        if size is not None and tuple(size) != (w, h):
            lin = cv2.resize(lin, tuple(int(s) for s in size), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(lin, dtype=np.float32)

    def plate(self, cam: int | str, size: tuple[int, int], frame: int = 0) -> np.ndarray | None:
        """The camera's background plate for ``frame`` (interlaced: its field's, by the frame
        number's parity) decoded to linear RGB at ``size`` ``(width, height)`` (:meth:`target`'s
        decoding and resizing), float32 (H, W, 3); None without a plate."""
        from .plates import read_plate

        value = self.plates.get(self.cameras[self.camera_index(cam)])
        if value is None:
            return None
        return read_plate(self.root / (value if isinstance(value, str) else value[int(frame) % 2]), self.transfer, size)

    def initial_q(self, body=None) -> np.ndarray:
        """The initial pose in internal units (metres, radians), shape (n_variables,)."""
        body = body or self.load_body()
        return body.variables.pack(self.initial_pose, display=True)

    def load_landmarks(self):
        """The dataset's 3D landmarks (key ``landmarks``), named as the body's points; None without.

        Returns
        -------
        mitrack.io.landmarks.Landmarks or None
            Lab frame, metres, NaN where missing (:func:`mitrack.body.landmark_names.read_body_landmarks`).
        """
        if self.landmarks is None:
            return None
        return landmark_file(self.root / DATASET_FILE, self.landmarks)

    @property
    def has_truth(self) -> bool:
        return self.truth_file is not None

    def truth(self, body=None):
        """The known poses of a synthetic dataset.

        Returns
        -------
        Motion
            ``frames``, ``times`` (s) and ``q`` (F, n_variables) in metres and radians;
            ``display()`` gives metres and degrees.

        Raises
        ------
        InputError
            When the dataset has no truth file.
        """
        from .motion import read_motion_csv

        if self.truth_file is None:
            raise InputError(f"{self.root / DATASET_FILE}: dataset has no truth (dataset.truth)")
        return read_motion_csv(self.root / self.truth_file, body or self.load_body(), name=self.name)

    # ------------------------------------------------------------------ writing
    def to_toml(self) -> dict:
        """The ``dataset.toml`` content as plain TOML data."""
        sizes = [list(s) for s in self.image_sizes]
        d = {
            "name": self.name, "description": self.description,
            "format_version": FORMAT_VERSION, "fps": float(self.fps),
            "frames": int(self.n_frames), "first_frame": int(self.first_frame),
            "image_pattern": self.image_pattern, "cameras": list(self.cameras),
            "image_size": sizes[0] if all(s == sizes[0] for s in sizes) else sizes,
            "transfer": self.transfer, "scene": self.scene, "body": self.body,
        }  # fmt: skip
        if self.truth_file is not None:
            d["truth"] = self.truth_file
        if self.flight is not None:
            d["flight"] = [int(f) for f in self.flight]
        for key, ref in (("initial_pose_from", self.initial_pose_from), ("landmarks", self.landmarks)):
            if ref is not None:
                d.update({k: v for k, v in zip((key, f"{key}_map", f"{key}_up"), ref) if v is not None})
        if self.plates:
            d["plates"] = dict(self.plates)
        if self.shading_body is not None:
            d["shading_body"] = self.shading_body
        out = {"dataset": d}
        if self.initial_pose_from is None:
            out["initial_pose"] = {k: float(v) for k, v in self.initial_pose.items()}
        out.update({"tracking": {"variables": list(self.stages.variables)}, "stage": self.stages.to_toml()})
        if self.synthesis:
            out["synthesis"] = dict(self.synthesis)
        return out

    def save(self) -> Path:
        """Write ``root/dataset.toml`` atomically (the mark of a complete dataset)."""
        import tomli_w

        from ..io.files import atomic_write_text

        path = self.root / DATASET_FILE
        atomic_write_text(path, tomli_w.dumps(self.to_toml()))
        return path
