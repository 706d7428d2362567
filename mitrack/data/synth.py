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

from ..io.images import png_size
from ..io.toml import InputError, load_toml, portable_path
from .dataset import DATASET_FILE, DEFAULT_PATTERN, Dataset
from .stages import StagePlan
from .synth_checks import check_motion, contact_sheet, silhouette_iou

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


# ---------------------------------------------------------------------------- synthesis
def parse_frames(text: str | None) -> tuple[int | None, int | None] | None:
    """A frame range ``FIRST:STOP`` (as ``mitrack synth --frames`` takes it) for :func:`synthesise`.

    Parameters
    ----------
    text : str or None
        ``"a:b"``: frame numbers ``a`` to ``b``, ``b`` excluded; either side may be empty
        (no bound). None: every frame.

    Returns
    -------
    (int or None, int or None) or None
        The half-open range ``(a, b)``, None for a side left empty; None when ``text`` is None.

    Raises
    ------
    InputError
        ``text`` is not two integers (or empty sides) separated by one colon.
    """
    if text is None:
        return None
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = (int(p) if p.strip() else None for p in parts)
    except ValueError:
        raise InputError(f"--frames {text!r}: expected FIRST:STOP (frame numbers, STOP "
                         "excluded; either may be empty)") from None  # fmt: skip
    return a, b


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


def _check_inputs(motion_source, scene, body_truth, body_track, frames, allow_out_of_view):
    """Load and check scene, bodies and motion before anything is written.

    Returns ``(spec, truth_body, track_body, motion, problems)``; ``problems`` (lines of
    :func:`check_motion`) are printed as warnings, and are an error unless
    ``allow_out_of_view``.
    """
    from ..body.model import default_body_path, load_body
    from ..render.scene import load_scene
    from .motion import Motion, load_motion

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
    return spec, truth_body, track_body, motion, problems


def _claim_folder(out: Path, motion, spec, truth_body, track_body, settings: SynthSettings) -> None:
    """Make ``out`` a synth folder: new, or a resumable synth with identical settings.

    Writes the :data:`MARKER` record and the truth CSV; refuses a folder that holds
    anything else, or a synth with other settings.
    """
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
    from ..io.files import atomic_write_text

    atomic_write_text(marker, json.dumps(record, indent=1))
    atomic_write_text(out / TRUTH_FILE, truth_text)


def _render_missing(ds: Dataset, rscene, tscene, motion, settings: SynthSettings, sizes, progress: bool):
    """Render and write every image not already complete on disk, frame by frame.

    Returns ``(rendered, skipped, render_time, frames_rendered, iou)``: images written and
    kept, wall seconds spent on frames that rendered anything, their number, and the
    silhouette IoU (n_frames, n_cameras) of ``rscene``'s against ``tscene``'s body.
    """
    from tqdm import tqdm

    from ..io.files import write_png
    from ..render.renderer import Renderer

    n_cams = len(ds.cameras)
    rend = Renderer(rscene)
    rendered = skipped = 0
    render_time, frames_rendered = 0.0, 0
    iou = np.zeros((len(motion.frames), n_cams))
    bar = tqdm(total=len(motion.frames) * n_cams, desc=f"synth {motion.name}",
               unit="img", disable=not progress)  # fmt: skip
    for i, (f, q) in enumerate(zip(motion.frames, motion.q, strict=True)):
        iou[i] = silhouette_iou(rscene, tscene, q)
        t0, did = time.perf_counter(), False
        for c in range(n_cams):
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
    return rendered, skipped, render_time, frames_rendered, iou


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
        Half-open range ``[a, b)`` of frame numbers to keep (:func:`parse_frames`).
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
    from .. import __version__
    from ..render.scene import Scene

    # --- check every input before anything is written
    spec, truth_body, track_body, motion, problems = _check_inputs(
        motion_source, scene, body_truth, body_track, frames, allow_out_of_view)  # fmt: skip

    # --- the folder: new, or a resumable synth with identical settings
    out = Path(out)
    _claim_folder(out, motion, spec, truth_body, track_body, settings)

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
    rendered, skipped, render_time, frames_rendered, iou = _render_missing(
        ds, rscene, tscene, motion, settings, sizes, progress)  # fmt: skip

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
