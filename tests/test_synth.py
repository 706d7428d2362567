"""``mitrack synth`` end to end on the tiny scene, truth vs tracking body, bad input."""

import json

import numpy as np
import pytest

from mitrack.body.kinematics import Kinematics
from mitrack.body.model import default_body_path, load_body
from mitrack.cli import main
from mitrack.data.dataset import Dataset
from mitrack.data.motion import generate, read_motion_csv
from mitrack.data.presets import preset
from mitrack.io.toml import InputError

#: A motion that fits the tiny-test cameras (hovering, feet half flexed).
TINY_CSV = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,l_arm_abduction_deg,r_arm_abduction_deg,twist_deg,\
l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,20,20,0,80,80
1,0.02,1.01,0.02,50,30,10,80,80
2,0.04,1.02,0.04,80,40,20,80,80
"""
FAST = ["--spp", "2", "--scale", "0.5", "--no-progress"]


@pytest.fixture(scope="module")
def bodies():
    return load_body(default_body_path(smooth=True)), load_body(default_body_path())


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("synth")
    (root / "tiny.csv").write_text(TINY_CSV)
    rc = main(["synth", "--motion", str(root / "tiny.csv"), "--scene", "scenes/tiny-test.toml",
               "--out", str(root / "ds"), "--spp", "4", "--noise", "0.01", "--seed", "3",
               "--no-progress"])  # fmt: skip
    assert rc == 0
    return root


def test_truth_and_tracking_bodies_share_joint_centres(bodies):
    truth, track = bodies
    m = generate(preset("half-twist"), truth)
    kt, kk = Kinematics(truth), Kinematics(track)
    for q in m.q:
        np.testing.assert_array_equal(kt.joint_centres(q), kk.joint_centres(q))
    np.testing.assert_allclose(kt.mass_centre(m.q[5]), kk.mass_centre(m.q[5]), atol=1e-12)


def test_truth_body_silhouettes_differ_from_tracking_body(bodies, mi):
    from mitrack.data.synth import silhouette_iou
    from mitrack.render.scene import Scene, load_scene

    truth, track = bodies
    spec = load_scene("scenes/synthetic-3view.toml")
    a, b = Scene(spec, truth, scale=0.5), Scene(spec, track, scale=0.5)  # 384 x 288
    m = generate(preset("half-twist"), truth)
    iou = np.array([silhouette_iou(a, b, m.q[i]) for i in (0, 4, 8)])
    assert np.all(np.isfinite(iou))
    assert 0.8 < iou.mean() < 0.97, iou


def test_small_synth_writes_a_loadable_dataset(tiny, bodies):
    ds = Dataset.load(tiny / "ds")
    assert ds.cameras == ("front", "side") and ds.n_frames == 3
    assert ds.image_sizes == ((120, 90), (120, 90)) and ds.transfer == "sRGB"
    assert (tiny / "ds" / "contact_sheet.png").is_file()
    assert ds.body_path == default_body_path()
    assert ds.flight is None  # a motion CSV says nothing of flight (generated movements: all airborne)
    assert 0.8 < ds.synthesis["iou_mean"] < 0.97
    truth = ds.truth()
    want = read_motion_csv(tiny / "tiny.csv", bodies[1])
    np.testing.assert_allclose(truth.q, want.q, atol=1e-12)
    assert ds.initial_pose["l_arm_abduction"] == pytest.approx(20.0)
    assert [s.name for s in ds.stages.stages] == ["pelvis", "arms"]  # feet stay at 80 deg
    img = ds.target(1, "front", scale=0.5)
    assert img.shape == (45, 60, 3) and 0 < img.mean() < 1
    # the body is in the picture: the rendered body region is brighter than the wall
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene

    scene = Scene(ds.load_scene(), ds.load_body(), scale=1.0)
    scene.set_pose(truth.q[1])
    mask = Renderer(scene).mask(0)
    full = ds.target(1, "front")
    assert full[mask].mean() > 2 * full[~mask].mean()


def test_resume_skips_complete_images_and_refuses_other_settings(tiny, capsys):
    ds = tiny / "ds"
    before = (ds / "camside" / "0001.png").read_bytes()
    (ds / "camside" / "0001.png").unlink()
    (ds / "dataset.toml").unlink()  # as if killed before the end
    with pytest.raises(InputError, match="not a complete dataset"):
        Dataset.load(ds)
    args = [
        "synth",
        "--motion",
        str(tiny / "tiny.csv"),
        "--scene",
        "scenes/tiny-test.toml",
        "--out",
        str(ds),
        "--spp",
        "4",
        "--noise",
        "0.01",
        "--seed",
        "3",
        "--no-progress",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "rendered 1 images, kept 5" in out
    assert (ds / "camside" / "0001.png").read_bytes() == before  # seeded: identical
    Dataset.load(ds)
    assert main(args[:-1] + ["--spp", "8", "--no-progress"]) == 2
    assert "holds a synth with other settings (settings)" in capsys.readouterr().err
    assert json.loads((ds / ".synth.json").read_text())["settings"]["spp"] == 4


def test_motion_csv_round_trip_gives_identical_truth(tmp_path, mi):
    a, b = tmp_path / "a", tmp_path / "b"
    common = ["--scene", "scenes/tiny-test.toml", "--frames", "0:2", "--allow-out-of-view"] + FAST
    assert main(["synth", "--motion", "half-twist", "--out", str(a)] + common) == 0
    assert main(["synth", "--motion", str(a / "truth.csv"), "--out", str(b)] + common) == 0
    assert (a / "truth.csv").read_text() == (b / "truth.csv").read_text()
    da, db = Dataset.load(a), Dataset.load(b)
    ta, tb = da.truth(), db.truth()
    np.testing.assert_array_equal(ta.q, tb.q)
    assert len(ta.frames) == 2
    # --scale 0.5: images at half the camera size; targets are sized from the scene cameras
    assert da.image_sizes[0] == (60, 45) and da.camera_sizes[0] == (120, 90)
    assert da.target(0, 0, scale=0.25).shape == (22, 30, 3)


@pytest.mark.parametrize("motion,scene,err", [
    ("backflip", "scenes/tiny-test.toml", "unknown preset 'backflip'"),
    ("half-twist", "scenes/no-such.toml", "no-such.toml: file does not exist"),
    ("half-twist", "scenes/tiny-test.toml", "problems, e.g. frame 0"),  # out of the tiny views
    ("BAD_CSV", "scenes/tiny-test.toml", "column 'l_elbow_deg': unknown pose variable"),
    ("BACK_CSV", "scenes/tiny-test.toml", "row 3: time_s 0.0 is not after"),
])  # fmt: skip
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, motion, scene, err):
    (tmp_path / "BAD_CSV.csv").write_text("frame,time_s,l_elbow_deg\n0,0,1\n")
    (tmp_path / "BACK_CSV.csv").write_text("frame,time_s,twist_deg\n0,0.02,1\n1,0.0,1\n")
    if motion.endswith("_CSV"):
        motion = str(tmp_path / f"{motion}.csv")
    out = tmp_path / "out"
    assert main(["synth", "--motion", motion, "--scene", scene, "--out", str(out)] + FAST) == 2
    msg = capsys.readouterr().err
    assert err in msg and msg.startswith("mitrack synth: error:")
    assert not out.exists()


def test_bad_options_and_foreign_folder(tmp_path, capsys):
    args = ["synth", "--motion", "half-twist", "--scene", "scenes/tiny-test.toml"]
    assert main(args + ["--out", str(tmp_path / "o"), "--frames", "3"]) == 2
    assert "--frames '3': expected FIRST:STOP" in capsys.readouterr().err
    assert main(args + ["--out", str(tmp_path / "o"), "--spp", "0"]) == 2
    assert "--spp: must be an integer >= 1, got 0" in capsys.readouterr().err
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    assert main(args + ["--out", str(tmp_path / "mine"), "--allow-out-of-view"] + FAST) == 2
    assert "holds no mitrack synth" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["notes.txt"]


def test_noise_is_seeded_and_in_the_stated_space():
    from mitrack.data.synth import SynthSettings, encode_camera

    lin = np.full((40, 50, 3), 0.2)
    s = SynthSettings(noise=0.02, seed=1)
    a = encode_camera(lin, s, np.random.default_rng(5))
    b = encode_camera(lin, s, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert np.std(a / 255.0) == pytest.approx(0.02, rel=0.15)  # encoded space
    clean = encode_camera(lin, SynthSettings(), None)
    assert np.ptp(clean) == 0
    lin_noise = encode_camera(lin, SynthSettings(noise=0.02, noise_space="linear"),
                              np.random.default_rng(5))  # fmt: skip
    assert np.std(lin_noise / 255.0) > 0.02  # sRGB slope > 1 at 0.2 amplifies linear noise
