"""``mitrack import``: tiny videos and image folders from two calibrated cameras -> a dataset.

The cameras are the tiny test scene's two 120x90 views with lens distortion added; the
footage is 3 frames of MJPG/mp4v video or PNG folders. Bad input follows
tests/test_bad_input.py: one line naming the option or file, exit code 2, nothing written.
"""

from __future__ import annotations

import hashlib
import re
import shutil
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from mitrack.calibration.files import write_calib
from mitrack.calibration.undistort import pinhole_camera
from mitrack.cli import main
from mitrack.data.dataset import Dataset
from mitrack.io.colour import decode
from mitrack.io.files import write_png
from mitrack.io.toml import scenes_dir
from mitrack.render.scene_file import load_scene

SIZE = (120, 90)
POSE = "frame,time_s,pelvis_vertical_m,twist_deg\n0,0,1.05,10\n"
ROOM = """\
[scene]
name = "lab"

[environment]
ambient = 0.05

[environment.floor]
height = 0.0
size = [10.0, 10.0]
colour = [0.25, 0.25, 0.25]

[[lamp]]
name = "left"
position = [0.0, 4.0, 3.0]
target = [0.0, 0.0, 1.0]
power_w = 1000.0
"""


def _frame(k: int, cam: int) -> np.ndarray:
    """Frame ``k`` of camera ``cam``: a grey level per frame with a bright block (BGR)."""
    img = np.full((SIZE[1], SIZE[0], 3), 40 + 50 * k, np.uint8)
    img[30:60, 20 + 30 * cam : 50 + 30 * cam] = (30, 200, 240)
    return img


def _video(path: Path, cam: int, n: int = 3, fourcc: str = "MJPG", size=SIZE) -> None:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, size)
    for k in range(n):
        vw.write(cv2.resize(_frame(k, cam), size))
    vw.release()


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """Calib.toml (the tiny scene's cameras, distorted), two videos, a pose, a room."""
    root = tmp_path_factory.mktemp("import")
    spec = load_scene(scenes_dir() / "tiny-test.toml")
    cams = [replace(c, distortions=np.array([-0.12, 0.02, 0.001, 0.0])) for c in spec.cameras]
    write_calib(cams, root / "Calib.toml")
    _video(root / "front.avi", 0)
    _video(root / "side.mp4", 1, fourcc="mp4v")
    (root / "pose.csv").write_text(POSE)
    (root / "room.toml").write_text(ROOM)
    (root / "not-a-video.mp4").write_text("this is not a video\n")
    _video(root / "small.avi", 0, size=(60, 48))
    return root


@pytest.fixture
def w(template, tmp_path):
    out = tmp_path / "w"
    shutil.copytree(template, out)
    return out


def _argv(w: Path, *extra) -> list[str]:
    return ["import", "--calib", f"{w}/Calib.toml", "--video", f"front={w}/front.avi", "--video",
            f"side={w}/side.mp4", "--out", f"{w}/ds", "--initial-pose", f"{w}/pose.csv", "--no-progress",
            *extra]  # fmt: skip


def test_videos_become_a_dataset_the_tracker_loads(w, capsys):
    assert main(_argv(w, "--transfer", "BT.709", "--room", f"{w}/room.toml", "--frames", "1:3")) == 0
    assert "2 cameras x 2 frames at 25 Hz" in capsys.readouterr().out
    ds = Dataset.load(w / "ds")
    assert ds.cameras == ("front", "side") and ds.n_frames == 2 and ds.first_frame == 1 and ds.fps == 25.0
    assert ds.transfer == "BT.709" and ds.image_sizes == (SIZE, SIZE)
    assert ds.initial_pose["pelvis_vertical"] == pytest.approx(1.05) and ds.initial_pose["twist"] == pytest.approx(10)
    spec = ds.load_scene()
    calib = {c.name: c for c in __import__("mitrack.calibration.files", fromlist=["x"]).read_cameras(w / "Calib.toml")}
    for cam in spec.cameras:
        np.testing.assert_allclose(cam.matrix, pinhole_camera(calib[cam.name]).matrix)
        assert not np.any(cam.distortions) and cam.render_problem() is None
    assert [lamp.name for lamp in spec.lamps] == ["left"] and spec.ambient == 0.05  # the room's lighting
    # the images are the undistorted video frames, RGB: the centre (no distortion to speak of) keeps its colour
    img = ds.image(1, "front")
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    assert abs(int(img[45, 35, 0]) - 240) < 12 and abs(int(img[45, 35, 2]) - 30) < 12  # BGR (30, 200, 240) -> RGB
    assert abs(int(img[10, 100, 1]) - 90) < 8  # frame 1's grey
    lin = ds.target(1, "front")
    assert lin[10, 100, 1] == pytest.approx(decode(np.uint8(90), "BT.709"), abs=0.03)
    assert (w / "ds" / "footage.toml").is_file()


