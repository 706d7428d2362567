"""The lab-shaped footage of ``tools/lab_case.py`` at a tenth of its size, through ``mitrack import``.

Checks what the footage must be for the case to mean something: portrait videos that
OpenCV reads at the calibrated size, lens distortion that the import removes (a landmark's
projection through the distorted calibration lands where the undistorted dataset camera
puts it), plates of the empty room, gains that differ between cameras, and interlaced
videos whose two fields come back as their own times in both orders.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mitrack.cli import main


@pytest.fixture(scope="module")
def lab(tmp_path_factory, mi, load_tool):
    tool = load_tool("lab_case")
    work = tmp_path_factory.mktemp("lab")
    info = tool.build(work, 2, 4, 0.1, interlaced=True)
    return tool, work, info


def _import(tool, work, out, fields="none", suffix=""):
    argv = ["import", "--calib", f"{work}/Calib.toml", "--room", f"{work}/room.toml", "--landmarks",
            f"{work}/landmarks.trc", "--out", str(out), "--fields", fields, "--no-progress"]  # fmt: skip
    for cam in tool.CAMERAS:
        plate = "-empty.mp4" if fields == "none" else "-empty.avi"  # the plates in the footage's own codec
        argv += ["--video", f"{cam}={work}/{cam}{suffix}", "--plate", f"{cam}={work}/{cam}{plate}"]
    if fields != "none":
        argv += ["--frames", "0:1"]
    assert main(argv) == 0
    from mitrack.data.dataset import Dataset

    return Dataset.load(out)


def test_the_footage_is_portrait_lossy_video_with_gains_and_plates(lab):
    tool, work, info = lab
    assert info["size"] == [108, 192] and info["fps"] == 60.0
    for cam in tool.CAMERAS:
        cap = cv2.VideoCapture(str(work / f"{cam}.mp4"))
        ok, frame = cap.read()
        assert ok and frame.shape == (192, 108, 3) and cap.get(cv2.CAP_PROP_FPS) == pytest.approx(60.0)
    g = tool.gains()
    assert np.exp(np.log(g).mean(0)) == pytest.approx(np.ones(3))  # scaled to a geometric mean of 1
    assert 1.15 < (g.max(0) / g.min(0)).max() < 1.22  # per channel, the brightest camera 21 % over the dimmest


def test_the_plates_floor_gives_the_cameras_gains(lab):
    """The gains of ``mitrack colours`` (``--gains floor``) from the empty room's mp4v plates
    through the distorted calibration: within 2.5 % of the footage's at a tenth of its size
    and 4 spp (the full-size case: ``results.md``, *The lab-shaped case*)."""
    from mitrack.calibration.files import read_cameras
    from mitrack.data.footage import open_video, read_frames
    from mitrack.io.colour import decode
    from mitrack.render.scene import load_scene
    from mitrack.score.floorgains import floor_gains

    tool, work, _ = lab
    cams = read_cameras(work / "Calib.toml")
    plates = [decode(next(read_frames(open_video(cam, work / f"{cam}-empty.mp4"), [0]))[1] / 255.0, "sRGB")
              for cam in tool.CAMERAS]  # fmt: skip
    room = load_scene(tool._with_cameras(work / "room.toml", cams, work / "room-distorted.toml"))
    floor = next(s for s in room.surfaces if s.name == "floor")
    fit = floor_gains(plates, cams, floor)
    assert fit.cells.min() >= 50
    np.testing.assert_allclose(fit.gains, tool.gains(), rtol=0.025)


@pytest.mark.slow  # the landmarks' inverse kinematics at import and again at load
def test_the_import_undoes_the_distortion_and_finds_the_plates(lab, tmp_path):
    from mitrack.calibration.files import read_cameras
    from mitrack.io.landmarks import read_trc

    tool, work, _ = lab
    ds = _import(tool, work, tmp_path / "ds", suffix=".mp4")
    assert sorted(ds.plates) == sorted(tool.CAMERAS)
    calib = {c.name: c for c in read_cameras(work / "Calib.toml")}
    points = read_trc(work / "truth-points.trc").xyz[0]
    for cam in ds.load_scene().cameras:
        assert np.any(calib[cam.name].distortions) and not np.any(cam.distortions)
        # through the distorted camera and through the dataset's: the same rays, other pixels
        distorted, pinhole = calib[cam.name].project(points), cam.project(points)
        undone = cv2.undistortPoints(distorted[:, None], np.asarray(calib[cam.name].matrix, float),
                                     np.asarray(calib[cam.name].distortions, float),
                                     P=np.asarray(cam.matrix, float))[:, 0]  # fmt: skip
        np.testing.assert_allclose(undone, pinhole, atol=1e-3)
        assert np.abs(distorted - pinhole).max() > 0.5  # the distortion is there to undo


@pytest.mark.parametrize("order", ["top", "bottom"])
def test_interlaced_fields_come_back_at_their_own_times(lab, tmp_path, order):
    """Field 0 of the dataset is the earlier field in both orders: its rows in the woven frame
    are the top rows for ``top`` and the bottom rows for ``bottom``."""
    tool, work, _ = lab
    ds = _import(tool, work, tmp_path / "ds", fields=order, suffix=f"-{order}.avi")
    assert ds.n_frames == 2 and ds.fps == pytest.approx(50.0)
    cap = cv2.VideoCapture(str(work / f"cam01-{order}.avi"))
    ok, woven = cap.read()
    assert ok
    p0 = 0 if order == "top" else 1
    from mitrack.calibration.files import read_cameras
    from mitrack.calibration.undistort import Undistorter

    und = Undistorter.for_camera([c for c in read_cameras(work / "Calib.toml") if c.name == "cam01"][0])
    first, second = ds.image(0, "cam01").astype(float), ds.image(1, "cam01").astype(float)
    from mitrack.data.footage import line_double

    rgb = woven[..., ::-1]
    own = [und.apply(line_double(rgb, p)).astype(float) for p in (p0, 1 - p0)]
    assert np.abs(first - own[0]).mean() < np.abs(first - own[1]).mean()
    assert np.abs(second - own[1]).mean() < np.abs(second - own[0]).mean()
    assert np.abs(first - second).mean() > 0.2  # the two fields show different poses
