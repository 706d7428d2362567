"""The movement suite: its measures on hand-made inputs, the case list, resampling, one tiny case."""

import json
import math

import numpy as np
import pytest

from mitrack.body.kinematics import Kinematics
from mitrack.body.model import default_body_path, load_body
from mitrack.data.motion import generate, read_motion_csv, resample
from mitrack.data.presets import PRESETS
from mitrack.io.toml import InputError
from mitrack.report.joints import (
    LOST_MM,
    direction_summary,
    field_summary,
    joint_centre_errors,
    joint_summary,
    judge,
    limb_axes,
    limb_direction_errors,
    variable_class,
)
from mitrack.report.suite import Case, case_motion, load_cases, run_suite
from mitrack.track.run import TrackConfig


@pytest.fixture(scope="module")
def bodies():
    return load_body(default_body_path(smooth=True)), load_body(default_body_path())


# ---------------------------------------------------------------------------- measures
def test_joint_centre_error_of_an_offset_pose_is_the_offset(bodies):
    truth_body, track_body = bodies
    V = track_body.variables
    q = V.pack({"pelvis_vertical": 1.2, "somersault": 40.0, "l_arm_abduction": 90.0}, display=True)
    moved = q.copy()
    moved[[V.index["pelvis_ap"], V.index["pelvis_lateral"], V.index["pelvis_vertical"]]] += [0.01, -0.02, 0.02]
    e = joint_centre_errors(np.stack([q, q]), np.stack([q, moved]), truth_body, track_body)
    assert e.shape == (2, len(track_body.segments))
    np.testing.assert_allclose(e[0], 0.0, atol=1e-9)  # the two shipped bodies share their joint centres
    np.testing.assert_allclose(e[1], 30.0, atol=1e-9)  # |(10, -20, 20)| mm at every joint


def test_joint_centre_error_of_a_bent_elbow_moves_only_the_arm_beyond_it(bodies):
    _, body = bodies
    V = body.variables
    q = V.pack({"pelvis_vertical": 1.2}, display=True)
    bent = q.copy()
    bent[V.index["l_forearm_elevation"]] = math.radians(30.0)
    e = joint_centre_errors(q, bent, body, body)[0]
    names = [s.name for s in body.segments]
    forearm = Kinematics(body).joint_centres(q)[names.index("l_forearm")]
    hand = Kinematics(body).joint_centres(q)[names.index("l_hand")]
    assert e[names.index("l_hand")] == pytest.approx(2000 * np.linalg.norm(hand - forearm) * math.sin(math.radians(15)))
    assert np.count_nonzero(e > 1e-9) == 1


def test_limb_direction_error_sees_the_direction_not_the_spin_about_the_long_axis(bodies):
    """Elevation of an arm abducted 90 deg spins it about its own axis (no direction error,
    where the elevation angle is 30 deg off); at 0 deg of abduction the same elevation is a
    30 deg error of the arm and of what it carries; a bent elbow moves the forearm and hand
    only, and a turned trunk moves no limb in its parent's frame."""
    _, body = bodies
    V = body.variables
    assert set(limb_axes(body)) == {f"{s}_{n}" for s in "lr" for n in ("upper_arm", "forearm", "hand", "thigh",
                                                                        "calf", "foot")}  # fmt: skip

    def moved(base, **change):
        q = V.pack({"pelvis_vertical": 1.2, **base}, display=True)
        t = q.copy()
        for name, deg in change.items():
            t[V.index[name]] += math.radians(deg)
        return {n: float(e[0]) for n, e in limb_direction_errors(q, t, body, body).items()}

    assert max(moved({"l_arm_abduction": 90.0}, l_arm_elevation=30.0).values()) < 1e-6
    down = moved({}, l_arm_elevation=30.0)
    assert down["l_upper_arm"] == pytest.approx(30.0) and down["r_upper_arm"] < 1e-6
    elbow = moved({}, l_forearm_elevation=20.0)
    assert elbow["l_forearm"] == pytest.approx(20.0) and elbow["l_upper_arm"] < 1e-6
    assert max(moved({}, somersault=40.0, twist=25.0).values()) < 1e-6
    summary = direction_summary({"l_upper_arm": np.array([3.0, 4.0]), "r_calf": np.array([1.0, 1.0])})
    assert summary["segments"]["l_upper_arm"] == {"rms_deg": pytest.approx(math.sqrt(12.5), abs=1e-3), "max_deg": 4.0}
    assert summary["worst_rms_deg"] == pytest.approx(math.sqrt(12.5), abs=1e-3)


