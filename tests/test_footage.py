"""Footage in: undistortion maps, interlaced fields, the common timeline, calibration variants."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mitrack.calibration.camera import Camera
from mitrack.calibration.files import read_cameras
from mitrack.calibration.undistort import Undistorter, pinhole_camera
from mitrack.data.footage import (
    Source,
    common_range,
    image_files,
    line_double,
    parse_frames,
    select_frames,
    split_fields,
)
from mitrack.io.errors import InputError

DISTORTIONS = {"barrel": [-0.28, 0.09, 0.0012, -0.0008, -0.012], "pincushion": [0.12, 0.02, -0.001, 0.0005]}


def _camera(dist, size=(320, 240)) -> Camera:
    cam = Camera.look_at("cam", size, 280.0, (4.0, 0.3, 1.4), (0.0, 0.0, 1.0))
    K = np.array(cam.matrix)
    K[1, 1] *= 1.01  # slightly non-square pixels, as calibrations give
    K[0, 2] += 3.0
    return replace(cam, matrix=K, distortions=np.array(dist, float))


def _grid() -> np.ndarray:
    """World points of a grid on the plane x = 0 (metres), spread over the whole view."""
    return np.array([[0.0, y, z] for y in np.linspace(-2.2, 2.2, 15) for z in np.linspace(-0.5, 2.5, 11)])


@pytest.mark.parametrize("kind", sorted(DISTORTIONS))
def test_undistorted_camera_keeps_every_pixel_with_square_pixels(kind):
    cam = _camera(DISTORTIONS[kind])
    new = pinhole_camera(cam)
    K = np.asarray(new.matrix)
    assert new.render_problem() is None and K[0, 0] == K[1, 1] and K[0, 1] == 0
    assert new.size == cam.size and np.allclose(new.rotation, cam.rotation) and not np.any(new.distortions)
    und = Undistorter.for_camera(cam)
    w, h = cam.size
    # every source pixel is sampled somewhere: the maps reach all four edges of the source image
    inside = (und.map_x >= -0.5) & (und.map_x <= w - 0.5) & (und.map_y >= -0.5) & (und.map_y <= h - 0.5)
    src = np.c_[und.map_x[inside], und.map_y[inside]]
    assert src[:, 0].min() < 1.0 and src[:, 0].max() > w - 2.0
    assert src[:, 1].min() < 1.0 and src[:, 1].max() > h - 2.0
    assert abs(src[:, 0].max() - (w - 0.5)) < 1.0 or abs(src[:, 1].max() - (h - 0.5)) < 1.0  # the box just fits


@pytest.mark.parametrize("kind", sorted(DISTORTIONS))
def test_maps_send_pinhole_pixels_to_the_distorted_projection(kind):
    cam = _camera(DISTORTIONS[kind])
    und = Undistorter.for_camera(cam)
    X = _grid()
    distorted, pinhole = cam.project(X), und.camera.project(X, distort=False)
    w, h = cam.size
    seen = (distorted > 1).all(1) & (distorted[:, 0] < w - 2) & (distorted[:, 1] < h - 2)
    assert seen.sum() > 60
    err = np.abs(und.source_pixels(pinhole[seen]) - distorted[seen]).max()
    assert err < 0.01, err


def _blobs(size, centres, sigma=1.6) -> np.ndarray:
    w, h = size
    v, u = np.mgrid[0:h, 0:w].astype(float)
    img = np.zeros((h, w))
    for cu, cv in centres:
        img += np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * sigma**2))
    return img


def test_distorted_grid_image_is_undistorted_to_the_pinhole_projection():
    """A grid drawn as dots at its distorted projection, undistorted through the maps: each
    dot's centroid lies within 0.1 px of the pinhole camera's projection of its point."""
    cam = _camera(DISTORTIONS["barrel"])
    und = Undistorter.for_camera(cam)
    X = _grid()[::2]
    distorted, pinhole = cam.project(X), und.camera.project(X, distort=False)
    w, h = cam.size
    keep = (pinhole > 8).all(1) & (pinhole[:, 0] < w - 9) & (pinhole[:, 1] < h - 9)
    keep &= (distorted > 8).all(1) & (distorted[:, 0] < w - 9) & (distorted[:, 1] < h - 9)
    assert keep.sum() > 25
    image = (_blobs(cam.size, distorted[keep]) * 60000).astype(np.uint16)
    out = und.apply(np.dstack([image] * 3))[..., 0].astype(float)
    errors = []
    for pu, pv in pinhole[keep]:
        u0, v0 = int(round(pu)), int(round(pv))
        win = out[v0 - 6 : v0 + 7, u0 - 6 : u0 + 7]
        vv, uu = np.mgrid[v0 - 6 : v0 + 7, u0 - 6 : u0 + 7]
        errors.append(np.hypot((win * uu).sum() / win.sum() - pu, (win * vv).sum() / win.sum() - pv))
    assert max(errors) < 0.1, max(errors)


def test_camera_without_distortion_is_not_resampled():
    cam = Camera.look_at("c", (64, 48), 60.0, (3, 0, 1), (0, 0, 1))
    und = Undistorter.for_camera(cam)
    assert und.camera is cam and und.map_x is None
    img = np.arange(64 * 48 * 3, dtype=np.uint16).reshape(48, 64, 3)
    assert und.apply(img) is img


# ---------------------------------------------------------------------------- fields
def interlaced_frame(h=40, w=30) -> np.ndarray:
    """Even rows show a bright square at A (columns 4..9), odd rows one at B (columns 18..23)."""
    frame = np.zeros((h, w, 3), np.uint8)
    frame[10:30:2, 4:10] = 250  # pose A, top field
    frame[11:31:2, 18:24] = 250  # pose B, bottom field
    return frame


@pytest.mark.parametrize("order,first,second", [("top", "A", "B"), ("bottom", "B", "A")])
def test_each_field_is_its_own_pose_in_the_right_order(order, first, second):
    frame = interlaced_frame()
    fields = split_fields(frame, order)
    for field, pose in zip(fields, (first, second), strict=True):
        assert field.shape == frame.shape and field.dtype == frame.dtype
        a, b = field[12:28, 4:10].mean(), field[12:28, 18:24].mean()
        assert (a > 200 and b < 10) if pose == "A" else (b > 200 and a < 10), (order, pose, a, b)


def test_line_doubling_keeps_each_field_row_at_its_frame_row():
    rng = np.random.default_rng(3)
    frame = rng.integers(0, 255, (9, 5, 3)).astype(np.uint8)
    top, bottom = line_double(frame, 0), line_double(frame, 1)
    assert np.array_equal(top[0::2], frame[0::2]) and np.array_equal(bottom[1::2], frame[1::2])
    # between two field rows: their mean (frame row 3 of the top field lies between rows 2 and 4)
    assert np.array_equal(top[3], np.rint((frame[2].astype(float) + frame[4]) / 2).astype(np.uint8))
    assert np.array_equal(bottom[0], frame[1]) and np.array_equal(top[8], frame[8])


# ---------------------------------------------------------------------------- timeline
def _source(cam, n):
    return Source(cam, f"--video {cam}=x", None, (), n, 25.0, (8, 6))


def test_common_frames_follow_the_offsets():
    sources = [_source("a", 10), _source("b", 12)]
    assert common_range(sources, {}) == (0, 10)
    assert common_range(sources, {"b": 3}) == (0, 9)  # b's frame t + 3 is common frame t
    assert common_range(sources, {"a": -2}) == (2, 12)  # a's frame 0 is common frame 2
    assert select_frames(parse_frames("2:8:3"), 0, 10) == [2, 5]
    assert select_frames(parse_frames(None), 0, 4) == [0, 1, 2, 3]
    with pytest.raises(InputError, match=r"--offset: the offsets leave no common frame \(common frames per "
                                         r"camera: a 0\.\.9, b -12\.\.-1\)"):  # fmt: skip
        common_range(sources, {"b": 12})
    with pytest.raises(InputError, match=r"--frames 5:20: outside the frames every camera has \(0:10\)"):
        select_frames(parse_frames("5:20"), 0, 10)
    with pytest.raises(InputError, match=r"--frames 'a:b'"):
        parse_frames("a:b")


def test_image_sequences_in_natural_and_numeric_order(tmp_path):
    for k in (9, 10, 11):
        (tmp_path / f"img{k}.png").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("")
    assert [f.name for f in image_files(str(tmp_path))] == ["img9.png", "img10.png", "img11.png"]
    assert [f.name for f in image_files(str(tmp_path / "img%d.png"))] == ["img9.png", "img10.png", "img11.png"]
    assert [f.name for f in image_files(str(tmp_path / "img1*.png"))] == ["img10.png", "img11.png"]
    (tmp_path / "img10.png").unlink()
    with pytest.raises(InputError, match=r"image number 10 is missing"):
        image_files(str(tmp_path / "img%d.png"))


# ---------------------------------------------------------------------------- calibration variants
POSE2SIM_CHECKERBOARD = """\
[cam_01]
name = "cam_01"
size = [ 1088.0, 1920.0]
matrix = [ [ 1681.2, 0.0, 532.9], [ 0.0, 1681.0, 948.1], [ 0.0, 0.0, 1.0]]
distortions = [ -0.00072, 0.00218, 9.5e-06, 1.07e-05]
rotation = [ [1.70179346], [1.04839803], [-0.40602443]]
translation = [ [0.31962238], [0.93995713], [2.97508412]]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""


