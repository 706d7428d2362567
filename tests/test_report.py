"""``mitrack report``: the reported differences and precision against values computed here.

The run is written by hand (:mod:`report_data`: the truth plus known offsets), so nothing is
tracked; the strips are off (``--strip-fields 0``), so nothing is rendered either.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil

import numpy as np
import pytest
from report_data import FLAGGED, REASON, TRACKED, noisy_centres, write_run

from mitrack.body.points import JOINT_CENTRES, body_points
from mitrack.cli import main
from mitrack.data.motion import Motion
from mitrack.io.landmarks import write_landmarks_csv, write_trc

N = 24


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    ds, body, q_truth, q_track = write_run(root, N)
    V = body.variables
    # pose variables digitised twice: the truth plus noise (0.5 deg, 3 mm), two seeds
    for name, seed in (("dig.csv", 3), ("dig2.csv", 4)):
        disp = V.to_display(q_truth)
        rng = np.random.default_rng(seed)
        for n in TRACKED:
            v = V.variables[V.index[n]]
            disp[:, V.index[n]] += rng.normal(0, 0.5 if v.is_angle else 0.003, N)
        Motion("dig", V, np.arange(N), np.arange(N) / 50.0, V.from_display(disp)).write_csv(root / name)
    # joint centres digitised twice with 10 mm noise per axis: a landmark CSV and a TRC
    write_landmarks_csv(noisy_centres(body, q_truth, 0.010, seed=1), root / "lm.csv")
    write_trc(noisy_centres(body, q_truth, 0.010, seed=2), root / "lm2.trc")
    return root, body, q_truth, q_track


def _report(root, out, *args) -> dict:
    rc = main(["report", str(root / "run"), "--out", str(out), "--strip-fields", "0", *args])
    assert rc == 0
    return json.loads((out / "report.json").read_text())


def _display(body, q, name):
    V = body.variables
    x = V.to_display(q)[:, V.index[name]]
    return x * 1000.0 if V.variables[V.index[name]].display_unit == "m" else x


def _rms(x):
    return math.sqrt(np.mean(np.square(x)))


def test_pose_variables_and_precision_equal_independent_values(work, tmp_path):
    root, body, q_truth, q_track = work
    from mitrack.data.motion import read_motion_csv

    result = _report(root, tmp_path, "--digitised", str(root / "dig.csv"), "--repeat", str(root / "dig2.csv"))
    d1, d2 = (read_motion_csv(root / f, body).q for f in ("dig.csv", "dig2.csv"))
    assert result["layout"] == "table2" and result["frames"] == N
    assert list(result["variables"]) == TRACKED
    for name in TRACKED:
        diff = _display(body, q_track, name) - _display(body, d1, name)
        prec = _display(body, d1, name) - _display(body, d2, name)
        v = result["variables"][name]
        assert v["rms"] == pytest.approx(_rms(diff), rel=0.05)
        assert v["max"] == pytest.approx(np.abs(diff).max(), rel=0.05)
        assert v["precision_rms"] == pytest.approx(_rms(prec), rel=0.05)
        assert v["precision_max"] == pytest.approx(np.abs(prec).max(), rel=0.05)
        keep = [f not in FLAGGED for f in range(N)]
        assert v["rms_unflagged"] == pytest.approx(_rms(diff[keep]), rel=0.05)
    # the noise as drawn: precision of the angles near sqrt(2) * 0.5 deg
    assert result["variables"]["twist"]["precision_rms"] == pytest.approx(math.sqrt(2) * 0.5, rel=0.35)
    assert result["flagged"] == list(FLAGGED)
    # the run's reasons come through, in report.json, fields.csv and the page
    expected = [REASON if f["frame"] in FLAGGED else "" for f in result["fields"]]
    assert [f["reason"] for f in result["fields"]] == expected
    with open(tmp_path / "fields.csv") as f:
        assert [r["reason"] for r in csv.DictReader(f) if int(r["frame"]) in FLAGGED] == [REASON]
    assert REASON in (tmp_path / "report.html").read_text()
    pairs = {p["name"]: p for p in result["left_right"]["variables"]}
    assert pairs["arm_abduction"]["left"] == result["variables"]["l_arm_abduction"]["rms"]
    with open(tmp_path / "variables.csv") as f:
        rows = {r["variable"]: r for r in csv.DictReader(f)}
    assert float(rows["twist"]["rms"]) == pytest.approx(result["variables"]["twist"]["rms"], rel=1e-6)


def test_landmarks_with_10mm_noise_joint_centres_and_precision(work, tmp_path):
    root, body, q_truth, q_track = work
    from mitrack.io.landmarks import read_landmarks

    result = _report(root, tmp_path, "--digitised", str(root / "lm.csv"), "--repeat", str(root / "lm2.trc"))
    names = tuple(JOINT_CENTRES)
    tracked = np.asarray(body_points(body, q_track, names)).reshape(N, len(names), 3)
    lm1, lm2 = read_landmarks(root / "lm.csv"), read_landmarks(root / "lm2.trc")
    d = 1000 * np.linalg.norm(tracked - lm1.xyz, axis=2)
    p = 1000 * np.linalg.norm(lm1.xyz - lm2.xyz, axis=2)
    assert result["sources"]["kind"] == "landmarks"
    assert list(result["joints"]) == list(names)
    for j, n in enumerate(names):
        v = result["joints"][n]
        assert v["rms_mm"] == pytest.approx(_rms(d[:, j]), rel=0.05)
        assert v["max_mm"] == pytest.approx(d[:, j].max(), rel=0.05)
        assert v["precision_rms_mm"] == pytest.approx(_rms(p[:, j]), rel=0.05)
        assert v["precision_max_mm"] == pytest.approx(p[:, j].max(), rel=0.05)
    o = result["joints_overall"]
    assert o["precision_rms_mm"] == pytest.approx(_rms(p), rel=0.05)
    # two draws of 10 mm per axis: the distance's RMS is 10 * sqrt(2 * 3) mm
    assert o["precision_rms_mm"] == pytest.approx(10 * math.sqrt(6), rel=0.1)
    # the variables come through inverse kinematics of the tracked ones: finite, a few deg at most
    assert list(result["variables"]) == TRACKED
    assert result["variables"]["twist"]["rms"] < 5.0
    assert len(result["ik_residual_rms_mm"]) == N


def test_a_few_points_compare_as_joint_centres_only(work, tmp_path):
    root, body, q_truth, q_track = work
    from mitrack.io.landmarks import Landmarks

    lm = noisy_centres(body, q_truth, 0.010, seed=5)
    keep = [lm.names.index(n) for n in ("pelvis", "l_knee", "r_wrist")]  # too few for inverse kinematics
    few = Landmarks(tuple(lm.names[k] for k in keep), lm.frames, lm.times, lm.xyz[:, keep], lm.rate_hz)
    write_landmarks_csv(few, tmp_path / "few.csv")
    result = _report(root, tmp_path / "rep", "--digitised", str(tmp_path / "few.csv"))
    assert result["variables"] == {}
    assert list(result["joints"]) == [n for n in JOINT_CENTRES if n in few.names]  # the body's order
    assert result["frames"] == N
    assert "No variable compared" in (tmp_path / "rep" / "report.html").read_text()


def test_truth_of_a_synthetic_dataset_gives_table1(work, tmp_path):
    root, body, q_truth, q_track = work
    result = _report(root, tmp_path, "--digitised", str(root / "ds" / "truth.csv"))
    assert result["layout"] == "table1"
    diff = _display(body, q_track, "twist") - _display(body, q_truth, "twist")
    assert result["variables"]["twist"]["rms"] == pytest.approx(_rms(diff), rel=1e-6)
    assert result["variables"]["twist"]["range"] == pytest.approx(np.ptp(_display(body, q_truth, "twist")))
    html = (tmp_path / "report.html").read_text()
    assert "Table 1" in html and "http" not in html.replace("http-equiv", "")
    for name in ("mitrack", "mitsuba", "drjit", "numpy", "python"):
        assert name in result["versions"]
    for name in ("time_histories.png", "time_histories.svg", "joints.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 1000


def test_2d_points_per_camera_are_triangulated(work, tmp_path):
    root, body, q_truth, q_track = work
    from mitrack.data.dataset import Dataset

    ds = Dataset.load(root / "ds", check_images=False)
    names = tuple(JOINT_CENTRES)
    xyz = np.asarray(body_points(body, q_truth, names)).reshape(N, len(names), 3)
    args = []
    for cam in ds.load_scene().cameras:
        uv = cam.project(xyz.reshape(-1, 3)).reshape(N, len(names), 2)
        lines = ["frame,name,u,v"] + [
            f"{f},{n},{uv[f, j, 0]:.4f},{uv[f, j, 1]:.4f}"
            for f in range(N)
            for j, n in enumerate(names)
            if 0 <= uv[f, j, 0] < 119 and 0 <= uv[f, j, 1] < 89
        ]
        (root / f"{cam.name}.csv").write_text("\n".join(lines) + "\n")
        args += ["--digitised", f"{cam.name}={root / f'{cam.name}.csv'}"]
    result = _report(root, tmp_path, *args)
    tracked = np.asarray(body_points(body, q_track, names)).reshape(N, len(names), 3)
    d = 1000 * np.linalg.norm(tracked - xyz, axis=2)
    assert result["sources"]["kind"] == "landmarks"
    assert result["joints"]["pelvis"]["rms_mm"] == pytest.approx(_rms(d[:, 0]), rel=0.05)


def test_strip_fields_are_evenly_spaced_and_crops_hold_the_body():
    from mitrack.report.strips import crop_box, strip_frames

    assert strip_frames(range(11), 5) == [0, 2, 5, 8, 10]
    assert strip_frames([3, 4], 5) == [3, 4] and strip_frames(range(9), 0) == []
    mask = np.zeros((90, 120), bool)
    mask[30:60, 50:56] = True  # 30 px tall, 6 wide
    y0, y1, x0, x1 = crop_box(mask)
    assert y0 <= 30 and y1 >= 60 and x0 <= 50 and x1 >= 56  # the body inside, with a margin
    assert (x1 - x0) >= 0.7 * (y1 - y0)  # widened towards 3:4
    assert crop_box(np.zeros((9, 7), bool)) == (0, 9, 0, 7)


def test_strips_use_the_images_the_run_saved(work, tmp_path):
    root = work[0]
    from mitrack.io.files import write_png

    run = tmp_path / "run"
    shutil.copytree(root / "run", run)
    model = np.zeros((45, 60, 3), np.uint8)
    model[10:40, 25:35] = 200  # the body: a bar in the middle
    for cam in ("front", "side"):
        for f in range(N):
            write_png(run / "images" / cam / f"{f:04d}_model.png", model)
            write_png(run / "images" / cam / f"{f:04d}_through_mask.png", model)
    out = tmp_path / "rep"
    rc = main(["report", str(run), "--digitised", str(root / "dig.csv"), "--out", str(out), "--strip-fields", "3",
               "--no-render"])  # fmt: skip
    assert rc == 0
    result = json.loads((out / "report.json").read_text())
    assert "saved by the run" in result["strips_note"]
    assert (out / "figures" / "strip_front.png").is_file() and (out / "figures" / "strip_side.png").is_file()
    assert not (out / "images").exists()  # nothing rendered
    assert (out / "report.html").read_text().count("<img ") == 4


# ---------------------------------------------------------------------------- bad input
def _bad_cases(root):
    text = (root / "dig.csv").read_text().splitlines()
    head, rows = text[0], text[1:]
    later = [str(int(r.split(",")[0]) + 1000) + "," + r.split(",", 1)[1] for r in rows]
    (root / "later.csv").write_text("\n".join([head, *later]) + "\n")
    slow = [r.split(",")[0] + "," + repr(2 * float(r.split(",")[1])) + "," + r.split(",", 2)[2] for r in rows]
    (root / "slow.csv").write_text("\n".join([head, *slow]) + "\n")
    short = root / "short"
    if not short.exists():  # the run's dataset cut to its first three frames
        shutil.copytree(root / "ds", short)
        toml = (short / "dataset.toml").read_text()
        (short / "dataset.toml").write_text(re.sub(r"frames = \d+", "frames = 3", toml))
    (root / "unknown.csv").write_text("frame,time_s,twist_deg,elbow_wiggle_deg\n0,0,1,2\n")
    (root / "no-tracked.csv").write_text("frame,time_s,head_flexion_deg\n0,0,1\n")
    (root / "asis.trc").write_text(
        "PathFileType\t4\t(X/Y/Z)\tasis.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\t"
        "OrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n50\t50\t1\t2\tm\t50\t1\t1\n"
        "Frame#\tTime\tRASI\t\t\tLASI\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n1\t0\t0\t1\t0\t0\t1\t0.2\n"
    )
    return {
        "later": (["--digitised", "later.csv"], r"later\.csv: frame: no frame in common"),
        "slow": (["--digitised", "slow.csv"], r"slow\.csv: time_s: .* data of other frames"),
        "unknown variable": (["--digitised", "unknown.csv"], r"unknown\.csv: column 'elbow_wiggle_deg': unknown"),
        "no tracked variable": (["--digitised", "no-tracked.csv"], r"no-tracked\.csv: no variable the run tracked"),
        "other marker set": (["--digitised", "asis.trc"], r"asis\.trc: markers RASI, LASI fit no built-in name map"),
        "repeat of other frames": (["--digitised", "dig.csv", "--repeat", "later.csv"], r"later\.csv: frame: no"),
        "missing file": (["--digitised", "nothere.csv"], r"nothere\.csv: file does not exist"),
        "one camera of 2D points": (["--digitised", "front=front.csv"], r"--digitised: 2D points need at least two"),
        "unknown camera": (["--digitised", "left=a.csv", "--digitised", "b=b.csv"], r"no camera 'left'"),
        "negative strips": (["--digitised", "dig.csv", "--strip-fields", "-1"], r"--strip-fields: must be"),
        "dataset moved": (["--digitised", "dig.csv", "--dataset", "nowhere"], r"nowhere"),
        "run of another dataset": (["--digitised", "dig.csv", "--dataset", "short"], r"track\.csv: frame 3 is not a"),
    }


BAD_CASES = ["later", "slow", "unknown variable", "no tracked variable", "other marker set", "repeat of other frames",
             "missing file", "one camera of 2D points", "unknown camera", "negative strips", "dataset moved",
             "run of another dataset"]  # fmt: skip


@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_input_is_one_line_and_exit_2(work, tmp_path, capfd, monkeypatch, case):
    root = work[0]
    args, match = _bad_cases(root)[case]
    monkeypatch.chdir(root)
    (root / "front.csv").write_text("frame,name,u,v\n0,pelvis,60,40\n")
    out = tmp_path / "rep"
    rc = main(["report", str(root / "run"), "--out", str(out), "--strip-fields", "0", *args])
    err = capfd.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("mitrack report: error: "), err
    assert re.search(match, err[0]), err[0]
    assert not out.exists()  # nothing written