def test_lost_flag_recall_and_false_flags():
    # five fields: two lost (one joint 60 mm off; every joint 80 mm off), one of them flagged;
    # of the three good fields (one exactly at the limit) one is flagged
    e = np.array([[1, 2, 3], [1, 60, 3], [LOST_MM, 0, 0], [80, 80, 80], [5, 5, 5]], float)
    flags = [False, True, True, False, False]
    s = field_summary(e, flags, [10, 11, 12, 13, 14])
    assert s["lost"] == [11, 13] and s["flagged"] == [11, 12]
    assert s["flag_recall"] == 0.5
    assert s["false_flag_rate"] == pytest.approx(1 / 3)
    none_lost = field_summary(e[[0, 4]], [False, False], [0, 1])
    assert none_lost["flag_recall"] is None and none_lost["false_flag_rate"] == 0.0
    j = joint_summary(e, ["a", "b", "c"])
    assert j["max_mm"] == 80 and j["field_max_mm"] == [3, 60, 50, 80, 5]
    assert j["rms_mm"] == pytest.approx(math.sqrt(np.mean(e**2)))
    assert j["joint_rms_mm"]["c"] == pytest.approx(math.sqrt((9 + 9 + 6400 + 25) / 5), abs=0.01)
    with pytest.raises(ValueError, match="field_summary"):
        field_summary(e, flags[:4], [0, 1, 2, 3, 4])


def test_variables_are_classed_by_the_body_table(bodies):
    V = bodies[1].variables
    got = {n: variable_class(V[n]) for n in ("somersault", "twist", "pelvis_ap", "l_arm_abduction",
                                             "r_thigh_elevation", "l_foot_abduction", "r_arm_rotation",
                                             "l_calf_rotation", "abdomen_flexion", "l_clavicle_elevation")}  # fmt: skip
    assert got == {"somersault": "orientation", "twist": "orientation", "pelvis_ap": "pelvis",
                   "l_arm_abduction": "limb_angle", "r_thigh_elevation": "limb_angle",
                   "l_foot_abduction": "limb_angle", "r_arm_rotation": "long_axis",
                   "l_calf_rotation": "long_axis", "abdomen_flexion": "other",
                   "l_clavicle_elevation": "other"}  # fmt: skip


def test_judge_applies_the_targets_per_class():
    variables = {"twist": {"rms_error": 0.9}, "pelvis_ap": {"rms_error": 12.0},
                 "l_arm_abduction": {"rms_error": 2.0}, "l_arm_rotation": {"rms_error": 40.0}}  # fmt: skip
    classes = {"twist": "orientation", "pelvis_ap": "pelvis", "l_arm_abduction": "limb_angle",
               "l_arm_rotation": "long_axis"}  # fmt: skip
    fields = {"lost": [], "flagged": [3], "flag_recall": None, "false_flag_rate": 0.1}
    t = judge(variables, classes, {"rms_mm": 15.0}, fields)
    assert t["orientation"] is True and t["pelvis"] is False and t["limb_angles"] is True
    assert t["joint_centres"] is True and t["no_field_lost"] is True
    assert t["flag_recall"] is None and t["false_flags"] is False
    assert t["worst"]["long_axis"] == 40.0  # reported, not judged
    assert judge({}, {}, {"rms_mm": 25.0}, fields)["orientation"] is None
    assert t["limb_directions"] is None  # no direction figures given
    assert judge(variables, classes, {"rms_mm": 15.0}, fields, {"worst_rms_deg": 3.5})["limb_directions"] is False
    assert judge(variables, classes, {"rms_mm": 15.0}, fields, {"worst_rms_deg": 1.1})["limb_directions"] is True


# ---------------------------------------------------------------------------- motions
def test_resampling_a_preset_keeps_the_poses_at_shared_times(bodies):
    body = bodies[0]
    spec = PRESETS["star-jump"]()
    native = generate(spec, body)  # 50 Hz
    half = resample(native, 25.0, body, spec)
    assert half.fps == pytest.approx(25.0) and len(half.frames) == (len(native.frames) + 1) // 2
    np.testing.assert_allclose(half.times, native.times[::2], atol=1e-12)
    np.testing.assert_allclose(half.q, native.q[::2], atol=1e-9)
    # upsampled, the mass centre stays on the flight parabola
    double = resample(native, 100.0, body, spec)
    np.testing.assert_allclose(double.q[::2], native.q, atol=1e-9)
    kin = Kinematics(body)
    np.testing.assert_allclose([kin.mass_centre(q) for q in double.q], double.com, atol=1e-9)
    assert resample(native, 0.0, body) is native and resample(native, 50.0, body) is native


