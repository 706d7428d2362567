"""Landmark files (TRC, C3D, CSV): round trips, axes, missing points, name maps, bad input."""

import numpy as np
import pytest

from mitrack.body.landmark_names import (
    BUILTIN_MAPS,
    POINTS,
    apply_map,
    builtin_map,
    detect_map,
    load_map,
    name_map,
    pose2sim_names,
)
from mitrack.io.errors import InputError
from mitrack.io.landmarks import Landmarks, read_c3d, read_landmarks, read_trc, write_c3d, write_landmarks, write_trc

HALPE = ("Hip", "RHip", "RKnee", "RAnkle", "RBigToe", "RSmallToe", "RHeel", "LHip", "LKnee", "LAnkle", "LBigToe",
         "LSmallToe", "LHeel", "Neck", "Head", "Nose", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
         "LWrist")  # fmt: skip


@pytest.fixture
def marks(rng):
    """Five frames of three markers, lab frame, one point missing."""
    xyz = rng.uniform(-1.5, 1.5, size=(5, 3, 3))
    xyz[2, 1] = np.nan
    frames = np.arange(10, 15)
    return Landmarks(("A", "B", "C"), frames, frames / 50.0, xyz, 50.0, "test")


def _same(a: Landmarks, b: Landmarks, tol=1e-6):
    assert a.names == b.names
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_allclose(a.times, b.times, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(a.xyz), np.isnan(b.xyz))
    np.testing.assert_allclose(np.nan_to_num(a.xyz), np.nan_to_num(b.xyz), atol=tol, rtol=0)
    assert a.rate_hz == pytest.approx(b.rate_hz)


@pytest.mark.parametrize("suffix,up,units", [("trc", "y", "m"), ("trc", "z", "mm"), ("trc", "y", "cm"),
                                             ("c3d", "z", "mm"), ("c3d", "y", "m"), ("csv", None, None)])  # fmt: skip
def test_written_and_read_back_equal(tmp_path, marks, suffix, up, units):
    path = tmp_path / f"m.{suffix}"
    write_landmarks(marks, path, up=up, units=units)
    back = read_landmarks(path, up=up)
    _same(marks, back)
    assert back.source == str(path)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic: no temporary left behind


def _independent_trc(text: str):
    """A TRC reader written to the format's specification, not mitrack's: five header lines
    (file type; header field names; their values; ``Frame#``, ``Time`` and marker names each
    followed by two blank cells; ``X1 Y1 Z1 ...``), then tab-separated rows."""
    lines = text.split("\n")
    head = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    names = lines[3].split("\t")[2::3]
    assert lines[4].split("\t")[2:5] == ["X1", "Y1", "Z1"]
    rows = [ln.split("\t") for ln in lines[5:] if ln.strip()]
    data = np.array([[float(c) if c else np.nan for c in r] for r in rows])
    return head, [n for n in names if n], data


def test_mitrack_trc_reads_with_an_independent_parser(tmp_path, marks):
    path = tmp_path / "m.trc"
    write_trc(marks, path, units="mm")  # Pose2Sim's convention: Y up
    head, names, data = _independent_trc(path.read_text())
    assert head["Units"] == "mm" and float(head["DataRate"]) == 50.0
    assert int(head["NumMarkers"]) == 3 and int(head["NumFrames"]) == 5
    assert names == ["A", "B", "C"]
    np.testing.assert_array_equal(data[:, 0], marks.frames)
    np.testing.assert_allclose(data[:, 1], marks.times)
    trc = data[:, 2:].reshape(5, 3, 3) / 1000.0
    lab = marks.xyz
    # TRC (X, Y, Z) = lab (y, z, x)
    np.testing.assert_allclose(trc[..., 0], lab[..., 1], atol=1e-9)
    np.testing.assert_allclose(trc[..., 1], lab[..., 2], atol=1e-9)
    np.testing.assert_allclose(trc[..., 2], lab[..., 0], atol=1e-9)
    assert np.isnan(trc[2, 1]).all()  # missing: empty cells, not zeros


POSE2SIM_TRC = (
    "PathFileType\t4\t(X/Y/Z)\ttrial.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    "60\t60\t2\t2\tmm\t60\t0\t2\n"
    "Frame#\tTime\tRHip\t\t\tLHip\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "0\t0.0\t-100\t900\t50\t100\t900\t50\n"
    "1\t0.016667\t-100\t910\t60\t\t\t\n"
)


