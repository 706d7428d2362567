"""``mitrack export``: a run's joint centres written as TRC, C3D and CSV and read back."""

import json

import numpy as np
import pytest

from mitrack import cli
from mitrack.body.kinematics import Kinematics
from mitrack.body.points import JOINT_CENTRES, POINT_NAMES, body_points
from mitrack.data.dataset import Dataset
from mitrack.data.motion import read_motion_csv
from mitrack.io.files import write_table_csv
from mitrack.io.landmarks import read_landmarks
from mitrack.report.export import run_landmarks

#: Three fields of the tiny scene (as tests/test_track.py's MOTION).
MOTION = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,0.00,0,0,80,80
1,0.02,1.03,0.03,0.01,6,3,80,80
2,0.04,1.06,0.06,0.02,12,6,80,80
"""
#: Known tracked poses (other than the truth, so that the export reads the run, not the truth).
TRACKED = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_thigh_elevation_deg
0,0.00,1.01,0.02,0.00,5,10,20
1,0.02,1.04,0.05,0.01,15,20,30
2,0.04,1.07,0.08,0.02,25,30,40
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory, mi):
    """A tiny dataset made by ``mitrack synth`` and a hand-written run folder of it."""
    root = tmp_path_factory.mktemp("export")
    (root / "motion.csv").write_text(MOTION)
    rc = cli.main(["synth", "--motion", str(root / "motion.csv"), "--scene", "scenes/tiny-test.toml",
                   "--out", str(root / "ds"), "--spp", "1", "--no-progress"])  # fmt: skip
    assert rc == 0
    body = Dataset.load(root / "ds", check_images=False).load_body()
    (root / "tracked.csv").write_text(TRACKED)
    q = read_motion_csv(root / "tracked.csv", body).q
    var = body.variables
    header = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in var], "score", "flag"]
    rows = [[f, 0.02 * f, *[float(x) for x in var.to_display(qf)], 0.1, 0] for f, qf in enumerate(q)]
    (root / "run").mkdir()
    write_table_csv(root / "run" / "track.csv", header, rows)
    (root / "run" / "run.json").write_text(json.dumps({"dataset": str(root / "ds")}))
    kin = Kinematics(body)
    cols = [[s.name for s in body.segments].index(s) for s in JOINT_CENTRES.values()]
    centres = np.array([kin.joint_centres(qf)[cols] for qf in q])
    ends = np.asarray(body_points(body, q, POINT_NAMES[len(JOINT_CENTRES) :]))  # the end points
    return root, np.concatenate([centres, ends.reshape(len(q), -1, 3)], axis=1)


@pytest.fixture
def main():
    """``mitrack.cli.main``, which lists ``export`` among its commands."""
    assert "export" in cli.COMMANDS
    return cli.main


@pytest.mark.parametrize("fmt", ["trc", "c3d", "csv"])
def test_exported_joint_centres_read_back_equal_kinematics(run, main, tmp_path, fmt):
    """Joint centres (the kinematics' segment origins) and end points, read back within 1e-6 m."""
    root, centres = run
    out = tmp_path / f"joints.{fmt}"
    assert main(["export", str(root / "run"), "--format", fmt, "--out", str(out)]) == 0
    lm = read_landmarks(out)
    assert lm.names == POINT_NAMES
    np.testing.assert_array_equal(lm.frames, [0, 1, 2])
    np.testing.assert_allclose(lm.xyz, centres, atol=1e-6, rtol=0)
    assert lm.rate_hz == pytest.approx(50.0)


def test_pose2sim_names_where_halpe_has_one(run, main, tmp_path):
    root, centres = run
    out = tmp_path / "joints.trc"
    assert main(["export", str(root / "run" / "track.csv"), "--out", str(out), "--names", "pose2sim"]) == 0
    lm = read_landmarks(out)
    assert lm.names[:4] == ("Hip", "lumbar", "thoracic", "Neck") and "RKnee" in lm.names
    np.testing.assert_allclose(lm.point("RKnee"), centres[:, list(JOINT_CENTRES).index("r_knee")], atol=1e-6)
    assert run_landmarks(root / "run").names == POINT_NAMES


@pytest.mark.parametrize("args,match", [
    (["--out", "j.trc", "--format", "csv"], "the file name does not end in .csv"),
    (["--out", "j.txt"], "format 'txt' is not one of trc, c3d, csv"),
    (["--out", "j.csv", "--up", "y"], "a CSV landmark file is in the lab frame"),
])  # fmt: skip
def test_bad_options_exit_2_with_one_line(run, main, tmp_path, capsys, args, match):
    root, _ = run
    args = [a if not a.startswith("j.") else str(tmp_path / a) for a in args]
    assert main(["export", str(root / "run"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mitrack export: error:") and match in err


def test_bad_run_exits_2(run, main, tmp_path, capsys):
    root, _ = run
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "j.trc")]) == 2
    assert "track.csv: file does not exist" in capsys.readouterr().err
    (tmp_path / "track.csv").write_text((root / "run" / "track.csv").read_text())
    (tmp_path / "run.json").write_text("{}")
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "j.trc")]) == 2
    assert "run.json: dataset: missing" in capsys.readouterr().err
    (tmp_path / "run.json").write_text(json.dumps({"dataset": str(root / "ds")}))
    (tmp_path / "track.csv").write_text("frame,time_s\n0,0\n")
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "j.trc")]) == 2
    assert "missing column 'pelvis_ap_m'" in capsys.readouterr().err