def test_resampling_a_motion_file_splines_through_its_frames(tmp_path, bodies):
    body = bodies[0]
    csv = tmp_path / "m.csv"
    csv.write_text("frame,time_s,pelvis_vertical_m,l_arm_abduction_deg\n"
                   "0,0.0,1.0,10\n1,0.04,1.1,40\n2,0.08,1.15,60\n3,0.12,1.1,50\n")  # fmt: skip
    m = read_motion_csv(csv, body)
    up = resample(m, 50.0, body)
    assert len(up.frames) == 7 and up.com is None
    np.testing.assert_allclose(up.q[::2], m.q, atol=1e-12)
    case = Case("m", str(csv), "scenes/tiny-test.toml", rate_hz=50.0, frames=(2, 5))
    assert case_motion(case, body).frames.tolist() == [2, 3, 4]


def test_the_shipped_case_list_and_its_refusals(tmp_path):
    full, quick = load_cases(), load_cases(which="quick")
    movements = {c.movement for c in full}
    assert set(PRESETS) <= movements
    assert len(movements - set(PRESETS)) >= 2 and all(m.endswith(".csv") for m in movements - set(PRESETS))
    assert {c.rate_hz for c in full} >= {50.0, 25.0}
    assert {c.scene.rsplit("/", 1)[-1] for c in full} == {"synthetic-3view.toml", "studio-4view.toml",
                                                          "synthetic-3view-lamps-left.toml"}  # fmt: skip
    assert [c for c in full if c.table1] and all(c.frames for c in quick)
    bad = tmp_path / "cases.toml"
    bad.write_text('[[full]]\nname = "x"\nmovement = "backflip"\nscene = "scenes/tiny-test.toml"\n')
    with pytest.raises(InputError, match=r"full\[0\]\.movement: unknown movement 'backflip'"):
        load_cases(bad)
    bad.write_text('[[full]]\nname = "x"\nmovement = "piked"\nscene = "scenes/tiny-test.toml"\nfps = 50\n')
    with pytest.raises(InputError, match=r"full\[0\]\.fps: unknown key"):
        load_cases(bad)
    bad.write_text('[[full]]\nname = "x"\nmovement = "piked"\nscene = "scenes/tiny-test.toml"\nframes = [5, 2]\n')
    with pytest.raises(InputError, match=r"frames: expected \[FIRST, STOP\]"):
        load_cases(bad)
    with pytest.raises(InputError, match="no \\[\\[quick\\]\\] case"):
        load_cases(bad, "quick")
    two = '[[full]]\nname = "x"\nmovement = "piked"\nscene = "scenes/tiny-test.toml"\n'
    bad.write_text(two + two)
    with pytest.raises(InputError, match=r"full\[1\]\.name: 'x' names an earlier case too"):
        load_cases(bad)


def test_every_shipped_motion_file_loads_with_known_variables_inside_their_bounds(bodies):
    from pathlib import Path

    truth, track = bodies
    files = {c.movement for w in ("full", "quick") for c in load_cases(which=w) if c.movement not in PRESETS}
    assert files
    for path in files:
        header = Path(path).read_text().splitlines()[0].split(",")
        motion = read_motion_csv(path, truth)  # an unknown variable or unit is an InputError
        assert len(header) - 2 == len(truth.variables), path  # every variable has its column
        assert truth.variables.names == track.variables.names
        assert 20 <= len(motion.frames) <= 120, path
        assert not [n for q in motion.q for n in truth.variables.out_of_bounds(q)], path
        assert len(motion.moving()) >= 20, path
        # its provenance (source, frames, licence, command) is written down beside it
        readme = (Path(path).parent / "README.md").read_text()
        assert Path(path).name in readme


def test_every_shipped_case_stays_in_view_of_its_studio(bodies):
    from mitrack.data.synth import check_motion
    from mitrack.render.scene import load_scene

    for which in ("full", "quick"):
        for case in load_cases(which=which):
            motion = case_motion(case, bodies[0])
            assert not check_motion(motion, bodies[0], load_scene(case.scene)), case.name
            if case.rate_hz:
                assert motion.fps == pytest.approx(case.rate_hz)


