"""Rotations that spin a part about its own long axis (mitrack.body.spin)."""

import math

import numpy as np
import pytest

from mitrack.body.kinematics import Kinematics
from mitrack.body.mesh import body_mesh
from mitrack.body.model import default_body_path, load_body
from mitrack.body.spin import spin_rotations


@pytest.fixture(scope="module")
def setup():
    body = load_body(default_body_path())
    return body, Kinematics(body), body_mesh(body)


def _spins(setup, q, names, segments):
    body, kin, mesh = setup
    segs = [body.segment_index(s) for s in segments]
    keep = np.isin(mesh.segment, segs)
    idx = body.variables.indices(names)
    return dict(zip(names, spin_rotations(kin, q, idx, mesh.vertices[keep], mesh.segment[keep])))


TORSO = ["pelvis", "abdomen", "thorax", "head"]
ORIENTATION = ["pelvis_ap", "somersault", "tilt", "twist"]


def test_torso_alone_spins_about_its_twist_only(setup):
    body = setup[0]
    q = body.variables.zeros()
    assert _spins(setup, q, ORIENTATION, TORSO) == {"pelvis_ap": False, "somersault": False, "tilt": False,
                                                     "twist": True}  # fmt: skip
    # the same upside down and turned: the rule follows the pose, not the lab axes
    q[body.variables.indices(["somersault", "tilt", "twist"])] = [math.radians(150), 0.4, 1.0]
    assert _spins(setup, q, ORIENTATION, TORSO)["twist"]
    assert not _spins(setup, q, ORIENTATION, TORSO)["somersault"]


def test_limbs_off_the_axis_make_the_twist_visible(setup):
    """Arms held out sideways (90 deg abduction): the body is no longer long about its twist."""
    body = setup[0]
    V = body.variables
    q = V.zeros()
    q[V.indices(["l_arm_abduction", "r_arm_abduction"])] = math.radians(90)
    drawn = [s.name for s in body.segments if not s.name.endswith(("thigh", "calf", "foot"))]
    assert not _spins(setup, q, ["twist"], drawn)["twist"]


def test_straight_arm_spins_about_its_rotation_a_bent_one_does_not(setup):
    body = setup[0]
    V = body.variables
    arm = ["l_upper_arm", "l_forearm", "l_hand"]
    names = ["l_arm_elevation", "l_arm_abduction", "l_arm_rotation"]
    q = V.zeros()
    assert _spins(setup, q, names, arm) == {"l_arm_elevation": False, "l_arm_abduction": False, "l_arm_rotation": True}
    q[V.indices(["l_forearm_elevation"])] = math.radians(90)
    assert not _spins(setup, q, names, arm)["l_arm_rotation"]
