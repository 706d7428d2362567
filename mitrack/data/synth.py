"""Synthetic datasets: a motion rendered with the *truth* body, encoded like a camera.

:func:`synthesise` poses the smooth truth body (``reference-male-smooth``: lofted tubes, not
the tracking model's ellipsoids) at every frame of a motion, path-traces every camera of a
scene with its lamps and shadows at high spp, encodes like a camera (transfer curve, 8-bit,
optional Gaussian noise) and writes a dataset folder (``docs/formats.md``, *Datasets*).

Order of writing, so that an interrupted run is resumable and never looks complete:
``.synth.json`` (the settings; a rerun with other settings into the same folder is refused),
``truth.csv``, the images (each written atomically; existing complete PNGs of the right size
are skipped), ``contact_sheet.png``, and ``dataset.toml`` last.

Noise model (``noise``, ``noise_space``): zero-mean Gaussian with standard deviation
``noise`` as a fraction of full scale, added per pixel and channel either to the encoded
values before 8-bit quantisation (``encoded``, default: like analogue video noise) or to the
linear image before encoding (``linear``: like photon/read noise). Seeded per frame and
camera from ``seed``.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..io.toml import InputError, load_toml
from .dataset import DATASET_FILE, DEFAULT_PATTERN, Dataset, png_size, portable_path
from .stages import StagePlan

MARKER = ".synth.json"
CONTACT_SHEET = "contact_sheet.png"
TRUTH_FILE = "truth.csv"


@dataclass(frozen=True)
class SynthSettings:
    """How a dataset is rendered and encoded.

    Attributes
    ----------
    spp : int
        Samples per pixel (rendered in chunks of ``chunk_spp`` with distinct seeds).
    scale : float
        Image size relative to the scene's camera sizes (1: the cameras' full resolution).
    noise : float
        Gaussian noise standard deviation, fraction of full scale (0: none).
    noise_space : str
        ``encoded`` or ``linear`` (see the module notes).
    seed : int
        Seeds the renders and the noise.
    transfer : str
        ``sRGB`` or ``BT.709`` (camera encoding of the 8-bit images).
    integrator : str
        Mitsuba integrator for the images (``path``: shadows and interreflection).
    max_depth : int
        Path depth (0: the scene's setting).
    chunk_spp : int
    """

    spp: int = 64
    scale: float = 1.0
    noise: float = 0.0
    noise_space: str = "encoded"
    seed: int = 0
    transfer: str = "sRGB"
    integrator: str = "path"
    max_depth: int = 0
    chunk_spp: int = 16

    def __post_init__(self):
        checks = [
            ("--spp", self.spp, self.spp >= 1, "an integer >= 1"),
            ("--scale", self.scale, 0 < self.scale <= 4, "in (0, 4]"),
            ("--noise", self.noise, 0 <= self.noise < 1, "in [0, 1)"),
            ("--seed", self.seed, self.seed >= 0, "an integer >= 0"),
            ("--noise-space", self.noise_space, self.noise_space in ("encoded", "linear"), "encoded or linear"),
            ("--transfer", self.transfer, self.transfer in ("sRGB", "BT.709"), "sRGB or BT.709"),
            ("max_depth", self.max_depth, self.max_depth >= 0, "an integer >= 0"),
            ("chunk_spp", self.chunk_spp, self.chunk_spp >= 1, "an integer >= 1"),
        ]  # fmt: skip
        for name, value, ok, needs in checks:
            # NaN fails every comparison, so it lands here too
            if not ok:
                raise InputError(f"{name}: must be {needs}, got {value!r}")


@dataclass
class SynthReport:
    """What :func:`synthesise` did.

    Attributes
    ----------
    dataset : Dataset
    rendered, skipped : int
        Images rendered now, and complete images found from an earlier run.
    seconds_per_frame : float
        Wall time per rendered frame (all cameras), 0 when nothing was rendered.
    iou : ndarray, shape (n_frames, n_cameras)
        Silhouette IoU of truth vs tracking body at the truth poses.
    contact_sheet : Path
    warnings : list of str
    """

    dataset: Dataset
    rendered: int
    skipped: int
    seconds_per_frame: float
    iou: np.ndarray
    contact_sheet: Path
    warnings: list = field(default_factory=list)


# ---------------------------------------------------------------------------- checks
def check_motion(motion, body, scene_spec=None, floor: float = 0.0,
                 margin_px: float = 0.0) -> list[str]:  # fmt: skip
    """Problems of a motion: body below the floor or out of a camera's view.

    Every frame is posed with ``body``; its joint centres and the vertices of a coarse body
    mesh must lie above ``floor`` (lab z, metres), and project inside every camera's image
    (``margin_px`` from the border, in front of the camera).

    Returns
    -------
    list of str
        One line per (frame, check) that fails; empty when the motion is fine.
    """
    from ..body.kinematics import Kinematics
    from ..body.mesh import body_mesh

    kin = Kinematics(body)
    mesh = body_mesh(body, "coarse")
    problems = []
    for f, q in zip(motion.frames, motion.q, strict=True):
        pts = np.vstack([kin.joint_centres(q),
                         kin.transform_points(q, mesh.vertices, mesh.segment)])  # fmt: skip
        low = pts[:, 2].min()
        if low <= floor:
            problems.append(f"frame {f}: body {-(low - floor) * 1000:.0f} mm below the floor")
        for cam in scene_spec.cameras if scene_spec is not None else []:
            zc = (pts @ cam.R.T + cam.translation)[:, 2]
            uv = cam.project(pts)
            w, h = cam.size
            m = margin_px
            out = (zc <= 0) | (uv[:, 0] < m - 0.5) | (uv[:, 0] > w - 0.5 - m) | \
                  (uv[:, 1] < m - 0.5) | (uv[:, 1] > h - 0.5 - m)  # fmt: skip
            if out.any():
                problems.append(f"frame {f}: {int(out.sum())} body points outside camera "
                                f"{cam.name!r} ({w}x{h})")  # fmt: skip
    return problems


def silhouette_iou(scene_a, scene_b, q: np.ndarray) -> np.ndarray:
    """Silhouette IoU of two bodies at the same pose in every camera.

    Parameters
    ----------
    scene_a, scene_b : Scene
        Same scene spec and render scale, different bodies with the same variables.
    q : ndarray, shape (n_variables,)
        Pose, metres and radians.

    Returns
    -------
    ndarray, shape (n_cameras,)
        ``|A & B| / |A | B|`` of the masks (pixel-centre ray casts); NaN where both are empty.
    """
    from ..render.renderer import Renderer

    scene_a.set_pose(q)
    scene_b.set_pose(q)
    ra, rb = Renderer(scene_a), Renderer(scene_b)
    out = []
    for c in range(len(scene_a.cameras)):
        a, b = ra.mask(c), rb.mask(c)
        union = np.count_nonzero(a | b)
        out.append(np.count_nonzero(a & b) / union if union else math.nan)
    return np.array(out)


# ---------------------------------------------------------------------------- images
def encode_camera(linear: np.ndarray, settings: SynthSettings, rng) -> np.ndarray:
    """Linear RGB (H, W, 3) -> 8-bit camera image (H, W, 3) uint8 with optional noise."""
    from ..io.colour import encode

    lin = np.asarray(linear, np.float64)
    s = settings
    if s.noise > 0 and s.noise_space == "linear":
        lin = lin + rng.normal(0.0, s.noise, lin.shape)
    v = encode(lin, s.transfer)
    if s.noise > 0 and s.noise_space == "encoded":
        v = v + rng.normal(0.0, s.noise, v.shape)
    return np.clip(np.rint(np.clip(v, 0, 1) * 255.0), 0, 255).astype(np.uint8)


def _seed(base: int, frame: int, cam: int, chunk: int) -> int:
    return (base * 1_000_003 + frame * 1009 + cam * 101 + chunk) % (2**31)


def contact_sheet(ds: Dataset, path: Path, max_height: int = 2400) -> Path:
    """Frames (rows) x cameras (columns) grid of downscaled images with labels (PNG)."""
    import cv2

    from ..io.files import read_image, write_png

    n = ds.n_frames
    w0, h0 = ds.image_sizes[0]
    th = int(max(24, min(h0, 192, (max_height - 4) // n - 4)))
    tw = int(round(w0 * th / h0))
    gap = 4
    sheet = np.full((n * (th + gap) + gap, len(ds.cameras) * (tw + gap) + gap, 3), 40, np.uint8)
    for i, f in enumerate(ds.frames):
        for c, name in enumerate(ds.cameras):
            img = cv2.resize(read_image(ds.image_path(f, c))[..., :3].astype(np.uint8), (tw, th),
                             interpolation=cv2.INTER_AREA)  # fmt: skip
            if th >= 48:
                cv2.putText(img, f"{f} {name}", (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                            (255, 255, 160), 1, cv2.LINE_AA)  # fmt: skip
            y, x = gap + i * (th + gap), gap + c * (tw + gap)
            sheet[y : y + th, x : x + tw] = img
    write_png(path, sheet)
    return path


# ---------------------------------------------------------------------------- synthesis
def _select_frames(motion, frames: tuple[int | None, int | None] | None):
    if frames is None:
        return motion
    a, b = frames
    keep = np.flatnonzero((motion.frames >= (a if a is not None else -(2**62)))
                          & (motion.frames < (b if b is not None else 2**62)))  # fmt: skip
    if keep.size == 0:
        raise InputError(f"--frames {a}:{b}: selects no frame of motion {motion.name!r} "
                         f"(frames {motion.frames[0]}..{motion.frames[-1]})")  # fmt: skip
    return motion.select(keep)


def synthesise(motion_source, scene, out, body_truth=None, body_track=None,
               settings: SynthSettings = SynthSettings(), frames=None, progress: bool = True,
               allow_out_of_view: bool = False) -> SynthReport:  # fmt: skip
    """Render a motion into a dataset folder (resumable).

    Parameters
    ----------
    motion_source : str or Motion
        A preset name, a motion CSV path, or a :class:`~mitrack.data.motion.Motion` of the truth
        body's variables.
    scene : str or Path
        Scene file.
    out : str or Path
        Dataset folder (created; an unfinished synth there with the same settings resumes).
    body_truth, body_track : str or Path, optional
        Bodies that render the images / that the tracker should use (defaults: the shipped
        smooth body / ellipsoid body). They must have the same pose variables.
    settings : SynthSettings
    frames : (int or None, int or None), optional
        Half-open range ``[a, b)`` of frame numbers to keep.
    progress : bool
        Show a tqdm progress bar.
    allow_out_of_view : bool
        Warn instead of failing when the body leaves a view or goes below the floor.

    Raises
    ------
    InputError
        Bad scene/body/motion files, bad settings, a motion out of view, or an ``out``
        folder holding something else. Nothing is written before all inputs are checked.
    """
    from tqdm import tqdm

    from .. import __version__
    from ..body.model import default_body_path, load_body
    from ..render.scene import Scene, load_scene
    from .motion import Motion, load_motion

    # --- check every input before anything is written
    spec = load_scene(scene)
    # paths as given (str keeps a leading ./, which tells ./scenes/... from the shipped scenes/...)
    truth_body = load_body(body_truth or default_body_path(smooth=True))
    track_body = load_body(body_track or default_body_path())
    if truth_body.variables.names != track_body.variables.names:
        raise InputError(f"--body-track {track_body.path}: its pose variables differ from "
                         f"the truth body's ({truth_body.path})")  # fmt: skip
    if isinstance(motion_source, Motion):
        motion = motion_source
    else:
        motion = load_motion(str(motion_source), truth_body)
    motion = _select_frames(motion, frames)
    if np.any(np.diff(motion.frames) != 1):
        gap = int(np.flatnonzero(np.diff(motion.frames) != 1)[0])
        raise InputError(f"--motion {motion_source if isinstance(motion_source, str) else motion.name}: "
                         f"frame: frame numbers must be consecutive, {motion.frames[gap]} is followed "
                         f"by {motion.frames[gap + 1]}")  # fmt: skip
    problems = check_motion(motion, truth_body, spec)
    if problems and not allow_out_of_view:
        raise InputError(f"motion {motion.name!r} in scene {spec.path}: {len(problems)} "
                         f"problems, e.g. {'; '.join(problems[:3])} "
                         "(--allow-out-of-view to go on)")  # fmt: skip
    for p in problems:
        print(f"mitrack synth: warning: {p}", file=sys.stderr)

    # --- the folder: new, or a resumable synth with identical settings
    out = Path(out)
    truth_text = motion.csv_text()
    record = {
        "motion": motion.name, "scene": str(spec.path.resolve()),
        "body_truth": str(truth_body.path.resolve()), "body_track": str(track_body.path.resolve()),
        "frames": [int(motion.frames[0]), int(motion.frames[-1])], "settings": asdict(settings),
        "truth_sha256": hashlib.sha256(truth_text.encode()).hexdigest(),
    }  # fmt: skip
    marker = out / MARKER
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not marker.is_file():
            raise InputError(f"--out {out}: folder is not empty and holds no mitrack synth "
                             f"({MARKER}); choose a new folder")  # fmt: skip
        old = json.loads(marker.read_text())
        if old != record:
            diff = sorted(k for k in record if old.get(k) != record[k])
            raise InputError(f"--out {out}: holds a synth with other settings "
                             f"({', '.join(diff)}); choose a new folder or delete it")  # fmt: skip
    from ..io.files import atomic_write_text, write_png

    atomic_write_text(marker, json.dumps(record, indent=1))
    atomic_write_text(out / TRUTH_FILE, truth_text)

    # --- render what is missing
    sspec = spec.with_render(max_depth=settings.max_depth or spec.render.max_depth)
    rscene = Scene(sspec, truth_body, scale=settings.scale)
    tscene = Scene(sspec, track_body, scale=settings.scale)
    sizes = tuple(tuple(int(x) for x in c.size) for c in rscene.cameras)
    ds = Dataset(out, motion.name, motion.fps or 50.0, len(motion.frames), int(motion.frames[0]),
                 tuple(c.name for c in spec.cameras), sizes, DEFAULT_PATTERN, settings.transfer,
                 portable_path(spec.path, out), portable_path(track_body.path, out), TRUTH_FILE,
                 track_body.variables.unpack(motion.q[0], display=True),
                 StagePlan.default(motion.moving() or ["pelvis_ap"], track_body),
                 camera_sizes=tuple(tuple(c.size) for c in spec.cameras),
                 # a generated motion is airborne throughout: its mass centre is on a parabola
                 flight=None if motion.com is None else (int(motion.frames[0]), int(motion.frames[-1])))  # fmt: skip
    from ..render.renderer import Renderer

    rend = Renderer(rscene)
    rendered = skipped = 0
    render_time, frames_rendered = 0.0, 0
    iou = np.zeros((len(motion.frames), len(spec.cameras)))
    bar = tqdm(total=len(motion.frames) * len(spec.cameras), desc=f"synth {motion.name}",
               unit="img", disable=not progress)  # fmt: skip
    for i, (f, q) in enumerate(zip(motion.frames, motion.q, strict=True)):
        iou[i] = silhouette_iou(rscene, tscene, q)
        t0, did = time.perf_counter(), False
        for c in range(len(spec.cameras)):
            path = ds.image_path(f, c)
            if png_size(path) == sizes[c]:
                skipped += 1
                bar.update(1)
                continue
            n_chunks = math.ceil(settings.spp / settings.chunk_spp)
            acc = np.zeros((sizes[c][1], sizes[c][0], 3))
            for k in range(n_chunks):
                spp_k = min(settings.chunk_spp, settings.spp - k * settings.chunk_spp)
                acc += spp_k * rend.image(c, spp=spp_k, seed=_seed(settings.seed, int(f), c, k),
                                          integrator=settings.integrator)  # fmt: skip
            rng = np.random.default_rng([settings.seed, int(f), c])
            write_png(path, encode_camera(acc / settings.spp, settings, rng))
            rendered += 1
            did = True
            bar.update(1)
        if did:
            render_time += time.perf_counter() - t0
            frames_rendered += 1
    bar.close()

    # --- pictures, then the dataset file (the mark of completeness)
    sheet = contact_sheet(ds, out / CONTACT_SHEET)
    spf = render_time / frames_rendered if frames_rendered else 0.0
    recorded = spf
    if not frames_rendered and (out / DATASET_FILE).is_file():  # keep the earlier timing
        recorded = float(load_toml(out / DATASET_FILE).get("synthesis", {})
                         .get("seconds_per_frame", 0.0))  # fmt: skip
    ok = iou[np.isfinite(iou)]
    synthesis = {"motion": motion.name, "body_truth": portable_path(truth_body.path, out),
                 "spp": settings.spp, "scale": settings.scale, "noise": settings.noise,
                 "noise_space": settings.noise_space, "seed": settings.seed,
                 "integrator": settings.integrator, "max_depth": sspec.render.max_depth,
                 "iou_mean": float(ok.mean()) if ok.size else 0.0,
                 "iou_min": float(ok.min()) if ok.size else 0.0,
                 "seconds_per_frame": round(recorded, 3), "mitrack_version": __version__}  # fmt: skip
    from dataclasses import replace

    ds = replace(ds, synthesis=synthesis,
                 description=f"mitrack synth of {motion.name!r}: truth body {truth_body.name}, "
                             f"{settings.spp} spp, {settings.transfer}")  # fmt: skip
    ds.save()
    return SynthReport(Dataset.load(out), rendered, skipped, spf, iou, sheet, problems)
