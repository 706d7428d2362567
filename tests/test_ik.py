"""Inverse kinematics (mitrack.body.ik) and the body's points (mitrack.body.points).

Round trip: every motion preset, generated with the smooth truth body, turned into landmarks
(the truth body's own joint centres and end points at the truth poses) and fitted back.
Frames are subsampled to at most 8 per preset to keep the run time short.
"""

import numpy as np
import pytest

from mitrack.body.ik import solve_ik
from mitrack.body.kinematics import Kinematics
from mitrack.body.model import default_body_path, load_body
from mitrack.body.points import END_POINTS, JOINT_CENTRES, POINT_NAMES, body_points, point_offsets
from mitrack.data.motion import generate
from mitrack.data.presets import PRESETS
from mitrack.io.errors import InputError
from mitrack.io.landmarks import Landmarks, write_landmarks_csv

MAX_FRAMES = 8
JC = [POINT_NAMES.index(n) for n in JOINT_CENTRES]


@pytest.fixture(scope="module")
def truth():
    return load_body(default_body_path(smooth=True))


def _preset(body, name):
    m = generate(PRESETS[name](), body)
    step = max(1, int(np.ceil(len(m.q) / MAX_FRAMES)))
    return m.frames[::step], m.times[::step], m.q[::step]


def _landmarks(body, frames, times, q, noise=0.0, rng=None):
    x = body_points(body, q)
    if noise:
        x = x + rng.normal(0.0, noise, x.shape)
    return Landmarks(POINT_NAMES, frames, times, x, 50.0, "synthetic"), body_points(body, q)


def test_points_are_the_segment_origins_and_geometry_extremes(truth):
    q = generate(PRESETS["piked"](), truth).q[10]
    x = body_points(truth, q)
    p = Kinematics(truth).joint_centres(q)
    for k, name in enumerate(JOINT_CENTRES):
        np.testing.assert_allclose(x[k], p[truth.segment_index(JOINT_CENTRES[name])], atol=1e-12)
    names, seg, off = point_offsets(truth, END_POINTS)
    head = off[names.index("head_top")]
    assert head[2] > 0.25 and abs(head[0]) < 1e-9  # the head's top, above the neck
    for side in "lr":
        toe, heel = off[names.index(f"{side}_toe")], off[names.index(f"{side}_heel")]
        assert toe[2] < -0.15 and heel[0] < -0.01  # tip of the pointed foot; heel on the sole side
        assert off[names.index(f"{side}_hand_end")][2] < -0.1
    assert body_points(truth, np.stack([q, q])).shape == (2, len(POINT_NAMES), 3)
    with pytest.raises(ValueError, match="unknown point 'nose'"):
        point_offsets(truth, ["nose"])


@pytest.mark.parametrize("name", list(PRESETS))
def test_round_trip_every_preset(truth, name):
    frames, times, q = _preset(truth, name)
    lm, x = _landmarks(truth, frames, times, q)
    r = solve_ik(truth, lm)
    assert r.ok.all()
    ang = np.array([v.is_angle for v in truth.variables])
    rms_deg = np.degrees(np.sqrt(np.mean((r.q[:, ang] - q[:, ang]) ** 2, 0)))
    jc_mm = 1e3 * np.linalg.norm(body_points(truth, r.q)[:, JC] - x[:, JC], axis=2)
    worst = np.array(truth.variables.names)[ang][np.argmax(rms_deg)]
    print(f"\n{name}: {len(q)} frames, worst variable {worst} {rms_deg.max():.2e} deg RMS, "
          f"joint centres max {jc_mm.max():.2e} mm, residual max {np.nanmax(r.residual_mm):.2e} mm")  # fmt: skip
    assert rms_deg.max() < 0.5, worst
    assert jc_mm.max() < 1.0
    assert np.nanmax(r.residual_mm) < 1.0