def test_pose2sim_trc_is_converted_to_the_lab_frame(tmp_path):
    path = tmp_path / "p.trc"
    path.write_text(POSE2SIM_TRC)
    lm = read_trc(path)
    assert lm.names == ("RHip", "LHip") and lm.rate_hz == 60.0
    np.testing.assert_allclose(lm.point("RHip")[0], [0.05, -0.1, 0.9])  # lab (x, y, z) = TRC (Z, X, Y)
    assert np.isnan(lm.point("LHip")[1]).all()
    zup = read_trc(path, up="z")
    np.testing.assert_allclose(zup.point("RHip")[0], [-0.1, 0.9, 0.05])


def test_c3d_negative_residual_is_missing(tmp_path):
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("RKNE", "RKNM")
    c.add_parameter("POINT", "UNITS", ["mm"])
    pts = np.ones((4, 2, 2))
    pts[:3] = 500.0
    c["data"]["points"] = pts
    res = np.zeros((1, 2, 2))
    res[0, 1, 0] = -1.0  # RKNM invalid in the first frame, with finite coordinates
    c["data"]["meta_points"] = {"residuals": res, "camera_masks": np.zeros((7, 2, 2), bool)}
    c.write(str(tmp_path / "k.c3d"))
    lm = read_c3d(tmp_path / "k.c3d")
    assert np.isnan(lm.xyz[0, 1]).all() and np.isfinite(lm.xyz[1, 1]).all()
    np.testing.assert_allclose(lm.xyz[0, 0], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(lm.times, [0.0, 0.01])


def _trc(tmp_path, units="mm", markers="2", names="A\t\t\tB\t\t", rows=("0\t0\t1\t2\t3\t4\t5\t6",)):
    path = tmp_path / "bad.trc"
    path.write_text(
        "PathFileType\t4\t(X/Y/Z)\tbad.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n"
        f"50\t50\t1\t{markers}\t{units}\nFrame#\tTime\t{names}\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n" + "\n".join(rows) + "\n"
    )
    return path


@pytest.mark.parametrize("kwargs,match", [
    ({"units": "inch"}, r"bad\.trc: line 3: Units: unknown units 'inch'"),
    ({"markers": "3"}, r"line 4: 2 marker names, NumMarkers says 3"),
    ({"names": "A\t\t\tA\t\t"}, r"marker 'A' appears twice"),
    ({"rows": ("0\t0\t1\t2\t3\t4\t5",)}, r"line 6: 7 cells, expected 8"),
    ({"rows": ("0\t0\t1\t2\tx\t4\t5\t6",)}, r"line 6: A Z: expected a number, got 'x'"),
    ({"rows": ("0\t0\t\t\t\tnan\tnan\tnan",)}, r"no usable frame"),
    ({"rows": ()}, r"no usable frame"),
    ({"rows": ("0\t0\t1\t2\t3\t4\t5\t6", "0\t0\t1\t2\t3\t4\t5\t6")}, r"frame 0 does not follow frame 0"),
])  # fmt: skip
def test_bad_trc_is_an_input_error_naming_file_and_field(tmp_path, kwargs, match):
    with pytest.raises(InputError, match=match):
        read_landmarks(_trc(tmp_path, **kwargs))


@pytest.mark.parametrize("text,match", [
    ("frame,time_s,A_x_mm,A_y_mm,A_z_mm\n0,0,1,2,3\n", r"units must be metres \('_m'\), got 'A_x_mm'"),
    ("frame,time_s,A_x_m,A_y_m\n0,0,1,2\n", r"expected NAME_x_m,NAME_y_m,NAME_z_m"),
    ("frame,time_s,A_x_m,A_y_m,A_z_m\n0,0,1,2\n", r"line 2: 4 cells, the header has 5"),
    ("frame,time_s,A_x_m,A_y_m,A_z_m\n0,0,1,two,3\n", r"row 2: A_y_m: expected a number, got 'two'"),
    ("frame,time_s,A_x_m,A_y_m,A_z_m\n0,0,,,\n", r"no usable frame"),
])  # fmt: skip
def test_bad_csv_is_an_input_error(tmp_path, text, match):
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(InputError, match=match):
        read_landmarks(tmp_path / "bad.csv")


def test_empty_csv_cells_are_missing_not_zero(tmp_path):
    (tmp_path / "m.csv").write_text("frame,time_s,A_x_m,A_y_m,A_z_m\n0,0,1,2,3\n1,0.02,,,\n")
    lm = read_landmarks(tmp_path / "m.csv")
    assert np.isnan(lm.xyz[1]).all() and lm.rate_hz == pytest.approx(50.0)


def test_unknown_file_type_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"unknown landmark file type '\.txt'"):
        read_landmarks(tmp_path / "a.txt")
    with pytest.raises(InputError, match=r"a\.trc: file does not exist"):
        read_landmarks(tmp_path / "a.trc")
    (tmp_path / "a.c3d").write_text("not a C3D file")
    with pytest.raises(InputError, match=r"a\.c3d: not a readable C3D file"):
        read_landmarks(tmp_path / "a.c3d")


