"""The dataset format: a folder assembled by hand (as from real footage) is read strictly."""

from pathlib import Path

import numpy as np
import pytest

from mitrack.body.model import default_body_path, load_body
from mitrack.data.dataset import Dataset
from mitrack.data.stages import StagePlan
from mitrack.io.colour import decode, encode
from mitrack.io.files import write_png
from mitrack.io.images import png_size
from mitrack.io.toml import InputError, load_toml

HAND_WRITTEN = """\
[dataset]
name = "hand-made"
fps = 50.0
frames = 2
first_frame = 10
image_pattern = "cam{camera}/{frame:04d}.png"
cameras = ["front", "side"]
image_size = [120, 90]
transfer = "BT.709"
scene = "scenes/tiny-test.toml"
body = "scenes/bodies/reference-male.toml"

[initial_pose]
pelvis_vertical = 1.05
twist = 30.0

[tracking]
variables = ["pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist",
             "l_arm_abduction", "r_arm_abduction"]

[[stage]]
name = "pelvis"
variables = ["pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist"]

[[stage]]
name = "arms"
variables = ["l_arm_abduction", "r_arm_abduction"]
passes = 1
"""

LEVEL = 0.18  # linear value of the hand-made images


def _make(root, text=HAND_WRITTEN, size=(120, 90)):
    root.mkdir(parents=True, exist_ok=True)
    (root / "dataset.toml").write_text(text)
    v = np.rint(encode(np.full((size[1], size[0], 3), LEVEL), "BT.709") * 255).astype(np.uint8)
    for cam in ("front", "side"):
        for f in (10, 11):
            write_png(root / f"cam{cam}" / f"{f:04d}.png", v)
    return root


@pytest.fixture(scope="module")
def body():
    return load_body(default_body_path())


def test_hand_made_dataset_loads(tmp_path, body):
    ds = Dataset.load(_make(tmp_path / "ds"))
    assert ds.cameras == ("front", "side") and ds.n_frames == 2
    assert list(ds.frames) == [10, 11] and ds.time(11) == pytest.approx(0.02)
    assert ds.image_path(11, "side") == tmp_path / "ds" / "camside" / "0011.png"
    assert [s.name for s in ds.stages.stages] == ["pelvis", "arms"]
    assert ds.stages.variables[-2:] == ("l_arm_abduction", "r_arm_abduction")
    q = ds.initial_q(body)
    assert q[body.variables.index["pelvis_vertical"]] == pytest.approx(1.05)
    assert q[body.variables.index["twist"]] == pytest.approx(np.radians(30))
    assert not ds.has_truth
    with pytest.raises(InputError, match="dataset has no truth"):
        ds.truth()
    assert ds.load_scene().name == "tiny-test" and ds.load_body().name == body.name


def test_target_is_decoded_linear_at_render_scale(tmp_path):
    ds = Dataset.load(_make(tmp_path / "ds"))
    full = ds.target(10, "front")
    assert full.shape == (90, 120, 3) and full.dtype == np.float32
    np.testing.assert_allclose(full, LEVEL, atol=3e-3)  # 8-bit quantisation
    small = ds.target(10, 1, scale=0.25)
    assert small.shape == (22, 30, 3)  # round(90 * 0.25), round(120 * 0.25) as Camera.scaled
    assert ds.target(11, 0, size=(60, 45)).shape == (45, 60, 3)
    raw = ds.image(10, 0)
    np.testing.assert_allclose(decode(raw, "BT.709"), full, atol=1e-6)


@pytest.mark.parametrize("edit,match", [
    (("fps = 50.0", "fps = 50.0\nfpss = 1"), r"dataset\.toml: dataset\.fpss: unknown key"),
    (("passes = 1", "passes = 1\nrepeat = 1"), r"stage\[1\]\.repeat: unknown key"),
    (("passes = 1", "passes = 2"), r"stage\[1\]\.passes: is no longer supported: every stage runs once"),
    (('"r_arm_abduction"]\npasses', '"r_arm_elbow"]\npasses'),
     r"stage\[1\]\.variables: unknown pose variable 'r_arm_elbow'"),
    (("twist = 30.0", "twists = 30.0"), r"initial_pose\.twists: unknown key"),
    (('transfer = "BT.709"', 'transfer = "gamma"'), r"dataset\.transfer: 'gamma' is not one of"),
    (('"side"]\nimage_size', '"back"]\nimage_size'),
     r"dataset\.toml: dataset\.cameras: camera 'back' is not in the scene .*tiny-test\.toml"),
    (("image_size = [120, 90]", "image_size = [160, 90]"),
     r"image_size: camera 'front': \[160, 90\] is not a scaled copy of the scene's \[120, 90\]"),
    (('"l_arm_abduction", "r_arm_abduction"]\n\n', '"l_arm_abduction"]\n\n'),
     r"tracking\.variables: must list exactly the stages' variables"),
    (('scene = "scenes/tiny-test.toml"', 'scene = "no-such-scene.toml"'),
     r"no-such-scene\.toml: file does not exist"),
    (("first_frame = 10", "first_frame = 10\nflight = [9, 11]"),
     r"dataset\.flight: expected \[first, last\] frame numbers within 10\.\.11, got \[9, 11\]"),
    (("first_frame = 10", "first_frame = 10\nflight = 10"), r"dataset\.flight: expected \[first, last\]"),
    (("first_frame = 10", "first_frame = 10\nflight = [true, true]"), r"dataset\.flight: expected \[first, last\]"),
])  # fmt: skip
def test_bad_dataset_toml_names_file_and_field(tmp_path, edit, match):
    old, new = edit
    assert old in HAND_WRITTEN
    root = _make(tmp_path / "ds", HAND_WRITTEN.replace(old, new, 1))
    with pytest.raises(InputError, match=match):
        Dataset.load(root)