def test_config_file_with_command_line_over_it(w):
    (w / "IMPORT.toml").write_text('calib = "Calib.toml"\nout = "elsewhere"\nframes = "0:2"\nfields = "none"\n'
                                   'initial_pose = "pose.csv"\n[video]\nfront = "front.avi"\nside = "small.avi"\n'
                                   "[offset]\nside = 1\n")  # fmt: skip
    rc = main(["import", "--config", f"{w}/IMPORT.toml", "--video", f"side={w}/side.mp4", "--out", f"{w}/ds",
               "--no-progress"])  # fmt: skip
    assert rc == 0 and not (w / "elsewhere").exists()
    ds = Dataset.load(w / "ds")
    assert ds.n_frames == 2 and ds.first_frame == 0
    # side's frame t + 1 is common frame t: dataset frame 0 of side shows its video frame 1
    assert abs(int(ds.image(0, "side")[10, 5, 1]) - 90) < 8 and abs(int(ds.image(0, "front")[10, 100, 1]) - 40) < 8


def _interlaced(k: int) -> np.ndarray:
    """Even rows: a bright square at A (columns 10..29); odd rows: one at B (columns 70..89); RGB."""
    img = np.full((SIZE[1], SIZE[0], 3), 20 + k, np.uint8)
    img[20:70:2, 10:30] = 250
    img[21:71:2, 70:90] = 250
    return img