def test_write_refuses_bad_options(tmp_path, marks):
    with pytest.raises(ValueError, match=r"write_trc\(\): up must be 'y' or 'z'"):
        write_trc(marks, tmp_path / "a.trc", up="x")
    with pytest.raises(ValueError, match=r"write_c3d\(\): units must be one of"):
        write_c3d(marks, tmp_path / "a.c3d", units="ft")


def test_c3d_fills_frame_gaps_with_missing_points(tmp_path, marks):
    gappy = Landmarks(marks.names, np.array([0, 1, 3]), np.array([0, 0.02, 0.06]), marks.xyz[:3], 50.0)
    write_c3d(gappy, tmp_path / "g.c3d")
    back = read_c3d(tmp_path / "g.c3d")
    np.testing.assert_array_equal(back.frames, [0, 1, 2, 3])
    assert np.isnan(back.xyz[2]).all()
    np.testing.assert_allclose(back.xyz[3, 0], marks.xyz[2, 0], atol=1e-6)


# ---------------------------------------------------------------------------- name maps
def _halpe(rng):
    xyz = rng.normal(size=(2, len(HALPE), 3))
    return Landmarks(HALPE, np.arange(2), np.arange(2) / 60.0, xyz, 60.0, "halpe.trc")


def test_builtin_halpe_map_gives_the_body_names(rng):
    lm = _halpe(rng)
    body = apply_map(lm, builtin_map("HALPE_26"))
    assert set(body.names) <= set(POINTS)
    for point, marker in [("r_hip", "RHip"), ("r_ankle", "RAnkle"), ("r_toe", "RBigToe"), ("r_heel", "RHeel"),
                          ("head_top", "Head"), ("neck", "Neck"), ("pelvis", "Hip")]:  # fmt: skip
        np.testing.assert_array_equal(body.point(point), lm.point(marker))
    assert detect_map(lm).source == "built-in map HALPE_26"
    assert pose2sim_names()["r_knee"] == "RKnee"


def test_every_builtin_map_names_body_points_only():
    for name in BUILTIN_MAPS:
        m = builtin_map(name)
        assert m.points and set(m.points) <= set(POINTS)
    coco = builtin_map("COCO_17")
    assert coco.points["pelvis"] == ("RHip", "LHip") and "neck" not in coco.points


def test_user_map_with_a_mid_point(tmp_path, rng):
    (tmp_path / "vicon.toml").write_text('r_knee = ["RKNE", "RKNM"]\nr_ankle = "RANK"\n')
    xyz = rng.normal(size=(3, 3, 3))
    xyz[1, 1] = np.nan
    lm = Landmarks(("RKNE", "RKNM", "RANK"), np.arange(3), np.arange(3) / 100, xyz, 100.0, "v.c3d")
    body = apply_map(lm, name_map(tmp_path / "vicon.toml"))
    assert body.names == ("r_knee", "r_ankle")
    np.testing.assert_allclose(body.point("r_knee")[[0, 2]], (xyz[[0, 2], 0] + xyz[[0, 2], 1]) / 2)
    assert np.isnan(body.point("r_knee")[1]).all()  # a marker missing: the mid-point is missing


def test_map_errors_name_the_map_file_and_key(tmp_path, rng):
    (tmp_path / "m.toml").write_text('r_kneecap = "RKNE"\n')
    with pytest.raises(InputError, match=r"m\.toml: r_kneecap: unknown body point"):
        load_map(tmp_path / "m.toml")
    (tmp_path / "m.toml").write_text("r_knee = 3\n")
    with pytest.raises(InputError, match=r"m\.toml: r_knee: expected a marker name or a list"):
        load_map(tmp_path / "m.toml")
    with pytest.raises(InputError, match=r"name map 'OPENPOSE': not a built-in map"):
        builtin_map("OPENPOSE")
    (tmp_path / "m.toml").write_text('r_knee = ["RKNE", "RKNM"]\n')
    lm = _halpe(rng)
    with pytest.raises(InputError, match=r"m\.toml: r_knee: halpe\.trc has no marker 'RKNE', 'RKNM'"):
        apply_map(lm, load_map(tmp_path / "m.toml"))
    with pytest.raises(InputError, match=r"fit no built-in name map"):
        detect_map(Landmarks(("X",), np.arange(1), np.zeros(1), np.zeros((1, 1, 3)), 1.0, "x.csv"))
