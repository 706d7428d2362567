"""Camera file formats: Calib.toml, OpenCV YAML, DLT coefficient files, point CSVs."""

import numpy as np
import pytest

from mitrack.calibration import files as calib_io
from mitrack.calibration.camera import Camera
from mitrack.calibration.dlt import dlt_from_projection
from mitrack.io.toml import InputError


def _cameras():
    """Three cameras in a deliberately unsorted order (cam_10 before cam_2)."""
    a = Camera.look_at("cam_10", (768, 576), 712.25, [5.0, 3.0, 2.5], [0, 0, 1.2])
    b = Camera.look_at("cam_2", (768, 576), 701.0, [-4.0, 3.5, 2.0], [0, 0, 1.0])
    c = Camera.look_at("camA", (1920, 1080), 1402.5, [0.5, -6.0, 3.0], [0, 0, 1.0])
    K = c.matrix.copy()
    K[:2, 2] += [3.25, -2.5]
    c = Camera(c.name, c.size, K, np.array([-0.05, 0.01, 0.0, 0.0]), c.rotation, c.translation)
    a = Camera(
        a.name,
        a.size,
        a.matrix,
        a.distortions,
        a.rotation,
        a.translation,
        extra={"dlt": list(dlt_from_projection(a.projection_matrix)), "reprojection_rms_px": 0.4321},
    )
    return [a, b, c]


def _assert_same(got, want, tol=1e-12):
    assert [c.name for c in got] == [c.name for c in want]
    for g, w in zip(got, want, strict=True):
        assert g.size == w.size
        for attr in ("matrix", "distortions", "rotation", "translation"):
            np.testing.assert_allclose(np.ravel(getattr(g, attr)), np.ravel(getattr(w, attr)), rtol=0, atol=tol)


# ---------------------------------------------------------------------------- Calib.toml
def test_calib_toml_round_trip_is_byte_identical(tmp_path):
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    calib_io.write_calib(_cameras(), first, metadata={"adjusted": False, "error": 0.0})
    cams, meta = calib_io.read_calib(first)
    assert meta == {"adjusted": False, "error": 0.0}
    assert cams[0].extra["reprojection_rms_px"] == 0.4321
    calib_io.write_calib(cams, second, metadata=meta)
    assert second.read_bytes() == first.read_bytes()
    _assert_same(calib_io.read_cameras(second), _cameras(), tol=0)


