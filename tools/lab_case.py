#!/usr/bin/env python3
"""The lab-shaped end-to-end case: synthetic footage that looks like a lab recording, imported,
coloured, tracked and evaluated with mitrack's commands; figures as JSON.

The footage (``build``): a star jump (the preset, 60 frames per second) by a smooth performer
whose proportions and colours are unlike the shipped body's (:data:`PROPORTIONS`), seen by 4
portrait cameras (1080x1920, radial distortion) in a room of cluttered textured walls and
floor, lit by six ceiling panels and an ambient term (no spots); path traced, the cameras'
per-channel gains differing by up to 20 %, encoded sRGB with noise and written as lossy MPEG-4
videos; a clean plate video per camera (the empty room); the first frame's joint centres with
10 mm noise as a Pose2Sim-style TRC; the modelled room the user would write (the panels and an
ambient term; a plain floor; no walls).
With ``--interlaced`` also 50 Hz fields woven into 25 fps interlaced videos in both field orders.

The pipeline (``run``), the commands a user types (docs/footage.md):
``mitrack import`` (calibration, videos, plates, room, landmarks) -> ``mitrack colours``
(reflectances from the first field, gains from the plates' floor) -> ``mitrack track`` (the
movement's moving variables) -> joint centres and variables against the truth, colours
(CIEDE2000 against the truth's reflectances) and gains (against the truth's, both scaled to a
geometric mean of 1).

    python tools/lab_case.py --work WORK --out lab_case.json [--frames 12] [--spp 48]
        [--scale 1.0] [--interlaced] [--track-fields N]

``--scale`` shrinks the cameras (a quick look: 0.2 gives 216x384 footage). A rerun with the
same ``--work`` keeps the footage and every step whose output is there, so it resumes a
killed run and recomputes the figures. One file of about 550 lines: the footage and the
pipeline that measures it are the two halves of one case, and share its constants.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

FPS = 60.0
CAMERAS = ("cam01", "cam02", "cam03", "cam04")
SIZE = (1080, 1920)  # portrait, (width, height)
FOCAL = 2800.0  # pixels at SIZE
DISTORTION = (-0.09, 0.015, 0.0, 0.0)  # OpenCV k1 k2 p1 p2: barrel
AZIMUTHS = (35.0, 125.0, 215.0, 305.0)  # degrees about z, from +x
RADIUS, HEIGHT, AIM = 5.6, 1.3, (0.15, 0.0, 1.1)
#: The performer: the shipped body's measurements (``scenes/bodies/measurements``) with
#: lengths and girths (perimeters, widths, depths) scaled per part: a heavier trunk, slimmer
#: arms, longer and thicker legs (70 kg against the template's 58), so that neither the
#: tracking body scaled to landmarks nor its smooth twin has the performer's shape.
PROPORTIONS = {"s": (1.0, 1.12), "a": (0.97, 0.90), "b": (0.97, 0.90), "j": (1.04, 1.08), "k": (1.04, 1.08)}
#: Per-camera, per-channel gains before scaling to a geometric mean of 1 per channel.
GAINS = ((1.10, 0.95, 1.00), (0.92, 1.06, 1.10), (1.05, 0.90, 0.94), (0.96, 1.09, 0.98))
#: Truth reflectances (linear RGB) by segment group: unlike the shipped body's blue and grey.
COLOURS = {"shirt": (0.55, 0.12, 0.06), "shorts": (0.06, 0.30, 0.28), "tights": (0.30, 0.22, 0.08),
           "skin": (0.42, 0.27, 0.20)}  # fmt: skip
GROUP = {"pelvis": "shorts", "abdomen": "shirt", "thorax": "shirt", "clavicle": "shirt", "upper_arm": "shirt",
         "forearm": "skin", "hand": "skin", "head": "skin", "thigh": "tights", "calf": "tights",
         "foot": "tights"}  # fmt: skip
ROOM_M = 14.0  # the room's width and depth (walls at +-7 m; cameras at 5.6 m from the middle)
PANELS = [(x, y) for x in (-1.2, 0.0, 1.2) for y in (-0.8, 0.8)]
NOISE = 0.008  # encoded, fraction of full scale
LANDMARK_NOISE_M = 0.010
INTERLACED_PAIRS = 3  # 25 fps frames of the interlaced variant (6 fields at 50 Hz)
INTERLACED_TRACKED = 1  # of which tracked: the two fields of the first frame, 20 ms apart


def gains() -> np.ndarray:
    g = np.asarray(GAINS, float)
    return g / np.exp(np.log(g).mean(axis=0))


def _group(segment: str) -> str:
    return GROUP[segment[2:] if segment[:2] in ("l_", "r_") else segment]


def _clutter(path: Path, seed: int, size=(1024, 640), floor=False) -> np.ndarray:
    """A cluttered sRGB texture (shelves, boxes, posters, cables); returns its mean linear RGB."""
    import cv2

    from mitrack.io.colour import decode
    from mitrack.io.files import write_png

    rng = np.random.default_rng(seed)
    w, h = size
    base = (90, 88, 84) if floor else tuple(int(v) for v in rng.integers(110, 190, 3))
    img = np.empty((h, w, 3), np.uint8)
    img[:] = base
    for _ in range(40 if floor else 140):
        c = tuple(int(v) for v in rng.integers(15, 240, 3))
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        kind = rng.integers(0, 3) if not floor else 2
        if kind == 0:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(10, 160)), y + int(rng.integers(10, 120))), c, -1)
        elif kind == 1:
            cv2.circle(img, (x, y), int(rng.integers(5, 50)), c, -1)
        else:
            cv2.line(img, (x, y), (int(rng.integers(0, w)), int(rng.integers(0, h))), c, int(rng.integers(1, 6)))
    img = np.clip(img.astype(np.int16) + rng.integers(-12, 13, img.shape), 0, 255).astype(np.uint8)
    write_png(path, img)
    return decode(img, "sRGB").reshape(-1, 3).mean(0)


def _cameras(scale: float):
    from mitrack.calibration.camera import Camera

    size = (round(SIZE[0] * scale), round(SIZE[1] * scale))
    out = []
    for name, az in zip(CAMERAS, AZIMUTHS):
        a = math.radians(az)
        pos = (AIM[0] + RADIUS * math.cos(a), AIM[1] + RADIUS * math.sin(a), HEIGHT)
        out.append(replace(Camera.look_at(name, size, FOCAL * scale, pos, AIM), distortions=np.array(DISTORTION)))
    return out


def _room_text(floor: str, walls: list[str] | None, floor_colour=None) -> str:
    """A scene file's room: the panels, an ambient term, the floor (a texture or a colour), walls."""
    lines = [
        '[scene]\nname = "lab"\n',
        "[environment]\nambient = 0.04\nambient_colour_temperature_k = 5000.0\n",
        f"[environment.floor]\nheight = 0.0\nsize = [{ROOM_M}, {ROOM_M}]\n"
        + (f'texture = "{floor}"\n' if floor_colour is None else f"colour = {list(map(float, floor_colour))}\n"),
    ]
    h = ROOM_M / 2
    for i, (c, n, tex) in enumerate(
        zip(
            ((h, 0, 2.5), (-h, 0, 2.5), (0, h, 2.5), (0, -h, 2.5)),
            ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0)),
            walls or [],
        )
    ):
        lines.append(
            f'[[environment.wall]]\nname = "wall{i}"\ncentre = {list(map(float, c))}\n'
            f'normal = {list(map(float, n))}\nsize = [{ROOM_M}, 5.0]\ntexture = "{tex}"\n'
        )
    lines.append("[render]\nscale = 0.25\nspp = 16\nmax_depth = 3\nseed = 0\n")
    for i, (x, y) in enumerate(PANELS):
        lines.append(
            f'[[area_light]]\nname = "panel{i}"\ncentre = [{x}, {y}, 3.4]\nsize = [1.2, 0.6]\n'
            "power_w = 260.0\ncolour_temperature_k = 4500.0\n"
        )
    return "\n".join(lines)  # fmt: skip


