"""``mitrack import``: a dataset folder from calibrated footage (walk-through: ``docs/footage.md``).

Every input is read and checked before anything is written (calibration, footage, sizes,
offsets, frames, room, body, initial pose); then the frames are decoded, split into fields if
interlaced (:mod:`mitrack.data.footage`), undistorted once onto pinhole cameras
(:mod:`mitrack.calibration.undistort`) and written as PNGs with the footage's transfer curve
recorded, followed by ``scene.toml`` (the undistorted cameras in the room), the body, a copy
of the landmark file, ``footage.toml`` (where every frame came from) and ``dataset.toml``
last, so that a folder without it is an unfinished import, never a dataset (an import run
again over an unfinished one starts afresh).

Dataset frame numbers: progressive footage with ``STEP`` 1 keeps the common frame numbers
``t`` (so a landmark file numbered like the videos lines up); with a ``STEP`` the dataset
frame ``t // STEP``; interlaced footage the field number ``2 t + k`` (``k`` 0 for the earlier
field) at twice the frame rate.
"""

from __future__ import annotations

import copy
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import InputError
from ..io.toml import load_toml, resolve_path
from .dataset import DATASET_FILE, Dataset
from .dataset_fields import DEFAULT_PATTERN
from .footage import field_parities, line_double, open_images, open_video, read_frames
from .import_config import ImportSettings
from .plates import plan_plates, write_plates

SCENE_FILE = "scene.toml"
BODY_FILE = "body.toml"
SHADING_BODY_FILE = "body-smooth.toml"  # the tracking body's smooth twin: the shading of mitrack colours
FOOTAGE_FILE = "footage.toml"
#: Written first and removed last: a folder holding it is an unfinished import, which a new
#: import may overwrite.
UNFINISHED = ".unfinished-import"
#: The room of a dataset imported without ``--room``: a grey floor at z = 0 under a uniform
#: white environment, no lamps (docs/footage.md).
DEFAULT_ROOM = {
    "scene": {"description": "the default room of mitrack import: a floor and uniform ambient light"},
    "environment": {"ambient": 0.5, "floor": {"height": 0.0, "size": [20.0, 20.0], "colour": [0.3, 0.3, 0.3]}},
}


@dataclass(frozen=True)
class Plan:
    """Everything checked and decided before writing (see :func:`plan_import`).

    Attributes
    ----------
    settings : ImportSettings
    sources : list of Source
        Per camera, in the dataset's camera order.
    undistorters : list of Undistorter
    common : list of int
        The selected common frames ``t``.
    numbers : list of (int, int, int or None)
        Per dataset frame: its number, its common frame ``t``, and the row parity of its
        field (None: progressive).
    fps : float
        The dataset's frame (field) rate.
    scene : dict
        The scene document to write (room plus the undistorted cameras).
    body : object
        The tracking :class:`~mitrack.body.model.BodyModel`; ``body_doc`` the scaled body to
        write (None: ``settings.body`` or the shipped body is referenced), ``shading_doc``
        the shipped smooth twin scaled alike (the dataset's ``shading_body``) or None.
    initial_pose : dict
        Pose of the first dataset frame, metres and degrees.
    plates : list of PlateSource
        The cameras' background plates (:mod:`mitrack.data.plates`).
    """

    settings: ImportSettings
    sources: list
    undistorters: list
    common: list
    numbers: list
    fps: float
    scene: dict
    body: object
    body_doc: dict | None
    shading_doc: dict | None
    initial_pose: dict
    plates: list


# ---------------------------------------------------------------------------- checks
def _calibration(settings: ImportSettings, sources) -> list:
    """The calibrated camera of each source (by name), its size equal to the footage's."""
    from ..calibration.files import DLT_SUFFIXES, cameras_from_dlt, read_cameras, read_dlt

    calib = Path(settings.calib)
    if calib.suffix.lower() in DLT_SUFFIXES:  # no sizes in the file: each camera's footage gives it
        items = dict(read_dlt(calib))
        names = list(items)
        cams = {s.camera: cameras_from_dlt([(s.camera, items[s.camera])], s.size, calib)[0]
                for s in sources if s.camera in items}  # fmt: skip
    else:
        found = read_cameras(calib, size=sources[0].size)
        cams, names = {c.name: c for c in found}, [c.name for c in found]
    out = []
    for s in sources:
        if s.camera not in cams:
            raise InputError(f"{s.where}: no camera {s.camera!r} in {calib} (its cameras: {', '.join(names)})")
        cam = cams[s.camera]
        if tuple(cam.size) != tuple(s.size):
            raise InputError(f"{s.where}: frames are {s.size[0]}x{s.size[1]}, camera {s.camera!r} of {calib} is "
                             f"{cam.size[0]}x{cam.size[1]} (a rotated or rescaled video?)")  # fmt: skip
        out.append(cam)
    return out