def test_pose2sim_checkerboard_and_qualisys_variants_read(tmp_path):
    board = tmp_path / "Calib_board.toml"
    board.write_text(POSE2SIM_CHECKERBOARD)
    qualisys = tmp_path / "Calib_qualisys.toml"
    qualisys.write_text(POSE2SIM_CHECKERBOARD.replace("[ [1.70179346], [1.04839803], [-0.40602443]]",
                                                      "[ 1.70179346, 1.04839803, -0.40602443]")
                        .replace("[ [0.31962238], [0.93995713], [2.97508412]]",
                                 "[ 0.31962238, 0.93995713, 2.97508412]"))  # fmt: skip
    (a,), (b,) = read_cameras(board), read_cameras(qualisys)
    assert a.size == (1088, 1920) and a.name == "cam_01"  # portrait
    assert np.allclose(a.rotation, b.rotation) and np.allclose(a.translation, [0.31962238, 0.93995713, 2.97508412])
    assert np.allclose(a.distortions, [-0.00072, 0.00218, 9.5e-06, 1.07e-05])


def test_scene_files_are_camera_files():
    from mitrack.io.toml import scenes_dir

    cams = read_cameras(scenes_dir() / "tiny-test.toml")
    assert [c.name for c in cams] == ["front", "side"] and cams[0].size == (120, 90)


def test_skewed_camera_without_distortion_is_resampled_exactly():
    """A DLT-like camera (non-square pixels, skew): the maps are the homography of the two K."""
    cam = Camera.look_at("c", (160, 120), 150.0, (3, 0.2, 1.2), (0, 0, 1))
    K = np.array(cam.matrix)
    K[0, 1], K[1, 1] = 1.5, 156.0
    cam = replace(cam, matrix=K)
    und = Undistorter.for_camera(cam)
    assert und.camera.render_problem() is None
    X = _grid()
    src = (X @ cam.R.T + cam.translation) @ K.T
    src = src[:, :2] / src[:, 2:]
    pin = und.camera.project(X, distort=False)
    seen = (pin > 1).all(1) & (pin[:, 0] < 158) & (pin[:, 1] < 118)
    assert seen.sum() > 40
    assert np.abs(und.source_pixels(pin[seen]) - src[seen]).max() < 0.01