# ---------------------------------------------------------------------------- end to end
#: Two fields of the pelvis drifting with a twist (pointed toes, above the floor), as tests/test_track.py.
MOTION = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,0.00,0,0,80,80
1,0.02,1.03,0.03,0.01,6,3,80,80
"""
CONFIG = """\
[track]
save_images = false

[track.render]
scale = 1.0
spp = 4
ad_spp = 4

[track.coarse]
scale = 0.5

[track.refine]
rounds = 2
"""


def test_one_tiny_case_end_to_end_and_its_reuse(tmp_path, mi):
    (tmp_path / "motion.csv").write_text(MOTION)
    (tmp_path / "track.toml").write_text(CONFIG)
    (tmp_path / "cases.toml").write_text('[[full]]\nname = "tiny"\nmovement = "motion.csv"\n'
                                         'scene = "scenes/tiny-test.toml"\nspp = 8\nscale = 1.0\n')  # fmt: skip
    cases, cfg = load_cases(tmp_path / "cases.toml"), TrackConfig.from_file(tmp_path / "track.toml")
    out = tmp_path / "suite.json"
    doc = run_suite(cases, out, tmp_path / "work", [0], cfg)
    saved = json.loads(out.read_text())
    r = saved["cases"]["tiny-seed0"]
    assert saved["machine"]["cores"] >= 1 and saved["backend"] == doc["backend"] == r["backend"]
    assert r["backend"]["variant"] == mi.variant()
    assert r["frames"] == 2 and set(r["tracked"]) == {"pelvis_ap", "pelvis_lateral", "pelvis_vertical",
                                                     "somersault", "tilt", "twist"}  # fmt: skip
    assert len(r["joint_centres"]["field_rms_mm"]) == 2 and r["joint_centres"]["rms_mm"] < 40.0
    assert r["seconds_per_field"] > 0 and r["renders_per_field"] > 0 and r["wall_s"] > 0
    assert set(r["targets"]) >= {"orientation", "pelvis", "joint_centres", "no_field_lost", "false_flags",
                                 "limb_directions"}  # fmt: skip
    assert r["limb_directions"]["worst_rms_deg"] is not None and r["limb_directions"]["worst_rms_deg"] < 1e-6
    assert saved["summary"]["cases"] == 1 and saved["summary"]["fields"] == 2
    # a rerun reuses the finished case instead of tracking again
    result = tmp_path / "work" / "runs" / "tiny" / "seed0" / "suite-case.json"
    stamp = result.stat().st_mtime_ns
    again = run_suite(cases, out, tmp_path / "work", [0], cfg)
    assert result.stat().st_mtime_ns == stamp and again["cases"]["tiny-seed0"] == r
    # a result written by older measures is measured again, not tracked again
    stale = {k: v for k, v in r.items() if k != "limb_directions"}
    result.write_text(json.dumps(stale))
    run_log = (tmp_path / "work" / "runs" / "tiny" / "seed0" / "track.csv").stat().st_mtime_ns
    again = run_suite(cases, out, tmp_path / "work", [0], cfg)
    assert again["cases"]["tiny-seed0"] == r and json.loads(result.read_text()) == r
    assert (tmp_path / "work" / "runs" / "tiny" / "seed0" / "track.csv").stat().st_mtime_ns == run_log
    # without its dataset the stored result is kept as it is, not lost to an error
    import shutil

    shutil.rmtree(tmp_path / "work" / "datasets" / "tiny")
    result.write_text(json.dumps(stale))
    assert run_suite(cases, out, tmp_path / "work", [0], cfg)["cases"]["tiny-seed0"] == stale


def test_machine_names_the_cpu_and_its_vector_width(tmp_path):
    from mitrack.report.machine import machine

    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: AMD EPYC\ncpu family\t: 26\nmodel\t\t: 2\n"
                    "flags\t\t: fpu sse2 avx avx2 avx512f avx512dq\n\n"
                    "processor\t: 1\nmodel name\t: AMD EPYC\n")  # fmt: skip
    m = machine(info)
    assert (m["cpu"], m["cpu_family"], m["cpu_model"], m["vector"]) == ("AMD EPYC", "26", "2", "avx512f")
    info.write_text("model name\t: Intel Xeon\nflags\t\t: fpu sse2 avx avx2 fma\n")
    assert machine(info)["vector"] == "avx2"
    m = machine(tmp_path / "missing")
    assert m["vector"] is None and m["cpu_family"] is None and m["cores"] >= 1
