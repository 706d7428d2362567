"""A hand-made run for the report tests: a dataset without images, its truth, and a
``track.csv`` equal to the truth plus known offsets (nothing is tracked or rendered)."""

from __future__ import annotations

import json

import numpy as np

from mitrack.body.points import JOINT_CENTRES, body_points
from mitrack.data.dataset import Dataset
from mitrack.data.motion import Motion
from mitrack.io.files import write_table_csv
from mitrack.io.landmarks import Landmarks

FPS = 50.0
#: The run's tracked variables (both sides of the limbs, for the left-right comparison).
TRACKED = ["pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist",
           "l_arm_abduction", "r_arm_abduction", "l_thigh_elevation", "r_thigh_elevation"]  # fmt: skip
#: Tracked minus truth, per variable: a constant plus an amplitude times sin(frame) (m or deg).
OFFSETS = {"pelvis_ap": (0.004, 0.003), "pelvis_vertical": (-0.006, 0.002), "twist": (1.5, 1.0),
           "somersault": (-0.8, 0.5), "l_arm_abduction": (3.0, 2.0), "r_arm_abduction": (-1.0, 1.5),
           "l_thigh_elevation": (2.0, 0.0)}  # fmt: skip
FLAGGED = (5,)
#: The flag reason the fake run gives its flagged fields, as the tracker writes one.
REASON = "camera front: 95 cm2 of target body the model does not explain at l_hand (limit 70)"

DATASET = """\
[dataset]
name = "report-test"
fps = 50.0
frames = {frames}
first_frame = 0
cameras = ["front", "side"]
image_size = [120, 90]
scene = "scenes/tiny-test.toml"
body = "scenes/bodies/reference-male.toml"
truth = "truth.csv"

[[stage]]
name = "all"
variables = {tracked}
"""


def truth_poses(body, n: int) -> np.ndarray:
    """A smooth movement of the tracked variables, (n, n_variables), metres and radians."""
    V = body.variables
    t = np.arange(n) / FPS
    disp = np.zeros((n, len(V)))
    moves = {"pelvis_ap": 0.2 * t, "pelvis_lateral": 0.02 * np.sin(3 * t), "pelvis_vertical": 1.0 + 0.3 * t,
             "somersault": 120 * t, "tilt": 5 * np.sin(4 * t), "twist": 90 * t, "l_arm_abduction": 60 + 80 * t,
             "r_arm_abduction": 50 + 60 * t, "l_thigh_elevation": 30 * t, "r_thigh_elevation": 20 * t}  # fmt: skip
    for name, x in moves.items():
        disp[:, V.index[name]] = x
    return V.from_display(disp)


def tracked_poses(body, q_truth: np.ndarray) -> np.ndarray:
    """The truth plus :data:`OFFSETS`."""
    V = body.variables
    disp = V.to_display(q_truth)
    f = np.arange(len(q_truth))
    for name, (c, a) in OFFSETS.items():
        disp[:, V.index[name]] += c + a * np.sin(f)
    return V.from_display(disp)


def write_run(root, n: int = 24):
    """``root/ds`` (no images) and ``root/run``; returns ``(dataset, body, q_truth, q_tracked)``."""
    ds_dir = root / "ds"
    ds_dir.mkdir(parents=True)
    (ds_dir / "dataset.toml").write_text(DATASET.format(frames=n, tracked=json.dumps(TRACKED)))
    (ds_dir / "truth.csv").write_text("frame,time_s\n0,0\n")  # replaced below, once the body is known
    ds = Dataset.load(ds_dir, check_images=False)
    body = ds.load_body()
    V = body.variables
    frames, times = np.arange(n), np.arange(n) / FPS
    q_truth = truth_poses(body, n)
    Motion("truth", V, frames, times, q_truth).write_csv(ds_dir / "truth.csv")
    q = tracked_poses(body, q_truth)
    write_track(root / "run", ds, q, FLAGGED, TRACKED)
    return ds, body, q_truth, q


def write_track(run_dir, ds, q: np.ndarray, flagged, tracked) -> None:
    """A run folder as ``mitrack track`` writes it: ``track.csv`` (every variable, score, flag,
    standard errors of ``tracked``) with the poses ``q`` (F, n_variables; m, rad) of the
    dataset's frames, and a ``run.json`` naming the dataset and a render scale of 0.5."""
    V = ds.load_body().variables
    frames = ds.frames[: len(q)]
    header = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in V], "score", "flag",
              *[f"{name}_se_{V.variables[V.index[name]].display_unit}" for name in tracked], "flag_reason"]  # fmt: skip
    rows = [[int(f), ds.time(f), *[float(x) for x in V.to_display(qf)], 0.01 + 0.001 * f, int(f in flagged),
             *[0.001] * len(tracked), REASON if f in flagged else ""] for f, qf in zip(frames, q)]  # fmt: skip
    run_dir.mkdir()
    write_table_csv(run_dir / "track.csv", header, rows)
    info = {"dataset": str(ds.root), "tracked": list(tracked), "config": {"render": {"scale": 0.5}}, "seed": 0,
            "backend": {"variant": "llvm_ad_rgb"}}  # fmt: skip
    (run_dir / "run.json").write_text(json.dumps(info))


def noisy_centres(body, q: np.ndarray, sigma_m: float, seed: int) -> Landmarks:
    """The body's joint centres at ``q`` plus Gaussian noise (``sigma_m`` per axis, metres)."""
    names = tuple(JOINT_CENTRES)
    xyz = np.asarray(body_points(body, q, names), float).reshape(len(q), len(names), 3)
    xyz = xyz + np.random.default_rng(seed).normal(0.0, sigma_m, xyz.shape)
    return Landmarks(names, np.arange(len(q)), np.arange(len(q)) / FPS, xyz, FPS, "noisy joint centres")