def test_calib_toml_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[cam1]\nmatrix = [[1, 0, 0], [0, 1, 0]\n")
    with pytest.raises(InputError, match=r"bad.toml: malformed TOML"):
        calib_io.read_cameras(bad)
    bad.write_text(
        "[cam1]\nname = 'cam1'\nsize = [768, 576]\nmatrix = [[700, 0, 383.5], "
        "[0, 700, 287.5], [0, 0, 1]]\nrotation = [0, 0, 0]\n"
    )
    with pytest.raises(InputError, match=r"bad.toml: cam1.translation: missing required key"):
        calib_io.read_cameras(bad)
    calib_io.write_calib(_cameras(), bad)
    bad.write_text(bad.read_text() + "\n[notes]\ntext = 'x'\n")
    with pytest.raises(InputError, match=r"bad.toml: notes: not a camera table"):
        calib_io.read_calib(bad)
    with pytest.raises(InputError, match=r"unknown camera file type '.ini'"):
        calib_io.read_cameras(tmp_path / "cams.ini")


# ---------------------------------------------------------------------------- OpenCV YAML
def test_opencv_yaml_round_trip(tmp_path):
    first, second = tmp_path / "a.yml", tmp_path / "b.yml"
    calib_io.write_opencv_yaml(_cameras(), first)
    text = first.read_text()
    assert "names:" in text and "K_cam_10:" in text and "Rot_camA:" in text
    got = calib_io.read_cameras(first)
    _assert_same(got, _cameras())
    calib_io.write_cameras(got, second)
    _assert_same(calib_io.read_opencv_yaml(second), _cameras())


def test_opencv_yaml_3x3_rotation_and_missing_size(tmp_path):
    cam = _cameras()[1]
    R, t, K = cam.R, cam.translation, cam.matrix

    def mat(rows, cols, values):
        data = ", ".join(repr(float(v)) for v in np.ravel(values))
        return f"!!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [{data}]"

    path = tmp_path / "intri.yml"
    path.write_text(
        f"%YAML:1.0\n---\nK_left: {mat(3, 3, K)}\ndist_left: {mat(1, 5, [0] * 5)}\n"
        f"R_left: {mat(3, 3, R)}\nT_left: {mat(3, 1, t)}\n"
    )
    with pytest.raises(InputError, match=r"intri.yml: W_left/H_left: missing image size"):
        calib_io.read_opencv_yaml(path)
    (got,) = calib_io.read_opencv_yaml(path, size=(768, 576))
    assert got.name == "left" and got.size == (768, 576)
    np.testing.assert_allclose(got.R, R, atol=1e-12)
    np.testing.assert_allclose(got.center, cam.center, atol=1e-12)
    path.write_text(path.read_text().replace(f"R_left: {mat(3, 3, R)}", f"R_left: {mat(3, 3, 2 * R)}"))
    with pytest.raises(InputError, match=r"intri.yml: R_left: not a rotation matrix"):
        calib_io.read_opencv_yaml(path, size=(768, 576))


def test_opencv_yaml_errors(tmp_path):
    path = tmp_path / "c.yml"
    path.write_text("%YAML:1.0\n---\nnames: [a]\nK_a: [1, 2\n")
    with pytest.raises(InputError, match=r"c.yml: malformed OpenCV file"):
        calib_io.read_opencv_yaml(path)
    calib_io.write_opencv_yaml(_cameras(), path)
    path.write_text(path.read_text().replace("T_cam_2:", "Tx_cam_2:"))
    with pytest.raises(InputError, match=r"c.yml: T_cam_2: missing node"):
        calib_io.read_opencv_yaml(path)
    with pytest.raises(InputError, match=r"camera name 'cam 1' cannot be an OpenCV"):
        cam = _cameras()[0]
        calib_io.write_opencv_yaml([Camera("cam 1", cam.size, cam.matrix)], path)
    with pytest.raises(InputError, match=r"nothere.yml: file does not exist"):
        calib_io.read_opencv_yaml(tmp_path / "nothere.yml")


# ---------------------------------------------------------------------------- DLT files
def test_dlt_file_round_trip_and_cameras(tmp_path):
    cams = _cameras()[:2]
    first, second = tmp_path / "a.dlt", tmp_path / "b.dlt"
    calib_io.write_cameras(cams, first)
    items = calib_io.read_dlt(first)
    assert [n for n, _ in items] == ["cam_10", "cam_2"]
    calib_io.write_dlt(items, second)
    assert second.read_bytes() == first.read_bytes()
    back = calib_io.read_cameras(first, size=(768, 576))
    _assert_same(back, cams, tol=1e-8)
    for b, c in zip(back, cams, strict=True):
        np.testing.assert_allclose(
            b.projection_matrix / b.projection_matrix[2, 3], c.projection_matrix / c.projection_matrix[2, 3], rtol=1e-10
        )


def test_dlt_file_without_names_and_errors(tmp_path):
    L = dlt_from_projection(_cameras()[0].projection_matrix).tolist()
    path = tmp_path / "plain.txt"
    path.write_text(
        "# from old software\n" + ", ".join(map(repr, L)) + "\n\n" + " ".join(map(repr, L)) + "  # second camera\n"
    )
    items = calib_io.read_dlt(path)
    assert [n for n, _ in items] == ["cam1", "cam2"]
    np.testing.assert_array_equal(items[1][1], L)
    path.write_text("cam1 " + " ".join(map(repr, L[:10])) + "\n")
    with pytest.raises(InputError, match=r"plain.txt: line 1: expected 11 DLT coefficients"):
        calib_io.read_dlt(path)
    path.write_text("cam1 " + " ".join(map(repr, L[:10])) + " x\n")
    with pytest.raises(InputError, match=r"plain.txt: line 1: L11: expected a number, got 'x'"):
        calib_io.read_dlt(path)
    with pytest.raises(InputError, match=r"a DLT file has no image size"):
        calib_io.read_cameras(path)
    with pytest.raises(InputError, match=r"camera 'camA': has lens distortion"):
        calib_io.write_cameras(_cameras(), tmp_path / "x.dlt")


# ---------------------------------------------------------------------------- point CSVs
def test_points_csv_reading(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("frame,name,u,v\n0,a,10,20\n1,a,11,21.5\n")
    with pytest.raises(InputError, match=r"p.csv: header: expected columns name,u,v"):
        calib_io.read_points_csv(path, (768, 576))
    rows = calib_io.read_points_csv(path, (768, 576), v_up=True, frames=True)
    assert rows == [(0, "a", (10.0, 555.0)), (1, "a", (11.0, 553.5))]
    path.write_text("name,u,v\na,10,700\n")
    with pytest.raises(InputError, match=r"line 2: point 'a' at \(10, 700\) px is outside"):
        calib_io.read_points_csv(path, (768, 576))
    path.write_text("name,u,v\na,10,\n")
    with pytest.raises(InputError, match=r"line 2: point 'a': v: expected a number, got ''"):
        calib_io.read_points_csv(path, (768, 576))
    with pytest.raises(InputError, match=r"--size: expected WIDTHxHEIGHT"):
        calib_io.parse_size("768x")
    with pytest.raises(InputError, match=r"--image: camera 'c' given twice"):
        calib_io.parse_named_paths(["c=a.csv", "c=b.csv"])
    with pytest.raises(InputError, match=r"--image: expected NAME=POINTS.csv, got 'a.csv'"):
        calib_io.parse_named_paths(["a.csv"])