def _with_cameras(room: Path, cams, out: Path) -> Path:
    """A scene file: the room's tables and ``cams`` (pinhole) as its cameras, exposure 1."""
    import tomli_w

    from mitrack.io.toml import load_toml

    doc = load_toml(room)
    doc["camera"] = [
        {
            "name": c.name,
            "size": [int(v) for v in c.size],
            "matrix": np.asarray(c.matrix).tolist(),
            "distortions": [0.0] * 4,
            "rotation": np.asarray(c.rotation, float).tolist(),
            "translation": np.asarray(c.translation, float).tolist(),
            "exposure": 1.0,
        }
        for c in cams
    ]
    out.write_text(tomli_w.dumps(doc))
    return out


def _truth_body(out: Path) -> Path:
    """The performer's smooth body (:data:`PROPORTIONS`) in the garments' colours."""
    import tomli_w

    from mitrack.body.derive import write_bodies
    from mitrack.io.toml import load_toml, scenes_dir

    meas = load_toml(scenes_dir() / "bodies" / "measurements" / "reference-male.toml")
    for key, value in meas["measurements"].items():  # L<part><level><L|p|w|d>
        if key[0] == "L" and key[1] in PROPORTIONS:
            meas["measurements"][key] = round(value * PROPORTIONS[key[1]][0 if key[-1] == "L" else 1], 4)
    meas["subject"]["name"] = "lab-performer"
    (out / "performer-measurements.toml").write_text(tomli_w.dumps(meas))
    smooth = write_bodies(out / "performer-measurements.toml", out / "performer.toml")["smooth_path"]
    doc = load_toml(smooth)
    doc["body"]["name"] = "lab-performer"
    for loft in doc["loft"]:
        loft["colour"] = list(COLOURS[_group(loft["segment"])])
    path = out / "truth-body.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def _motion(body, rate: float):
    from mitrack.data.motion import generate, resample
    from mitrack.data.presets import PRESETS

    spec = PRESETS["star-jump"]()
    return resample(generate(spec, body), rate, body, spec)


