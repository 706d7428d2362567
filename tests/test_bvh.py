"""BVH reading and forward kinematics (mitrack.io.bvh), and the converter's bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mitrack.io.bvh import read_bvh, to_landmarks
from mitrack.io.errors import InputError

# Three joints in a chain (Hips -> Chest -> Head, 10 and 5 units up) and the head's End Site
# (2 up). Frame 0: rest. Frame 1: the root moved to (1, 2, 3) and turned 90 deg about Z, the
# chest turned back by -90 deg about Z. Frame 2: the root turned Z 90 then X 90 (the channel
# order Z, Y, X means R = Rz Ry Rx, so the chest's offset is first turned by X).
THREE_JOINTS = """\
HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 5 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 2 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.02
0 0 0 0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 -90 0 0 0 0 0
0 0 0 90 0 90 0 0 0 0 0 0
"""


@pytest.fixture
def three(tmp_path) -> Path:
    p = tmp_path / "three.bvh"
    p.write_text(THREE_JOINTS)
    return p


def test_forward_kinematics_of_a_hand_written_chain(three):
    b = read_bvh(three)
    assert [j.name for j in b.joints] == ["Hips", "Chest", "Head"]
    assert [j.parent for j in b.joints] == [-1, 0, 1]
    assert b.names == ("Hips", "Chest", "Head", "Head_end")
    assert b.frame_time == 0.02 and b.motion.shape == (3, 12)
    x = b.positions()
    np.testing.assert_allclose(x[0], [[0, 0, 0], [0, 10, 0], [0, 15, 0], [0, 17, 0]], atol=1e-12)
    # the root's turn carries the chest's offset to -x; the chest's own turn undoes it for the head
    np.testing.assert_allclose(x[1], [[1, 2, 3], [-9, 2, 3], [-9, 7, 3], [-9, 9, 3]], atol=1e-12)
    # Rz(90) Rx(90) (0, 10, 0) = (0, 0, 10); the other order would give (-10, 0, 0)
    np.testing.assert_allclose(x[2], [[0, 0, 0], [0, 0, 10], [0, 0, 15], [0, 0, 17]], atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_each_axis_turns_right_handed_as_the_bvh_convention(axis):
    from scipy.spatial.transform import Rotation

    from mitrack.io.bvh import _axis_rotation

    angles = np.radians([30.0, -75.0, 140.0])
    expected = Rotation.from_euler("xyz"[axis], angles[:, None]).as_matrix()
    np.testing.assert_allclose(_axis_rotation(axis, angles), expected, atol=1e-12)
    # +90 deg about Y turns the x axis to -z (and z to +x)
    if axis == 1:
        np.testing.assert_allclose(_axis_rotation(1, np.radians([90.0]))[0] @ [1, 0, 0], [0, 0, -1], atol=1e-12)


def test_a_y_rotation_in_a_chain_moves_the_child_the_right_way(tmp_path):
    text = (
        THREE_JOINTS.replace("0 0 0 90 0 90 0 0 0 0 0 0", "0 0 0 0 0 0 0 0 0 0 0 0")
        .replace("OFFSET 0 5 0", "OFFSET 5 0 0")
        .replace("1 2 3 90 0 0 -90 0 0 0 0 0", "0 0 0 0 0 0 0 0 90 0 0 0")
    )
    p = tmp_path / "y.bvh"
    p.write_text(text)
    bvh = read_bvh(p)
    pos = bvh.positions()
    head = bvh.names.index("Head")
    # the chest turned +90 deg about Y (its last channel): the head's offset (5, 0, 0) goes to (0, 0, -5)
    np.testing.assert_allclose(pos[1, head], [0, 10, -5], atol=1e-9)


def test_landmarks_in_the_lab_frame_and_metres(three):
    lm = to_landmarks(read_bvh(three), 0.01, rate_hz=100.0, frames=[1, 2])
    assert lm.names == ("Hips", "Chest", "Head", "Head_end")
    np.testing.assert_array_equal(lm.frames, [1, 2])
    np.testing.assert_allclose(lm.times, [0.01, 0.02])
    # Y-up file (X, Y, Z) -> lab (y, z, x): the file's +Y is lab up, its +Z lab forward
    np.testing.assert_allclose(lm.point("Hips")[0], [0.03, 0.01, 0.02], atol=1e-12)
    np.testing.assert_allclose(lm.point("Head_end")[1], [0.17, 0.0, 0.0], atol=1e-12)
    assert to_landmarks(read_bvh(three), 1.0).rate_hz == pytest.approx(50.0)
    zup = to_landmarks(read_bvh(three), 1.0, up="z")
    np.testing.assert_allclose(zup.point("Head")[0], [0, 15, 0])


@pytest.mark.parametrize("old, new, message", [
    ("Frames: 3", "Frames: 4", r"Frames: 4 stated, 3 frame lines follow"),
    ("0 0 0 90 0 90 0 0 0 0 0 0", "0 0 0 90 0 90 0 0 0 0 0", r"line 26: 11 values, the hierarchy has 12 channels"),
    ("1 2 3 90", "1 x 3 90", r"line 25: expected a number, got 'x'"),
    ("Frame Time: 0.02", "Frame Time: 0", r"line 23: Frame Time: must be positive, got '0'"),
    ("CHANNELS 3 Zrotation Xrotation Yrotation\n    JOINT Head",
     "CHANNELS 3 Zrotation Xrotation Wrotation\n    JOINT Head",
     r"line 9: Chest: bad channels Zrotation Xrotation Wrotation"),
    ("OFFSET 0 5 0", "OFFSET 0 five 0", r"line 12: Head: OFFSET: expected a number, got 'five'"),
    ("JOINT Head", "JOINT Chest", r"joint 'Chest' appears twice"),
    ("MOTION", "MOTON", r"no MOTION section"),
    ("  JOINT Chest", "  JIONT Chest", r"line 6: expected JOINT, End Site or '}' in Hips, got 'JIONT'"),
])  # fmt: skip
def test_bad_bvh_is_one_line_naming_file_and_line(tmp_path, old, new, message):
    assert old in THREE_JOINTS
    p = tmp_path / "bad.bvh"
    p.write_text(THREE_JOINTS.replace(old, new, 1))
    with pytest.raises(InputError, match=message) as err:
        read_bvh(p)
    assert str(p) in str(err.value) and "\n" not in str(err.value)


def test_missing_bvh_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.bvh: file does not exist"):
        read_bvh(tmp_path / "nope.bvh")


@pytest.mark.parametrize("args, message", [
    (["--frames", "5:2"], r"--frames: expected FIRST:STOP with integers FIRST < STOP, got '5:2'"),
    (["--frames", "0:99"], r"frames must lie in 0\.\.2"),
    (["--centre", "1"], r"--centre: expected X,Y"),
    (["--map", "NOPE.toml"], r"NOPE\.toml"),
])  # fmt: skip
def test_converter_bad_input_exits_2_with_one_line(three, tmp_path, capsys, load_tool, args, message):
    out = tmp_path / "m.csv"
    assert load_tool("convert_bvh").main([str(three), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("convert_bvh: ")
    assert pytest.importorskip("re").search(message, err), err
    assert not out.exists()


def test_converter_refuses_a_skeleton_the_map_does_not_name(three, tmp_path, capsys, load_tool):
    assert load_tool("convert_bvh").main([str(three), "--out", str(tmp_path / "m.csv")]) == 2
    err = capsys.readouterr().err
    assert "built-in map CMU_BVH" in err and "LeftUpLeg" in err