def _frame_rate(settings: ImportSettings, sources) -> float:
    """The footage's frame rate: ``fps`` if given, else the videos' (which must agree)."""
    if settings.fps is not None:
        return float(settings.fps)
    rates = {s.camera: s.fps for s in sources if s.is_video and s.fps}
    if not rates:
        raise InputError("--fps: the frame rate is needed (image sequences, or videos without one)")
    first = next(iter(rates.values()))
    for cam, r in rates.items():
        if abs(r - first) > 1e-3 * first:
            raise InputError(f"--video {cam}: {r:g} fps, but another camera has {first:g} fps "
                             "(give --fps to override the files' rates)")  # fmt: skip
    return first


def _numbering(settings: ImportSettings, common: list[int], fps: float) -> tuple[list, float]:
    """Dataset frame numbers, common frames and field parities (module notes), and their rate."""
    from .footage import parse_frames

    if settings.fields == "none":
        step = parse_frames(settings.frames)[2]
        return [(t // step, t, None) for t in common], fps / step
    parities = field_parities(settings.fields)
    return [(2 * t + k, t, parities[k]) for t in common for k in (0, 1)], 2.0 * fps


def _room(settings: ImportSettings, name: str, cameras) -> dict:
    """The scene document: the room's tables (or :data:`DEFAULT_ROOM`) and the cameras,
    validated by loading it as a scene file."""
    from ..render.scene_file import load_scene

    room = copy.deepcopy(DEFAULT_ROOM)
    if settings.room:
        room = load_toml(settings.room)
        room.pop("camera", None)  # the imported cameras replace any the room file has
    room.setdefault("scene", {}).setdefault("name", name)
    room["camera"] = [{"name": c.name, "size": [int(v) for v in c.size], "matrix": np.asarray(c.matrix).tolist(),
                       "distortions": [0.0, 0.0, 0.0, 0.0], "rotation": np.asarray(c.rotation, float).tolist(),
                       "translation": np.asarray(c.translation, float).tolist(), "exposure": 1.0}
                      for c in cameras]  # fmt: skip
    import tomli_w

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / SCENE_FILE
        path.write_text(tomli_w.dumps(room))
        try:
            load_scene(path)
        except InputError as exc:
            where = settings.room or "the default room"
            raise InputError(f"--room {where}: as a scene: {str(exc).replace(str(path) + ': ', '')}") from None
    return room


def _body_and_pose(settings: ImportSettings, first: int) -> tuple[object, dict | None, dict | None, dict]:
    """The tracking body, the documents of a body scaled to landmarks and of its smooth twin
    scaled alike (None unless the shipped body is scaled), and the pose of common frame
    ``first``, metres and degrees."""
    from ..body.model import default_body_path, load_body

    body, doc, smooth = None, None, None
    if settings.body:
        body = load_body(settings.body)
    if settings.landmarks:
        from ..body.from_landmarks import scale_body
        from ..body.ik import solve_ik
        from ..body.landmark_names import read_body_landmarks

        lm = read_body_landmarks(settings.landmarks, settings.landmarks_map, settings.landmarks_up)
        if body is None:
            doc, _ = scale_body(lm, None, None, "imported")
            smooth, _ = scale_body(lm, load_body(default_body_path(smooth=True)), None, "imported-smooth")
            body = _load_doc(doc)
        if first not in [int(f) for f in lm.frames]:
            raise InputError(f"--landmarks {settings.landmarks}: no frame {first} (the first imported frame; "
                             f"its frames {int(lm.frames[0])}..{int(lm.frames[-1])})")  # fmt: skip
        r = solve_ik(body, lm, frames=[first])
        if not r.ok[0]:
            raise InputError(f"--landmarks {settings.landmarks}: frame {first}: inverse kinematics failed: "
                             f"{r.reason[0]}")  # fmt: skip
        return body, doc, smooth, dict(zip(body.variables.names, body.variables.to_display(r.q[0]).tolist()))
    body = body or load_body(default_body_path())
    return body, None, None, _pose_row(settings.initial_pose, body, first)


def _load_doc(doc: dict):
    """A body document (:func:`mitrack.body.from_landmarks.scale_body`) loaded as a body."""
    from ..body.from_landmarks import write_body
    from ..body.model import load_body

    with tempfile.TemporaryDirectory() as tmp:
        return load_body(write_body(doc, Path(tmp) / BODY_FILE))


def _pose_row(path: str, body, first: int) -> dict:
    """The row of ``frame == first`` of a motion CSV (or its only row), metres and degrees."""
    from .motion import read_motion_csv

    motion = read_motion_csv(path, body)
    rows = [i for i, f in enumerate(motion.frames) if int(f) == first]
    if not rows and len(motion.frames) != 1:
        raise InputError(f"--initial-pose {path}: no row of frame {first} (the first imported frame) "
                         "and more than one row")  # fmt: skip
    q = motion.q[rows[0] if rows else 0]
    return dict(zip(body.variables.names, body.variables.to_display(q).tolist()))


def plan_import(settings: ImportSettings) -> Plan:
    """Read and check every input of an import (nothing is written).

    Raises
    ------
    InputError
        One line naming the option or file: a video that does not open, a camera missing
        from the calibration, footage whose size differs from its camera's, offsets that
        leave no common frame, frames outside the common ones, a bad room, body or pose.
    """
    from ..calibration.undistort import Undistorter
    from .footage import common_range, parse_frames, select_frames

    frames = parse_frames(settings.frames)
    out = Path(settings.out)
    unfinished = (out / UNFINISHED).is_file() and not (out / DATASET_FILE).exists()
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not unfinished:
        raise InputError(f"--out {out}: exists and is not an empty folder (import into a new folder)")
    sources = [open_video(c, settings.video[c]) if c in settings.video else open_images(c, settings.images[c])
               for c in settings.cameras]  # fmt: skip
    cameras = _calibration(settings, sources)
    fps = _frame_rate(settings, sources)
    common = select_frames(frames, *common_range(sources, settings.offset))
    numbers, rate = _numbering(settings, common, fps)
    undistorters = [Undistorter.for_camera(c) for c in cameras]
    scene = _room(settings, settings.name or out.name, [u.camera for u in undistorters])
    body, doc, smooth, pose = _body_and_pose(settings, common[0])
    plates = plan_plates(settings, sources, {s.camera: [t + settings.offset.get(s.camera, 0) for t in common]
                                             for s in sources})  # fmt: skip
    return Plan(settings, sources, undistorters, common, numbers, rate, scene, body, doc, smooth, pose, plates)


# ---------------------------------------------------------------------------- writing
def _write_image(path: Path, rgb: np.ndarray) -> None:
    """An 8- or 16-bit RGB image as PNG, atomically."""
    import cv2

    from ..io.files import atomic_write_bytes

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise OSError(f"could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def write_images(plan: Plan, progress: bool = False) -> None:
    """Decode, split, undistort and write every camera's frames (dataset frame numbering)."""
    from tqdm import tqdm

    root = Path(plan.settings.out)
    by_frame: dict[int, list] = {}
    for number, t, parity in plan.numbers:
        by_frame.setdefault(t, []).append((number, parity))
    bar = tqdm(total=len(plan.numbers) * len(plan.sources), disable=not progress, unit="image")
    for source, und in zip(plan.sources, plan.undistorters, strict=True):
        offset = int(plan.settings.offset.get(source.camera, 0))
        for i, frame in read_frames(source, [t + offset for t in plan.common]):
            for number, parity in by_frame[i - offset]:
                image = frame if parity is None else line_double(frame, parity)
                path = root / DEFAULT_PATTERN.format(camera=source.camera, frame=number)
                path.parent.mkdir(parents=True, exist_ok=True)
                _write_image(path, und.apply(image))
                bar.update(1)
    bar.close()


def _provenance(plan: Plan) -> dict:
    """``footage.toml``: the sources, offsets, frame mapping and the calibrated cameras."""
    s = plan.settings
    plates = {p.camera: p.where.split("=", 1)[1] if "=" in p.where else "median of the imported frames"
              for p in plan.plates}  # fmt: skip
    return {
        "calib": str(Path(s.calib).resolve()), "fields": s.fields, "transfer": s.transfer,
        "frames": s.frames or "", "footage_fps": plan.fps / (2.0 if s.fields != "none" else 1.0),
        "common_frames": [int(plan.common[0]), int(plan.common[-1])],
        "camera": [{"name": src.camera, "source": src.where.split("=", 1)[1],
                    "kind": "video" if src.is_video else "images", "offset": int(s.offset.get(src.camera, 0)),
                    "plate": plates.get(src.camera, "none"),
                    "calibrated": und.source.to_calib_table()}
                   for src, und in zip(plan.sources, plan.undistorters, strict=True)],
        "frame": [{"number": int(n), "common_frame": int(t), "field_rows": "all" if p is None else
                   ("top" if p == 0 else "bottom")} for n, t, p in plan.numbers],
    }  # fmt: skip


def import_footage(settings: ImportSettings, progress: bool = False) -> Dataset:
    """Write the dataset folder of ``settings`` (module notes) and return it, loaded back.

    Raises
    ------
    InputError
        For any bad input, before anything is written (:func:`plan_import`).
    """
    import tomli_w

    from ..body.from_landmarks import write_body
    from ..io.files import atomic_write_text
    from ..io.toml import portable_path
    from .stages import StagePlan

    plan = plan_import(settings)
    root = Path(settings.out)
    root.mkdir(parents=True, exist_ok=True)
    (root / UNFINISHED).write_text("mitrack import writes this folder; run it again if it was interrupted\n")
    write_images(plan, progress)
    parities = None if settings.fields == "none" else field_parities(settings.fields)
    plate_files = write_plates(plan.plates, {s.camera: u for s, u in zip(plan.sources, plan.undistorters)}, root,
                               _write_image, parities)  # fmt: skip
    header = "# Written by mitrack import (docs/footage.md); format: docs/formats.md, scene files.\n"
    atomic_write_text(root / SCENE_FILE, header + tomli_w.dumps(plan.scene))
    if plan.body_doc is not None:
        write_body(plan.body_doc, root / BODY_FILE)
        body_ref = BODY_FILE
    else:
        body_ref = portable_path(plan.body.path, root)
    if plan.shading_doc is not None:
        write_body(plan.shading_doc, root / SHADING_BODY_FILE)
    pose_from = landmarks = None
    if settings.landmarks:
        copied = root / ("landmarks" + Path(settings.landmarks).suffix.lower())
        shutil.copyfile(settings.landmarks, copied)
        lm_map = settings.landmarks_map
        if lm_map and Path(lm_map).suffix == ".toml":
            lm_map = portable_path(resolve_path(lm_map), root)
        if all(n == t for n, t, _ in plan.numbers):  # the landmarks' frame numbers are the dataset's
            pose_from = landmarks = (copied.name, lm_map, settings.landmarks_up)
    atomic_write_text(root / FOOTAGE_FILE, tomli_w.dumps(_provenance(plan)))
    sizes = tuple(tuple(int(v) for v in u.camera.size) for u in plan.undistorters)
    name = settings.name or root.resolve().name
    ds = Dataset(root, name, plan.fps, len(plan.numbers), int(plan.numbers[0][0]), tuple(settings.cameras), sizes,
                 DEFAULT_PATTERN, settings.transfer, SCENE_FILE, body_ref, None, plan.initial_pose,
                 StagePlan.default(plan.body.variables.names, plan.body),
                 description=f"mitrack import of {len(plan.sources)} cameras, " + (
                     "progressive" if settings.fields == "none" else f"interlaced, {settings.fields} field first"),
                 camera_sizes=sizes, initial_pose_from=pose_from, landmarks=landmarks, plates=plate_files,
                 shading_body=SHADING_BODY_FILE if plan.shading_doc is not None else None)  # fmt: skip
    ds.save()
    (root / UNFINISHED).unlink()
    return Dataset.load(root / DATASET_FILE)