class Footage:
    """Renders the truth scene through pinhole cameras and distorts to the calibrated ones."""

    def __init__(self, out: Path, scale: float, spp: int, body):
        from mitrack.calibration.undistort import pinhole_camera
        from mitrack.render.scene import Scene, load_scene

        self.cams = _cameras(scale)
        self.pins = [pinhole_camera(c) for c in self.cams]
        spec = load_scene(_with_cameras(out / "truth-room.toml", self.pins, out / "truth-scene.toml"))
        spec = replace(spec, channel_gains=gains())
        self.spec, self.spp, self.body = spec, spp, body
        self.scene, self.empty = Scene(spec, body, scale=1.0), Scene(spec, None, scale=1.0)
        self.maps = [self._map(c, p) for c, p in zip(self.cams, self.pins)]

    @staticmethod
    def _map(cam, pin):
        """For each pixel of the distorted camera, where the pinhole render holds its ray."""
        import cv2

        w, h = cam.size
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pts = np.stack([u.ravel(), v.ravel()], -1)[:, None]
        norm = cv2.undistortPoints(pts, np.asarray(cam.matrix, float), np.asarray(cam.distortions, float))[:, 0]
        K = np.asarray(pin.matrix, float)
        mx = (K[0, 0] * norm[:, 0] + K[0, 2]).reshape(h, w).astype(np.float32)
        my = (K[1, 1] * norm[:, 1] + K[1, 2]).reshape(h, w).astype(np.float32)
        return mx, my

    def linear(self, q, cam: int, seed: int) -> np.ndarray:
        """The distorted camera's linear image of pose ``q`` (None: the empty room)."""
        import cv2

        from mitrack.render.renderer import Renderer

        scene = self.empty if q is None else self.scene
        if q is not None:
            scene.set_pose(q)
        r, chunks = Renderer(scene), max(1, self.spp // 16)
        img = sum(r.image(cam, spp=self.spp // chunks, seed=seed * 97 + k) for k in range(chunks)) / chunks
        return cv2.remap(img, *self.maps[cam], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _encode(lin: np.ndarray, rng) -> np.ndarray:
    """Linear RGB -> 8-bit BGR with noise, as a camera writes it."""
    from mitrack.io.colour import encode

    v = encode(np.asarray(lin, np.float64), "sRGB") + rng.normal(0.0, NOISE, lin.shape)
    return np.clip(np.rint(np.clip(v, 0, 1) * 255), 0, 255).astype(np.uint8)[..., ::-1]


def _write_video(path: Path, frames, fps: float, size) -> None:
    import cv2

    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, tuple(size))
    if not vw.isOpened():
        raise RuntimeError(f"{path}: OpenCV cannot write mp4v video")
    for f in frames:
        vw.write(np.ascontiguousarray(f))
    vw.release()


def build(work: Path, n_frames: int, spp: int, scale: float, interlaced: bool) -> dict:
    """Write the footage, calibration, plates, landmarks, rooms and truth into ``work``."""
    from mitrack.body.model import load_body
    from mitrack.body.points import JOINT_CENTRES, POINT_NAMES, body_points
    from mitrack.calibration.files import write_calib
    from mitrack.io.landmarks import Landmarks, write_trc

    work.mkdir(parents=True, exist_ok=True)
    floor_mean = _clutter(work / "floor.png", 1, floor=True)
    walls = [f"wall{i}.png" for i in range(4)]
    for i, name in enumerate(walls):
        _clutter(work / name, 10 + i)
    (work / "truth-room.toml").write_text(_room_text("floor.png", walls))
    (work / "room.toml").write_text(_room_text("", None, floor_mean))  # what the user models
    body = load_body(_truth_body(work))
    motion = _motion(body, FPS).select(np.arange(n_frames))
    motion.write_csv(work / "truth.csv")
    foot = Footage(work, scale, spp, body)
    write_calib(foot.cams, work / "Calib.toml")
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for c, cam in enumerate(CAMERAS):
        frames = [_encode(foot.linear(q, c, seed=k), rng) for k, q in enumerate(motion.q)]
        _write_video(work / f"{cam}.mp4", frames, FPS, foot.cams[c].size)
        empty = foot.linear(None, c, seed=999)
        _write_video(work / f"{cam}-empty.mp4", [_encode(empty, rng) for _ in range(8)], FPS, foot.cams[c].size)
        print(f"lab_case: {cam}: {n_frames} frames and the plate ({time.perf_counter() - t0:.0f} s)", flush=True)
    seconds = (time.perf_counter() - t0) / (len(CAMERAS) * (n_frames + 1))
    xyz = body_points(body, motion.q, POINT_NAMES)
    names = tuple(POINT_NAMES)
    write_trc(Landmarks(names, motion.frames, motion.times, xyz, FPS, "truth"), work / "truth-points.trc")
    first = xyz[:1] + np.random.default_rng(1).normal(0.0, LANDMARK_NOISE_M, xyz[:1].shape)
    write_trc(Landmarks(names, motion.frames[:1], motion.times[:1], first, FPS, "noisy"), work / "landmarks.trc")
    info = {"frames": n_frames, "fps": FPS, "size": list(foot.cams[0].size), "spp": spp,
            "render_seconds_per_image": round(seconds, 1), "joint_centres": list(JOINT_CENTRES)}  # fmt: skip
    if interlaced:
        info["interlaced"] = _interlaced(work, foot, body, rng, INTERLACED_PAIRS)
    (work / "footage.json").write_text(json.dumps(info, indent=1))
    return info


def _interlaced(work: Path, foot: Footage, body, rng, n_pairs: int) -> dict:
    """50 Hz fields woven into 25 fps frames: ``camX-top.mp4`` (top field first) and
    ``camX-bottom.mp4``; lossless (FFV1) so that each field's rows stay its own."""
    import cv2

    motion = _motion(body, 50.0).select(np.arange(2 * n_pairs))
    motion.write_csv(work / "truth-50hz.csv")
    for c, cam in enumerate(CAMERAS):
        fields = [_encode(foot.linear(q, c, seed=500 + k), rng) for k, q in enumerate(motion.q)]
        for order, (p0, p1) in (("top", (0, 1)), ("bottom", (1, 0))):
            path = work / f"{cam}-{order}.avi"
            vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 25.0, tuple(foot.cams[c].size))
            for k in range(n_pairs):
                frame = np.empty_like(fields[2 * k])
                frame[p0::2], frame[p1::2] = fields[2 * k][p0::2], fields[2 * k + 1][p1::2]
                vw.write(frame)
            vw.release()
    _interlaced_plates(work, foot, rng)
    return {"fields": 2 * n_pairs, "truth": "truth-50hz.csv"}


def _interlaced_plates(work: Path, foot: Footage, rng) -> None:
    """``camX-empty.avi``: the empty room in the interlaced variant's own codec (FFV1), as
    its camera records it. A plate must come through the footage's own codec: mp4v's
    colour conversion left its plate 8 % darker than the FFV1 fields, and the loss check
    then lost the dim tights in the difference (docs/results.md)."""
    import cv2

    for c, cam in enumerate(CAMERAS):
        empty = foot.linear(None, c, seed=999)
        vw = cv2.VideoWriter(str(work / f"{cam}-empty.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 25.0,
                             tuple(foot.cams[c].size))  # fmt: skip
        for _ in range(4):
            vw.write(_encode(empty, rng))
        vw.release()


# ---------------------------------------------------------------------------- the pipeline
def mitrack(*args, stdout: Path | None = None) -> float:
    """Run one mitrack command (as a user would; its output also to ``stdout``); returns its
    wall seconds."""
    t0 = time.perf_counter()
    print("$ mitrack " + " ".join(str(a) for a in args), flush=True)
    run = subprocess.run([sys.executable, "-m", "mitrack", *map(str, args)], check=True, capture_output=True, text=True)
    print(run.stdout, end="", flush=True)
    print(run.stderr, end="", file=sys.stderr, flush=True)
    if stdout is not None:
        stdout.write_text(run.stdout)
    return time.perf_counter() - t0


def _stage_config(ds_path: Path, truth_csv: Path, out: Path) -> Path:
    """A tracking config: the default stage plan of the truth's moving variables, and render
    scales for the cameras' size."""
    import tomli_w

    from mitrack.data.dataset import Dataset
    from mitrack.data.motion import read_motion_csv
    from mitrack.data.stages import StagePlan

    body = Dataset.load(ds_path, check_images=False).load_body()
    moving = read_motion_csv(truth_csv, body).moving()
    # HD portrait cameras: 1920 rows, 3.3 times the suite's 576; half the default scales give
    # the body about the pixel size the defaults were chosen at (coarse 0.125, fine 0.25)
    scales = {"coarse": {"scale": 0.125}, "render": {"scale": 0.25}}
    out.write_text(tomli_w.dumps({"track": scales, "stage": StagePlan.default(moving, body).to_toml()}))
    return out


def _point_dataset(ds: Path, body: str, scene: str) -> None:
    """Point ``dataset.toml`` at the coloured body and the scene with the fitted gains (what
    docs/room.md tells a user to do after ``mitrack colours``)."""
    import tomli_w

    from mitrack.io.toml import load_toml

    doc = load_toml(ds / "dataset.toml")
    doc["dataset"].update(body=body, scene=scene)
    (ds / "dataset.toml").write_text(tomli_w.dumps(doc))


def truth_under_parts(work: Path, ds, body, scale: float = 0.25) -> np.ndarray:
    """The truth's reflectance under each tracking-body part at the first field (n_parts, 3).

    The truth body at its pose in the truth scene, rendered with its colours and white at one
    seed, gives the truth's reflectance per pixel (their ratio); its median over each part's
    label pixels (the tracking body at the dataset's initial pose, eroded by a pixel, as
    ``mitrack colours`` samples) is what that part shows: a part that straddles two garments
    (the hip ellipsoid over shorts and tights) gets the mix the images show. NaN: unseen.
    """
    from scipy.ndimage import binary_erosion

    from mitrack.body.model import load_body
    from mitrack.data.motion import read_motion_csv
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene, load_scene
    from mitrack.score.photometric import shading

    truth_body = load_body(work / "truth-body.toml")
    st = Scene(load_scene(work / "truth-scene.toml"), truth_body, scale=scale)
    st.set_pose(read_motion_csv(work / "truth.csv", truth_body).q[0])
    sc = Scene(ds.load_scene(), body, scale=scale)
    sc.set_pose(ds.initial_q(body))
    rt, rm = Renderer(st), Renderer(sc)
    pooled = [[] for _ in sc.mesh.part_names]
    for c in range(len(sc.cameras)):
        white = shading(rt, c, 64, 5 + c)
        refl = rt.image(c, spp=64, seed=5 + c) / np.where(white > 0, white, 1.0)
        lit, labels = white.min(-1) > 1e-4, rm.labels(c)
        for p in range(len(pooled)):
            mask = binary_erosion(labels == p, iterations=1) & lit
            pooled[p].append(refl[mask])
    return np.array([np.median(np.concatenate(x), 0) if sum(map(len, x)) else [np.nan] * 3 for x in pooled])


def colour_figures(work: Path, ds_path: Path) -> dict:
    """CIEDE2000 of every part's fitted colour against the truth's reflectance under the part
    (:func:`truth_under_parts`) and against its segment's garment colour; the fitted gains
    against the truth's (both scaled to a geometric mean of 1 per channel)."""
    from mitrack.data.dataset import Dataset
    from mitrack.score.photometric import delta_e_2000

    ds = Dataset.load(ds_path, check_images=False)
    body = ds.load_body()
    parts = body.ellipsoids or body.lofts
    fitted = np.array([p.colour for p in parts], float)
    garment = np.array([COLOURS[_group(body.segments[p.segment].name)] for p in parts], float)
    under = truth_under_parts(work, ds, body)
    kept = [ln.split()[0] for ln in (ds_path / "colours.txt").read_text().splitlines() if "kept" in ln]
    seen = np.array([p.name not in kept for p in parts]) & np.isfinite(under).all(1)
    de, de_garment = delta_e_2000(fitted, under)[seen], delta_e_2000(fitted, garment)[seen]
    g = np.asarray(ds.load_scene().channel_gains, float)
    g = g / np.exp(np.log(g).mean(axis=0))
    rel = g / gains() - 1.0
    names = [p.name for p, s in zip(parts, seen) if s]
    return {"parts_seen": int(seen.sum()), "parts_unseen": [p.name for p, s in zip(parts, seen) if not s],
            "delta_e_max": float(de.max()), "delta_e_median": float(np.median(de)),
            "delta_e_worst": {names[i]: round(float(de[i]), 2) for i in np.argsort(-de)[:5]},
            "delta_e_garment_max": float(de_garment.max()), "delta_e_garment_median": float(np.median(de_garment)),
            "gain_error_max_pct": float(100 * np.abs(rel).max()),
            "gain_error_rms_pct": float(100 * np.sqrt(np.mean(rel**2))), "gains_fitted": g.round(4).tolist(),
            "gains_truth": gains().round(4).tolist()}  # fmt: skip


def track_figures(run: Path, ds_path: Path, truth_csv: Path, truth_body: Path) -> dict:
    """Variables and joint centres of a run against the truth motion: the suite's measures
    (:func:`mitrack.report.suite.measure`), with the worst variable RMS per judged class."""
    from mitrack.body.model import load_body
    from mitrack.data.dataset import Dataset
    from mitrack.report.suite import measure

    ds = Dataset.load(ds_path, check_images=False)
    m = measure(run, ds, load_body(truth_body), ds.load_body(), truth_csv, common_frames=True)
    worst = {c: max((v["rms_error"] for v in m["variables"].values() if v["class"] == c), default=None)
             for c in ("orientation", "pelvis", "limb_angle")}  # fmt: skip
    return {"fields": m["fields"], "joint_centres": m["joint_centres"], "worst_rms_by_class": worst,
            "seconds_per_field": m["seconds_per_field"], "renders_per_field": m["renders_per_field"],
            "variables": m["variables"]}  # fmt: skip


def colour_diagnosis(work: Path, scale: float = 0.25) -> dict:
    """Where the colour error comes from: ``mitrack colours``' sampling
    (:func:`mitrack.score.photometric.sample_colours`) with the *truth* body at its truth pose
    of the first frame, against noise-free truth renders, in the truth's own room and in the
    modelled room (``room.md``: panels and ambient, no walls). CIEDE2000 against the truth's
    garment colours, per loft; small here and large with the tracking body means the
    tracking body's shape, not the room model or the estimator."""
    from mitrack.body.model import load_body
    from mitrack.data.motion import read_motion_csv
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene, load_scene
    from mitrack.score.photometric import delta_e_2000, sample_colours

    body = load_body(work / "truth-body.toml")
    q = read_motion_csv(work / "truth.csv", body).q[0]
    truth = load_scene(work / "truth-scene.toml")
    room = load_scene(_with_cameras(work / "room.toml", truth.cameras, work / "room-pinhole.toml"))
    st = Scene(replace(truth, channel_gains=gains()), body, scale=scale)
    st.set_pose(q)
    rt = Renderer(st)
    targets = [rt.image(c, spp=64, seed=11 + c) for c in range(len(st.cameras))]
    garment = np.array([COLOURS[_group(body.segments[p.segment].name)] for p in body.lofts])
    out = {}
    for name, spec in (("truth_room", truth), ("modelled_room", room)):
        scene = Scene(replace(spec, channel_gains=gains()), body, scale=scale)  # its shading has the gains
        res = sample_colours(Renderer(scene), [(q, targets)], spp=64, seed=3)
        de = delta_e_2000(res.reflectance, garment)
        out[name] = {"delta_e_median": float(np.median(de)), "delta_e_max": float(de.max())}
    return out


def pipeline(work: Path, name: str, videos: dict, truth_csv: Path, fields: str = "none",
             frames: str | None = None, plate: str = "-empty.mp4") -> dict:  # fmt: skip
    """import -> colours -> track -> figures of one variant of the footage (its plates:
    ``camX`` + ``plate``)."""
    ds, run = work / f"ds-{name}", work / f"run-{name}"
    args = ["import", "--calib", work / "Calib.toml", "--room", work / "room.toml", "--landmarks",
            work / "landmarks.trc", "--out", ds, "--fields", fields, "--no-progress"]  # fmt: skip
    for cam, video in videos.items():
        args += ["--video", f"{cam}={video}", "--plate", f"{cam}={work / (cam + plate)}"]
    if frames:
        args += ["--frames", frames]
    sec = {}  # steps whose output is there already are not run again (a rerun resumes)
    if not (ds / "dataset.toml").is_file():
        sec["import"] = mitrack(*args)
    if not (ds / "scene-gains.toml").is_file():
        sec["colours"] = mitrack("colours", ds, "--out", ds / "body-coloured.toml", "--scene-out",
                                 ds / "scene-gains.toml", "--fields", "1", stdout=ds / "colours.txt")  # fmt: skip
        _point_dataset(ds, "body-coloured.toml", "scene-gains.toml")
    config = _stage_config(ds, truth_csv, work / f"stages-{name}.toml")
    if not (run / "run.json").is_file():
        sec["track"] = mitrack("track", ds, "--out", run, "--config", config, "--no-progress")
    out = {"seconds": {k: round(v, 1) for k, v in sec.items()}, **colour_figures(work, ds),
           **track_figures(run, ds, truth_csv, work / "truth-body.toml")}  # fmt: skip
    out["judged"] = {
        "joint_centres_rms_le_25mm": out["joint_centres"]["rms_mm"] <= 25.0,
        "no_field_lost": not out["fields"]["lost"],
        "colours_delta_e_le_3": out["delta_e_max"] <= 3.0,
        "gains_within_2pct": out["gain_error_max_pct"] <= 2.0,
    }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default="lab-case", help="folder of the footage, datasets and runs")
    ap.add_argument("--out", default="lab_case.json")
    ap.add_argument("--frames", type=int, default=12, help="60 fps frames of the star jump to render and track")
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--scale", type=float, default=1.0, help="camera size relative to 1080x1920")
    ap.add_argument("--interlaced", action="store_true", help="also the 50 Hz interlaced variant, both orders")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    work = Path(args.work)
    if not (work / "footage.json").is_file():
        build(work, args.frames, args.spp, args.scale, args.interlaced)
    doc = {"footage": json.loads((work / "footage.json").read_text()), "backend": backend.describe()}
    from mitrack.report.machine import machine

    doc["machine"] = machine()
    videos = {c: work / f"{c}.mp4" for c in CAMERAS}
    doc["progressive"] = pipeline(work, "progressive", videos, work / "truth.csv")
    doc["colour_diagnosis_truth_body"] = colour_diagnosis(work)
    Path(args.out).write_text(json.dumps(doc, indent=1))
    if "interlaced" in doc["footage"]:
        if not (work / f"{CAMERAS[-1]}-empty.avi").is_file():  # footage built before the FFV1 plates
            from mitrack.body.model import load_body

            foot = Footage(work, args.scale, args.spp, load_body(work / "truth-body.toml"))
            _interlaced_plates(work, foot, np.random.default_rng(2))
        for order in ("top", "bottom"):
            vids = {c: work / f"{c}-{order}.avi" for c in CAMERAS}
            doc[f"interlaced_{order}"] = pipeline(work, f"interlaced-{order}", vids, work / "truth-50hz.csv", order,
                                                  f"0:{INTERLACED_TRACKED}", "-empty.avi")  # fmt: skip
            Path(args.out).write_text(json.dumps(doc, indent=1))
    p = doc["progressive"]
    print(
        f"lab_case: joint centres {p['joint_centres']['rms_mm']:.1f} mm RMS, lost {len(p['fields']['lost'])}, "
        f"colours dE max {p['delta_e_max']:.2f}, gains {p['gain_error_max_pct']:.2f} % -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