@pytest.mark.parametrize("name", list(PRESETS))
def test_noise_10mm_every_preset(truth, name, rng):
    frames, times, q = _preset(truth, name)
    lm, x = _landmarks(truth, frames, times, q, noise=0.010, rng=rng)
    r = solve_ik(truth, lm)
    assert r.ok.all()
    ang = np.array([v.is_angle for v in truth.variables])
    rms_deg = np.degrees(np.sqrt(np.mean((r.q[:, ang] - q[:, ang]) ** 2, 0)))
    jc_mm = 1e3 * np.linalg.norm(body_points(truth, r.q)[:, JC] - x[:, JC], axis=2)
    jc_rms = np.sqrt(np.mean(jc_mm**2))
    print(f"\n{name} + 10 mm noise: variables median {np.median(rms_deg):.1f} deg RMS, "
          f"max {rms_deg.max():.1f} ({np.array(truth.variables.names)[ang][np.argmax(rms_deg)]}); "
          f"joint centres {jc_rms:.1f} mm RMS, {jc_mm.max():.1f} max; "
          f"residuals {np.sqrt(np.nanmean(r.residual_mm**2)):.1f} mm RMS")  # fmt: skip
    # the fit must not be worse than the landmarks themselves (17 mm RMS 3D distance)
    assert jc_rms < 17.0
    assert np.median(rms_deg) < 10.0
    assert 5.0 < np.sqrt(np.nanmean(r.residual_mm**2)) < 20.0


def test_missing_landmarks_drop_out_and_sparse_frames_are_flagged(truth):
    frames, times, q = _preset(truth, "star-jump")
    frames, times, q = frames[:3], times[:3], q[:3]
    lm, x = _landmarks(truth, frames, times, q)
    xyz = np.array(lm.xyz)
    gone = [POINT_NAMES.index(n) for n in ("l_sternoclavicular", "head_top")]
    xyz[1, gone] = np.nan
    xyz[2, 4:] = np.nan  # 4 landmarks left
    lm = Landmarks(lm.names, lm.frames, lm.times, xyz, 50.0, "synthetic")
    r = solve_ik(truth, lm)
    assert list(r.ok) == [True, True, False]
    assert "4 of 25 landmarks (need 6)" in r.reason[2]
    assert np.all(np.isnan(r.q[2])) and np.all(np.isnan(r.residual_mm[2]))
    assert np.all(np.isnan(r.residual_mm[1, gone])) and np.all(np.isfinite(np.delete(r.residual_mm[1], gone)))
    jc = body_points(truth, r.q[1])[JC]
    assert 1e3 * np.max(np.linalg.norm(jc - x[1, JC], axis=1)) < 1.0


def test_weights_and_frames_select(truth):
    frames, times, q = _preset(truth, "piked")
    lm, _ = _landmarks(truth, frames, times, q)
    xyz = np.array(lm.xyz)
    xyz[:, POINT_NAMES.index("l_toe"), 2] += 0.05  # one landmark 50 mm off
    lm = Landmarks(lm.names, lm.frames, lm.times, xyz, 50.0, "synthetic")
    heavy = solve_ik(truth, lm, weights={"l_toe": 10.0}, frames=frames[:2])
    light = solve_ik(truth, lm, weights={"l_toe": 0.1}, frames=frames[:2])
    assert list(heavy.frames) == list(frames[:2])
    k = POINT_NAMES.index("l_toe")
    assert heavy.residual_mm[:, k].max() < light.residual_mm[:, k].min()
    assert light.residual_mm[:, k].min() > 40.0


def test_bad_input(truth):
    lm = Landmarks(("pelvis", "LKnee"), np.arange(1), np.zeros(1), np.zeros((1, 2, 3)), 50.0, "f.trc")
    with pytest.raises(InputError, match="f.trc: not body points: LKnee"):
        solve_ik(truth, lm)
    lm = Landmarks(("pelvis",), np.arange(1), np.zeros(1), np.zeros((1, 1, 3)), 50.0, "f.trc")
    with pytest.raises(InputError, match="no frame"):
        solve_ik(truth, lm, frames=[7])
    with pytest.raises(InputError, match="weights for landmarks not given: l_toe"):
        solve_ik(truth, lm, weights={"l_toe": 2.0})
    with pytest.raises(InputError, match="unknown pose variable 'elbow'"):
        solve_ik(truth, lm, variables=["elbow"])


# ---------------------------------------------------------------------------- commands
def _run(module, argv):
    import argparse

    ap = argparse.ArgumentParser()
    module.add_parser(ap.add_subparsers(dest="command"))
    return module.run(ap.parse_args(argv))