def test_missing_or_wrong_size_image_is_named(tmp_path):
    root = _make(tmp_path / "ds")
    (root / "camside" / "0011.png").unlink()
    with pytest.raises(InputError, match=r"camside/0011\.png: image missing \(frame 11"):
        Dataset.load(root)
    write_png(root / "camside" / "0011.png", np.zeros((45, 60, 3), np.uint8))
    with pytest.raises(InputError, match=r"camside/0011\.png: image is 60x45, dataset\.toml says 120x90"):
        Dataset.load(root)
    (root / "camside" / "0011.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    assert png_size(root / "camside" / "0011.png") is None
    with pytest.raises(InputError, match=r"0011\.png: truncated PNG"):
        Dataset.load(root)


def test_folder_without_dataset_toml_is_not_complete(tmp_path):
    root = _make(tmp_path / "ds")
    (root / "dataset.toml").unlink()
    with pytest.raises(InputError, match=r"not a complete dataset \(an unfinished mitrack synth"):
        Dataset.load(root)


def test_save_round_trip(tmp_path):
    ds = Dataset.load(_make(tmp_path / "ds"))
    ds.save()
    again = Dataset.load(tmp_path / "ds" / "dataset.toml")
    assert again == ds


def test_stage_plan_default_groups_outward(body):
    plan = StagePlan.default(["l_arm_abduction", "r_thigh_elevation", "twist", "head_flexion"], body)
    assert [s.name for s in plan.stages] == ["pelvis", "head", "arms", "legs"]
    assert plan.stages[0].variables == ("pelvis_ap", "pelvis_lateral", "pelvis_vertical",
                                        "somersault", "tilt", "twist")  # fmt: skip
    assert plan.cumulative(1)[-1] == "head_flexion"
    assert list(plan.indices(body, 2)) == [body.variables.index["l_arm_abduction"]]


def test_flight_frames_round_trip(tmp_path):
    root = _make(tmp_path / "ds", HAND_WRITTEN.replace("first_frame = 10", "first_frame = 10\nflight = [11, 11]"))
    ds = Dataset.load(root)
    assert ds.flight == (11, 11) and ds.in_flight(11) and not ds.in_flight(10)
    ds.save()
    assert Dataset.load(root) == ds
    assert Dataset.load(_make(tmp_path / "ground")).flight is None


def test_scenes_prefix_means_the_shipped_scenes_only(tmp_path, monkeypatch):
    from mitrack.io.toml import portable_path, resolve_path, scenes_dir

    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "tiny-test.toml").write_text("[scene]\n")  # a look-alike in the cwd
    monkeypatch.chdir(tmp_path)
    assert resolve_path("scenes/tiny-test.toml") == scenes_dir() / "tiny-test.toml"
    assert resolve_path("scenes/tiny-test.toml", tmp_path / "ds" / "dataset.toml") == scenes_dir() / "tiny-test.toml"
    own_scene = tmp_path.resolve() / "scenes" / "tiny-test.toml"
    assert resolve_path("./scenes/tiny-test.toml").resolve() == own_scene  # one's own folder
    assert resolve_path(resolve_path("./scenes/tiny-test.toml")).resolve() == own_scene  # read twice
    assert resolve_path("studio.toml", "scenes/ds/dataset.toml").resolve() == own_scene.parent / "ds" / "studio.toml"
    assert resolve_path("studio.toml", tmp_path / "ds" / "dataset.toml") == tmp_path / "ds" / "studio.toml"
    assert resolve_path("studio.toml") == Path("studio.toml")  # command line: the working directory
    # a dataset that keeps its scene in its own scenes/ folder writes ./scenes/..., not scenes/...
    own = tmp_path / "ds" / "scenes" / "studio.toml"
    assert portable_path(own, tmp_path / "ds") == "./scenes/studio.toml"
    assert portable_path(scenes_dir() / "tiny-test.toml", tmp_path / "ds") == "scenes/tiny-test.toml"
    with pytest.raises(InputError, match=r"no-such\.toml: file does not exist \(scenes/\.\.\. names the files"):
        load_toml(resolve_path("scenes/no-such.toml"))


def test_damaged_png_data_is_found_before_tracking(tmp_path):
    import struct
    import zlib

    root = _make(tmp_path / "ds")
    p = root / "camfront" / "0010.png"
    data = bytearray(p.read_bytes())
    pos = data.index(b"IDAT") - 4
    length = struct.unpack(">I", data[pos : pos + 4])[0]
    data[pos + 8 + length - 6] ^= 0xFF  # inside the deflate stream, CRC made right again
    data[pos + 8 + length : pos + 12 + length] = struct.pack(">I", zlib.crc32(bytes(data[pos + 4 : pos + 8 + length])))
    p.write_bytes(bytes(data))
    assert png_size(p) is None
    with pytest.raises(InputError, match=r"camfront/0010\.png: damaged PNG image data"):
        Dataset.load(root)
    assert Dataset.load(root, check_images=False).n_frames == 2
