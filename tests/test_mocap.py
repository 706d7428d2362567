"""Motion capture to pose variables (mitrack.data.mocap): the steps that need no solve."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mitrack.body.model import default_body_path, load_body
from mitrack.body.points import body_points
from mitrack.data.mocap import continuous_angles, face_forward, flight_gravity, resample_landmarks
from mitrack.io.landmarks import Landmarks


@pytest.fixture(scope="module")
def body():
    return load_body(default_body_path(smooth=True))


def test_continuous_angles_undo_a_branch_change_without_moving_the_body(body):
    V = body.variables
    rows = [V.pack({"pelvis_vertical": 1.2, "l_arm_elevation": e, "l_arm_abduction": 20.0, "l_arm_rotation": 10.0},
                   display=True) for e in (30.0, 40.0, 50.0)]  # fmt: skip
    q = np.array(rows)
    flipped = q.copy()
    a, b, c = (V.index[n] for n in ("l_arm_elevation", "l_arm_abduction", "l_arm_rotation"))
    flipped[1, [a, b, c]] = q[1, a] + math.pi, math.pi - q[1, b], q[1, c] + math.pi - 2 * math.pi
    np.testing.assert_allclose(body_points(body, flipped), body_points(body, q), atol=1e-12)
    out = continuous_angles(body, flipped)
    np.testing.assert_allclose(out, q, atol=1e-12)


def test_face_forward_turns_the_hips_to_face_lab_x():
    # hips along lab x (left hip at +x): the performer faces -y; after the turn, +x
    xyz = np.array([[[0.1, 0.0, 1.0], [-0.1, 0.0, 1.0], [0.0, -0.3, 1.0]]])
    lm = face_forward(Landmarks(("l_hip", "r_hip", "toe"), np.arange(1), np.zeros(1), xyz, 60.0, "t"))
    np.testing.assert_allclose(lm.point("l_hip")[0], [0.0, 0.1, 1.0], atol=1e-12)
    np.testing.assert_allclose(lm.point("toe")[0], [0.3, 0.0, 1.0], atol=1e-12)


def test_resampled_landmarks_keep_the_span_and_a_straight_path():
    t = np.arange(7) / 60.0
    xyz = np.stack([t, 2 * t, np.ones_like(t)], axis=1)[:, None]
    lm = resample_landmarks(Landmarks(("p",), np.arange(7), t, xyz, 60.0, "t"), 25.0)
    np.testing.assert_allclose(lm.times, [0.0, 0.04, 0.08])
    np.testing.assert_allclose(lm.xyz[:, 0], np.stack([lm.times, 2 * lm.times, np.ones(3)], axis=1), atol=1e-12)


def test_flight_gravity_of_a_body_thrown_on_a_parabola(body):
    V = body.variables
    t = np.arange(12) / 50.0
    q = np.array([V.pack({"pelvis_vertical": 1.0 + 3.0 * s - 0.5 * 9.81 * s**2}, display=True) for s in t])
    assert flight_gravity(body, q, t, np.ones(12, bool)) == pytest.approx(9.81)
    assert flight_gravity(body, q, t, np.arange(12) < 4) is None