def test_ik_and_body_commands(truth, tmp_path, capsys):
    from mitrack.commands import body as body_cmd
    from mitrack.commands import ik as ik_cmd
    from mitrack.data.motion import read_motion_csv

    frames, times, q = _preset(truth, "star-jump")
    lm, _ = _landmarks(truth, frames, times, q)
    xyz = np.array(lm.xyz)
    xyz[1, 5:] = np.nan  # a frame with too few landmarks
    src = tmp_path / "star.csv"
    write_landmarks_csv(Landmarks(lm.names, lm.frames, lm.times, xyz, 50.0), src)
    argv = ["body", "--landmarks", str(src), "--mass", "65", "--out", str(tmp_path / "me.toml"),
            "--smooth-out", str(tmp_path / "me-smooth.toml")]  # fmt: skip
    assert _run(body_cmd, argv) == 0
    me, twin = load_body(tmp_path / "me.toml"), load_body(tmp_path / "me-smooth.toml")
    assert me.mass == pytest.approx(65.0, abs=1e-3) and twin.mass == pytest.approx(65.0, abs=1e-3)
    assert twin.lofts and np.array_equal([s.origin for s in twin.segments], [s.origin for s in me.segments])
    out = tmp_path / "pose.csv"
    argv = ["ik", str(src), "--body", str(tmp_path / "me.toml"), "--out", str(out), "--frames", f"0:{frames[4]}"]
    assert _run(ik_cmd, argv) == 0
    assert f"frame {frames[1]} not solved: 5 of 25 landmarks" in capsys.readouterr().out
    motion = read_motion_csv(out, me)
    assert list(motion.frames) == [frames[0], frames[2], frames[3]]  # FIRST:STOP, the sparse frame left out
    jc = [POINT_NAMES.index(n) for n in JOINT_CENTRES]
    err = np.linalg.norm(body_points(me, motion.q)[:, jc] - np.asarray(lm.xyz)[[0, 2, 3]][:, jc], axis=2)
    assert 1e3 * err.max() < 5.0  # the scaled body's heels are its template's shape: a few mm off
    res = (tmp_path / "pose-residuals.csv").read_text().splitlines()
    assert res[0].startswith("frame,time_s,ok,pelvis_residual_mm,lumbar_residual_mm")
    assert res[2].startswith(f"{frames[1]},") and res[2].split(",")[2] == "0" and len(res) == 5
    assert max(float(v) for v in res[1].split(",")[3:]) < 15.0


def test_commands_bad_input_exits_2_through_the_cli(truth, tmp_path, capsys):
    from mitrack.cli import main

    lm = Landmarks(("LKnee", "RKnee"), np.arange(2), np.arange(2) * 0.02, np.zeros((2, 2, 3)), 50.0)
    src = tmp_path / "other.csv"
    write_landmarks_csv(lm, src)
    assert main(["ik", str(src), "--body", str(default_body_path()), "--out", str(tmp_path / "p.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mitrack ik: error: ") and "other.csv" in err[0]
    assert not (tmp_path / "p.csv").exists()


def test_commands_bad_input(truth, tmp_path):
    from mitrack.commands import ik as ik_cmd

    lm = Landmarks(("LKnee", "RKnee"), np.arange(2), np.arange(2) * 0.02, np.zeros((2, 2, 3)), 50.0)
    src = tmp_path / "other.csv"
    write_landmarks_csv(lm, src)
    body = str(default_body_path())
    with pytest.raises(InputError):  # unknown marker names (no map fits, or not body points)
        _run(ik_cmd, ["ik", str(src), "--body", body, "--out", str(tmp_path / "p.csv")])
    frames, times, q = _preset(truth, "piked")
    lm, _ = _landmarks(truth, frames[:2], times[:2], q[:2])
    sparse = np.full_like(np.asarray(lm.xyz), np.nan)
    sparse[:, :3] = np.asarray(lm.xyz)[:, :3]
    write_landmarks_csv(Landmarks(lm.names, lm.frames, lm.times, sparse, 50.0), src)
    with pytest.raises(InputError, match="no usable frame"):
        _run(ik_cmd, ["ik", str(src), "--body", body, "--out", str(tmp_path / "p.csv")])
    with pytest.raises(InputError, match="--frames: expected FIRST:STOP"):
        _run(ik_cmd, ["ik", str(src), "--body", body, "--out", str(tmp_path / "p.csv"), "--frames", "5"])