@pytest.mark.parametrize("order,first,second", [("top", "A", "B"), ("bottom", "B", "A")])
@pytest.mark.parametrize("kind", ["images", "video"])
def test_interlaced_footage_gives_two_fields_per_frame(w, kind, order, first, second):
    """Each field of an interlaced frame (PNG folders, or a lossless FFV1 video) is its own
    dataset frame at its own time, in the field order given."""
    from mitrack.calibration.files import read_cameras

    write_calib([replace(c, distortions=np.zeros(4)) for c in read_cameras(w / "Calib.toml")], w / "Calib.toml")
    for cam in ("front", "side"):
        for k in range(2):
            write_png(w / cam / f"frame_{k:03d}.png", _interlaced(k))
    footage = ["--images", f"front={w}/front", "--images", f"side={w}/side/frame_%03d.png", "--fps", "25"]
    if kind == "video":
        for cam in ("front", "side"):
            vw = cv2.VideoWriter(str(w / f"{cam}.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 25.0, SIZE)
            for k in range(2):
                vw.write(_interlaced(k)[..., ::-1])
            vw.release()
        footage = ["--video", f"front={w}/front.avi", "--video", f"side={w}/side.avi"]
    rc = main(["import", "--calib", f"{w}/Calib.toml", *footage, "--fields", order, "--out", f"{w}/ds",
               "--initial-pose", f"{w}/pose.csv", "--no-progress"])  # fmt: skip
    assert rc == 0
    ds = Dataset.load(w / "ds")
    assert ds.fps == 50.0 and ds.n_frames == 4 and ds.first_frame == 0
    assert ds.time(1) == pytest.approx(0.5 / 25) and ds.time(2) == pytest.approx(1 / 25)
    for number, pose in ((0, first), (1, second), (2, first), (3, second)):
        for cam in ds.cameras:
            img = ds.image(number, cam).astype(float)
            a, b = img[24:66, 10:30].mean(), img[24:66, 70:90].mean()
            assert (a > 240 and b < 30) if pose == "A" else (b > 240 and a < 30), (order, number, cam, a, b)


def _landmark_file(w: Path) -> Path:
    """Landmarks of frames 0..2 (the shipped body's points at one pose), CSV."""
    from mitrack.body.model import default_body_path, load_body
    from mitrack.body.points import POINT_NAMES, body_points
    from mitrack.io.landmarks import Landmarks, write_landmarks_csv

    body = load_body(default_body_path())
    q = body.variables.pack({"pelvis_vertical": 1.1, "twist": 20.0, "l_arm_abduction": 60.0}, display=True)
    x = body_points(body, np.stack([q] * 3))
    write_landmarks_csv(Landmarks(POINT_NAMES, np.arange(3), np.arange(3) / 25, x, 25.0, "test"), w / "lm.csv")
    return w / "lm.csv"


def _check_landmark_pose(ds):
    assert ds.body == "body.toml" and ds.load_body().name == "imported"
    twin = ds.load_shading_body()  # the smooth twin, scaled alike: the shading of mitrack colours
    assert ds.shading_body == "body-smooth.toml" and twin.lofts and not twin.ellipsoids
    assert np.array_equal([s.origin for s in twin.segments], [s.origin for s in ds.load_body().segments])
    assert ds.initial_pose["pelvis_vertical"] == pytest.approx(1.1, abs=0.01)
    assert ds.initial_pose["twist"] == pytest.approx(20.0, abs=1.0)


@pytest.mark.slow  # the first frame's inverse kinematics tries 16 starts
def test_landmarks_give_the_body_and_the_initial_pose_of_fields(w):
    """Interlaced: field numbers are not the landmarks' frame numbers, so the pose is solved
    at import and written as [initial_pose] (one inverse-kinematics solve)."""
    argv = [a for a in _argv(w) if a not in ("--initial-pose", f"{w}/pose.csv")]
    assert main(argv + ["--landmarks", str(_landmark_file(w)), "--fields", "top", "--frames", "1:3"]) == 0
    ds = Dataset.load(w / "ds")
    assert ds.initial_pose_from is None and ds.landmarks is None and ds.first_frame == 2
    _check_landmark_pose(ds)


@pytest.mark.slow
def test_landmarks_numbered_like_the_frames_are_the_datasets(w):
    """Progressive footage keeps the frame numbers: the dataset names the copied landmark
    file for its initial pose and the tracker's start estimates (IK solved on each load)."""
    argv = [a for a in _argv(w) if a not in ("--initial-pose", f"{w}/pose.csv")]
    assert main(argv + ["--landmarks", str(_landmark_file(w))]) == 0
    ds = Dataset.load(w / "ds")
    assert ds.initial_pose_from[0] == "landmarks.csv" and ds.load_landmarks().frames.tolist() == [0, 1, 2]
    _check_landmark_pose(ds)


def _hashes(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


def _replace(argv, old, new):
    return [a.replace(old, new) for a in argv]


CASES = [
    ("video-does-not-open", lambda a, w: _replace(a, "side.mp4", "not-a-video.mp4"),
     r"--video side=.*not-a-video\.mp4: cannot open the video"),
    ("video-missing", lambda a, w: _replace(a, "side.mp4", "no-such.mp4"),
     r"--video side=.*no-such\.mp4: file does not exist"),
    ("camera-not-in-calibration", lambda a, w: _replace(a, "side=", "back="),
     r"--video back=.*: no camera 'back' in .*Calib\.toml \(its cameras: front, side\)"),
    ("size-differs", lambda a, w: _replace(a, "front.avi", "small.avi"),
     r"--video front=.*small\.avi: frames are 60x48, camera 'front' of .*Calib\.toml is 120x90"),
    ("no-common-frame", lambda a, w: a + ["--offset", "side=3"], r"--offset: the offsets leave no common frame"),
    ("frames-outside", lambda a, w: a + ["--offset", "side=1", "--frames", "0:3"],
     r"--frames 0:3: outside the frames every camera has \(0:2\)"),
    ("offset-unknown-camera", lambda a, w: a + ["--offset", "top=1"], r"--offset top: no --video or --images"),
    ("offset-text", lambda a, w: a + ["--offset", "side=one"], r"--offset side: expected an integer, got 'one'"),
    ("fields-bad", lambda a, w: a + ["--fields", "odd"], r"--fields: 'odd' is not one of none, top, bottom"),
    ("fields-with-step", lambda a, w: a + ["--fields", "top", "--frames", "0:3:2"], r"STEP must be 1 with --fields"),
    ("no-pose", lambda a, w: [x for x in a if x not in ("--initial-pose", f"{w}/pose.csv")],
     r"--landmarks/--initial-pose: the first frame's pose is needed"),
    ("room-unknown-key", lambda a, w: (w.joinpath("room.toml").write_text(ROOM + "\n[extra]\nx = 1\n"),
                                       a + ["--room", f"{w}/room.toml"])[1],
     r"--room .*room\.toml: as a scene: extra: unknown key"),
    ("config-unknown-key", lambda a, w: (w.joinpath("i.toml").write_text("calibration = 'x'\n"),
                                         a + ["--config", f"{w}/i.toml"])[1], r"i\.toml: calibration: unknown key"),
    ("out-not-empty", lambda a, w: (w.joinpath("ds").mkdir(), w.joinpath("ds", "x").write_text(""), a)[2],
     r"--out .*ds: exists and is not an empty folder"),
    ("images-none", lambda a, w: a + ["--images", f"top={w}/nothing/*.png"], r"--images top=.*: no image files"),
    ("plate-size", lambda a, w: a + ["--plate", f"front={w}/small.avi"],
     r"--plate front=.*small\.avi: is 60x48, the camera's footage is 120x90"),
    ("plate-missing", lambda a, w: a + ["--plate", f"front={w}/no-plate.png"],
     r"--plate front=.*no-plate\.png: no image files"),
    ("plate-unknown-camera", lambda a, w: a + ["--plate", f"top={w}/front.avi"],
     r"--plate top: no --video or --images"),
]  # fmt: skip


@pytest.mark.parametrize("case_id,change,match", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2(w, capfd, case_id, change, match):
    argv = change(_argv(w), w)
    before = _hashes(w)
    capfd.readouterr()
    rc = main(argv)
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, (rc, err)
    assert "Traceback" not in err and lines[0].startswith("mitrack import: error: "), err
    assert re.search(match, lines[0]), lines[0]
    assert _hashes(w) == before, "an input changed or an output appeared"


@pytest.mark.slow
def test_an_imported_dataset_tracks(w, tmp_path, mi):
    """One field of an imported dataset through ``mitrack track`` (the tiny tracking config)."""
    assert main(_argv(w, "--frames", "0:1")) == 0
    config = Path(__file__).parent / "data" / "tiny-track.toml"
    assert main(["track", f"{w}/ds", "--out", f"{tmp_path}/run", "--config", str(config), "--no-progress"]) == 0
    assert len((tmp_path / "run" / "track.csv").read_text().splitlines()) == 2


def test_an_interrupted_import_is_redone(w, monkeypatch):
    import mitrack.data.import_footage as imp

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(imp, "_provenance", broken)
    assert main(_argv(w)) == 130 and not (w / "ds" / "dataset.toml").exists()
    monkeypatch.undo()
    assert main(_argv(w)) == 0 and Dataset.load(w / "ds").n_frames == 3
    assert not (w / "ds" / imp.UNFINISHED).exists()


def test_portrait_video_keeps_its_orientation(w):
    """A 48x96 (portrait) camera and video: sizes are (width, height) throughout."""
    from mitrack.calibration.camera import Camera

    cam = Camera.look_at("tall", (48, 96), 80.0, (4.0, 0.0, 1.0), (0.0, 0.0, 1.0))
    write_calib([replace(cam, distortions=np.array([-0.05, 0.0, 0.0, 0.0]))], w / "Portrait.toml")
    _video(w / "tall.avi", 0, size=(48, 96))
    rc = main(["import", "--calib", f"{w}/Portrait.toml", "--video", f"tall={w}/tall.avi", "--out", f"{w}/ds",
               "--initial-pose", f"{w}/pose.csv", "--no-progress"])  # fmt: skip
    assert rc == 0
    ds = Dataset.load(w / "ds")
    assert ds.image_sizes == ((48, 96),) and ds.image(0, "tall").shape == (96, 48, 3)
    assert ds.load_scene().cameras[0].size == (48, 96)


def test_dlt_coefficients_take_each_cameras_size_from_its_footage(w):
    from mitrack.calibration.files import write_cameras

    write_cameras(load_scene(scenes_dir() / "tiny-test.toml").cameras, w / "cams.dlt")
    assert main(_replace(_argv(w), f"{w}/Calib.toml", f"{w}/cams.dlt")) == 0
    spec = Dataset.load(w / "ds").load_scene()
    for cam, ref in zip(spec.cameras, load_scene(scenes_dir() / "tiny-test.toml").cameras, strict=True):
        X = np.array([[0.0, 0.3, 1.0], [0.2, -0.4, 1.6], [-0.3, 0.1, 0.4]])
        np.testing.assert_allclose(cam.project(X), ref.project(X), atol=0.05)  # the same view, to 0.05 px


def test_plates_from_an_image_or_the_median_of_the_frames(w, capsys):
    """``--plate CAM=IMAGE`` is undistorted like the frames; ``--plate-median`` takes the
    per-pixel median of the imported frames; both are in dataset.toml and footage.toml."""
    from mitrack.io.toml import load_toml

    plate = np.full((SIZE[1], SIZE[0], 3), 77, np.uint8)
    plate[:, :10] = (200, 10, 10)  # RGB: a red strip at the left edge
    write_png(w / "front-plate.png", plate)
    assert main(_argv(w, "--plate", f"front={w}/front-plate.png", "--plate-median")) == 0
    assert "no background plate" not in capsys.readouterr().out
    ds = Dataset.load(w / "ds")
    assert ds.plates == {"front": "plates/camfront.png", "side": "plates/camside.png"}
    from mitrack.calibration.files import read_cameras
    from mitrack.calibration.undistort import Undistorter
    from mitrack.io.files import read_image

    front = read_image(w / "ds" / ds.plates["front"])
    cam = [c for c in read_cameras(w / "Calib.toml") if c.name == "front"][0]
    np.testing.assert_array_equal(front, Undistorter.for_camera(cam).apply(plate))  # undistorted like the frames
    assert abs(int(front[45, 60, 0]) - 77) <= 1 and (front[:, :12, 0] > 150).any()
    side = ds.plate("side", SIZE)  # frames of grey 40, 90, 140 (sRGB): the median is 90
    assert side[10, 100, 1] == pytest.approx(decode(np.uint8(90), "sRGB"), abs=0.02)
    assert ds.plate("side", (60, 45)).shape == (45, 60, 3)
    cams = {c["name"]: c for c in load_toml(w / "ds" / "footage.toml")["camera"]}
    assert cams["front"]["plate"].endswith("front-plate.png") and cams["side"]["plate"].startswith("median")


def test_without_plates_the_import_says_so(w, capsys):
    assert main(_argv(w)) == 0
    assert "no background plate for front, side" in capsys.readouterr().out
    assert Dataset.load(w / "ds").plates == {}


@pytest.mark.parametrize("order", ["top", "bottom"])
def test_interlaced_footage_gets_a_plate_per_field(w, order):
    """Each field's plate is line-doubled from that field's rows, as the field is."""
    from mitrack.calibration.files import read_cameras
    from mitrack.calibration.undistort import Undistorter
    from mitrack.data.footage import field_parities, line_double
    from mitrack.io.files import read_image

    plate = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
    plate[0::2], plate[1::2] = 60, 180  # the two fields' rows differ
    write_png(w / "front-plate.png", plate)
    assert main(_argv(w, "--plate", f"front={w}/front-plate.png", "--fields", order, "--frames", "0:1")) == 0
    ds = Dataset.load(w / "ds")
    assert ds.plates == {"front": ["plates/camfront-field0.png", "plates/camfront-field1.png"]}
    und = Undistorter.for_camera([c for c in read_cameras(w / "Calib.toml") if c.name == "front"][0])
    for k, parity in enumerate(field_parities(order)):
        stored = read_image(w / "ds" / ds.plates["front"][k])
        np.testing.assert_array_equal(stored, und.apply(line_double(plate, parity)))
        want = decode(np.uint8(60 if parity == 0 else 180), "sRGB")
        assert ds.plate("front", SIZE, frame=k)[45, 60, 0] == pytest.approx(want, abs=0.01)  # frame 2t + k: field k
