"""``mitrack evaluate --joints``: joint-centre errors against a known pelvis offset."""

import json

import numpy as np
import pytest

from mitrack import cli
from mitrack.body.points import JOINT_CENTRES, body_points
from mitrack.data.dataset import Dataset
from mitrack.data.motion import read_motion_csv
from mitrack.io.files import write_table_csv
from mitrack.io.landmarks import Landmarks, write_landmarks_csv

#: Three fields of the tiny scene (as tests/test_export.py's MOTION).
MOTION = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,0.00,0,0,80,80
1,0.02,1.03,0.03,0.01,6,3,80,80
2,0.04,1.06,0.06,0.02,12,6,80,80
"""
#: The tracked poses: the truth moved by (30, 40, 0) mm, so every joint centre is 50 mm off.
OFFSET_M = np.array([0.03, 0.04, 0.0])


@pytest.fixture(scope="module")
def data(tmp_path_factory, mi):
    """A tiny synthetic dataset and a hand-written run of it, its pelvis offset from the truth."""
    root = tmp_path_factory.mktemp("evaljoints")
    (root / "motion.csv").write_text(MOTION)
    rc = cli.main(["synth", "--motion", str(root / "motion.csv"), "--scene", "scenes/tiny-test.toml",
                   "--out", str(root / "ds"), "--spp", "1", "--no-progress"])  # fmt: skip
    assert rc == 0
    ds = Dataset.load(root / "ds", check_images=False)
    body = ds.load_body()
    var = body.variables
    q = read_motion_csv(root / "ds" / ds.truth_file, body).q.copy()
    q_truth = q.copy()
    q[:, var.index["pelvis_ap"]] += OFFSET_M[0]
    q[:, var.index["pelvis_lateral"]] += OFFSET_M[1]
    header = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in var], "score", "flag"]
    rows = [[f, 0.02 * f, *[float(x) for x in var.to_display(qf)], 0.1, 0] for f, qf in enumerate(q)]
    (root / "run").mkdir()
    write_table_csv(root / "run" / "track.csv", header, rows)
    (root / "run" / "run.json").write_text(json.dumps({"dataset": str(root / "ds"), "tracked": ["pelvis_ap"]}))
    return root, ds, body, q_truth


def test_every_joint_error_equals_the_pelvis_offset(data, tmp_path):
    root, ds, _, _ = data
    out = tmp_path / "eval.json"
    rc = cli.main(["evaluate", str(root / "run"), "--truth", str(root / "ds" / "truth.csv"), "--joints",
                   "--json", str(out)])  # fmt: skip
    assert rc == 0
    result = json.loads(out.read_text())
    assert list(result["joints"]) == list(JOINT_CENTRES)
    for v in result["joints"].values():
        assert v["rms_mm"] == pytest.approx(50.0, abs=1e-6)
        assert v["max_mm"] == pytest.approx(50.0, abs=1e-6)
    assert result["joints_overall"]["overall"]["rms_mm"] == pytest.approx(50.0, abs=1e-6)
    assert result["joints_overall"]["frames"] == 3
    assert result["variables"]["pelvis_ap"]["rms_error"] == pytest.approx(30.0, abs=1e-6)


def test_truth_joint_centres_from_a_landmark_file(data, tmp_path, capsys):
    root, _, body, q_truth = data
    names = ("pelvis", "l_knee", "r_wrist")
    xyz = body_points(body, q_truth, names)
    xyz[1, 2] = np.nan  # r_wrist missing in frame 1: it drops out of that frame
    lm_file = tmp_path / "truth-landmarks.csv"
    write_landmarks_csv(Landmarks(names, np.arange(3), 0.02 * np.arange(3), xyz, 50.0), lm_file)
    out = tmp_path / "eval.json"
    rc = cli.main(["evaluate", str(root / "run"), "--truth", str(root / "ds" / "truth.csv"), "--joints",
                   "--landmarks", str(lm_file), "--json", str(out)])  # fmt: skip
    assert rc == 0
    result = json.loads(out.read_text())
    assert list(result["joints"]) == [n for n in JOINT_CENTRES if n in names]  # the body's order
    for v in result["joints"].values():
        assert v["rms_mm"] == pytest.approx(50.0, abs=1e-6) and v["max_mm"] == pytest.approx(50.0, abs=1e-6)
    assert "l_knee" in capsys.readouterr().out


def test_bad_joint_input_exits_2(data, tmp_path, capsys):
    root, _, _, _ = data
    truth = str(root / "ds" / "truth.csv")
    assert cli.main(["evaluate", str(root / "run"), "--truth", truth, "--landmarks", truth]) == 2
    assert "need --joints" in capsys.readouterr().err
    assert cli.main(["evaluate", str(root / "run"), "--truth", truth, "--joints", "--map", "HALPE_26"]) == 2
    assert "--landmarks" in capsys.readouterr().err
    lm_file = tmp_path / "toes.csv"
    write_landmarks_csv(Landmarks(("l_toe",), np.arange(3), 0.02 * np.arange(3), np.zeros((3, 1, 3)), 50.0),
                        lm_file)  # fmt: skip
    assert cli.main(["evaluate", str(root / "run"), "--truth", truth, "--joints", "--landmarks", str(lm_file)]) == 2
    assert "no joint centre" in capsys.readouterr().err
    short = tmp_path / "short.csv"
    write_landmarks_csv(Landmarks(("pelvis",), np.arange(2), 0.02 * np.arange(2), np.zeros((2, 1, 3)), 50.0), short)
    assert cli.main(["evaluate", str(root / "run"), "--truth", truth, "--joints", "--landmarks", str(short)]) == 2
    assert "no frame(s) [2]" in capsys.readouterr().err
