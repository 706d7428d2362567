"""Aerial-movement generator and motion files (no rendering)."""

import numpy as np
import pytest

from mitrack.body.kinematics import G, Kinematics
from mitrack.body.model import default_body_path, load_body
from mitrack.data.motion import generate, load_motion, read_motion_csv
from mitrack.data.presets import PRESETS, preset
from mitrack.data.profiles import Profile
from mitrack.data.synth import check_motion
from mitrack.io.toml import InputError
from mitrack.render.scene import load_scene

#: The paper's Table 1 ranges of the synthetic half-twisting somersault (m and deg).
PAPER_RANGES = {
    "pelvis_vertical": 0.790, "pelvis_ap": 0.980, "pelvis_lateral": 0.010,
    "somersault": 282, "tilt": 6, "twist": 175, "l_arm_abduction": 130,
    "r_arm_abduction": 130, "l_thigh_elevation": 40, "r_thigh_elevation": 40,
}  # fmt: skip


@pytest.fixture(scope="module")
def truth_body():
    return load_body(default_body_path(smooth=True))


@pytest.fixture(scope="module")
def half_twist_csv(truth_body, tmp_path_factory):
    path = tmp_path_factory.mktemp("motion") / "truth.csv"
    generate(preset("half-twist"), truth_body).write_csv(path)
    return path


def test_half_twist_truth_csv_has_paper_ranges(half_twist_csv, truth_body):
    m = read_motion_csv(half_twist_csv, truth_body)
    assert len(m.frames) == 11 and m.q.shape == (11, 57)
    ranges = m.ranges()
    for name, want in PAPER_RANGES.items():
        assert ranges[name] == pytest.approx(want, rel=0.03), name
    # all other variables still
    assert sorted(m.moving()) == sorted(PAPER_RANGES)
    # arms move fast, as in the paper (up to ~70 deg between frames)
    arm = m.display()[:, m.variables.index["l_arm_abduction"]]
    assert 50 < np.abs(np.diff(arm)).max() <= 70


def test_mass_centre_path_is_a_parabola(half_twist_csv, truth_body):
    m = read_motion_csv(half_twist_csv, truth_body)
    kin = Kinematics(truth_body)
    com = np.array([kin.mass_centre(q) for q in m.q])
    for axis in range(3):
        coef, res, *_ = np.polyfit(m.times, com[:, axis], 2, full=True)
        fit = np.polyval(coef, m.times)
        assert np.abs(fit - com[:, axis]).max() < 1e-3, axis
    az = np.polyfit(m.times, com[:, 2], 2)[0]
    assert az == pytest.approx(-G / 2, rel=1e-4)
    assert np.polyfit(m.times, com[:, 0], 2)[0] == pytest.approx(0, abs=1e-3)
    # symmetric flight: lands at take-off height
    assert com[-1, 2] == pytest.approx(com[0, 2], abs=1e-6)


@pytest.mark.parametrize(
    "name,frames,n_vars", [("half-twist", 11, 10), ("star-jump", 37, 15), ("piked", 43, 20), ("twisting", 45, 14)]
)
def test_presets_in_view_and_above_floor(name, frames, n_vars, truth_body):
    m = generate(preset(name), truth_body)
    assert len(m.frames) == frames
    assert len(m.moving()) == n_vars
    if name != "half-twist":
        assert m.fps == pytest.approx(50.0)
    assert check_motion(m, truth_body, load_scene("scenes/synthetic-3view.toml")) == []


def test_check_motion_reports_floor_and_view(truth_body):
    m = generate(preset("half-twist"), truth_body)
    low = m.select(slice(0, 2))
    low.q = low.q.copy()
    low.q[:, truth_body.variables.index["pelvis_vertical"]] = 0.3
    problems = check_motion(low, truth_body, load_scene("scenes/tiny-test.toml"))
    assert any("below the floor" in p for p in problems)
    assert any("outside camera" in p for p in problems)


def test_csv_round_trip_is_exact(half_twist_csv, truth_body, tmp_path):
    m = read_motion_csv(half_twist_csv, truth_body)
    again = tmp_path / "again.csv"
    m.write_csv(again)
    assert again.read_text() == half_twist_csv.read_text()
    m2 = read_motion_csv(again, truth_body)
    np.testing.assert_array_equal(m2.q, m.q)
    np.testing.assert_array_equal(m2.times, m.times)


def test_csv_missing_variables_are_zero_and_bare_names_work(tmp_path, truth_body):
    p = tmp_path / "m.csv"
    p.write_text("frame,time_s,pelvis_vertical,twist_deg\n0,0,1.5,90\n1,0.02,1.6,91\n")
    m = read_motion_csv(p, truth_body)
    d = m.display()
    assert d[1, m.variables.index["pelvis_vertical"]] == pytest.approx(1.6)
    assert d[0, m.variables.index["twist"]] == pytest.approx(90)
    assert np.count_nonzero(d[:, [i for i, n in enumerate(m.names)
                                  if n not in ("pelvis_vertical", "twist")]]) == 0  # fmt: skip
    assert m.fps == pytest.approx(50.0)


@pytest.mark.parametrize("text,match", [
    ("frame,time_s,elbow_deg\n0,0,1\n", r"m\.csv: column 'elbow_deg': unknown pose variable"),
    ("frame,time_s,twist_m\n0,0,1\n", r"column 'twist_m': unknown pose variable .*unit"),
    ("frame,time_s,twist_deg\n0,0,1\n1,0.04,1\n2,0.02,1\n", r"row 4: time_s .*time must increase"),
    ("frame,time_s,twist_deg\n0,0,1\n0,0.02,1\n", r"row 3: frame 0 does not follow"),
    ("frame,twist_deg\n0,1\n", r"missing column 'time_s'"),
    ("frame,time_s,twist_deg\n0,0,abc\n", r"row 2: twist_deg: expected a number"),
    ("frame,time_s,twist,twist_deg\n0,0,1,1\n", r"given twice"),
])  # fmt: skip
def test_csv_errors_name_file_and_field(tmp_path, truth_body, text, match):
    p = tmp_path / "m.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_motion_csv(p, truth_body)


def test_unknown_preset_and_missing_file(truth_body, tmp_path):
    with pytest.raises(InputError, match=r"unknown preset 'backflip' \(presets: half-twist"):
        load_motion("backflip", truth_body)
    with pytest.raises(InputError, match=r"nope\.csv: file does not exist"):
        load_motion(str(tmp_path / "nope.csv"), truth_body)
    assert set(PRESETS) == {"half-twist", "star-jump", "piked", "twisting"}


def test_profile_shapes_and_validation():
    p = Profile(((0.2, 0.0), (0.6, 100.0)), "minjerk")
    v = p(np.array([0.0, 0.2, 0.4, 0.6, 1.0]))
    np.testing.assert_allclose(v, [0, 0, 50, 100, 100])
    assert Profile(((0, 0), (1, 10)), "linear")(0.25)[0] == pytest.approx(2.5)
    assert Profile(((0, 0), (1, 10)), "cosine")(0.5)[0] == pytest.approx(5.0)
    with pytest.raises(ValueError, match=r"Profile\(\): phases must increase"):
        Profile(((0.5, 0), (0.2, 1)))
    with pytest.raises(ValueError, match=r"Profile\(\): shape must be one of"):
        Profile(((0, 0),), "cubic")
