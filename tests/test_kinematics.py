import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mitrack.body.kinematics import Kinematics, axis_rotation
from mitrack.body.mesh import body_mesh
from mitrack.body.model import default_body_path, load_body


@pytest.fixture(scope="module")
def body():
    return load_body(default_body_path())


def random_pose(body, rng):
    V = body.variables
    q = rng.uniform(V.lower, V.upper)
    q[:3] = rng.uniform(-2, 2, 3)
    return q


def test_axis_rotation_matches_scipy(rng):
    for _ in range(5):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        t = rng.uniform(-3, 3)
        np.testing.assert_allclose(axis_rotation(a, t), Rotation.from_rotvec(a * t).as_matrix(), atol=1e-12)


def test_whole_body_orientation_is_yeadon_order(body, rng):
    """somersault, tilt, twist are body-fixed rotations about y, x, z (scipy 'YXZ')."""
    kin = Kinematics(body)
    V = body.variables
    q = V.zeros()
    angles = rng.uniform(-1.5, 1.5, 3)
    q[V.indices(["somersault", "tilt", "twist"])] = angles
    R, _ = kin.segment_transforms(q)
    np.testing.assert_allclose(R[0], Rotation.from_euler("YXZ", angles).as_matrix(), atol=1e-12)


def test_known_rotations_give_known_positions(body):
    kin = Kinematics(body)
    V = body.variables
    names = body.segment_names
    zero = kin.joint_centres(V.zeros())
    sh, el = zero[names.index("l_upper_arm")], zero[names.index("l_forearm")]
    arm = np.linalg.norm(sh - el)
    # 90 deg abduction: left elbow level with the shoulder, out to the left (+y)
    q = V.pack({"l_arm_abduction": 90}, display=True)
    el90 = kin.joint_centres(q)[names.index("l_forearm")]
    np.testing.assert_allclose(el90, sh + [0, arm, 0], atol=1e-12)
    # 90 deg elevation: elbow forward (+x)
    q = V.pack({"l_arm_elevation": 90}, display=True)
    np.testing.assert_allclose(kin.joint_centres(q)[names.index("l_forearm")], sh + [arm, 0, 0], atol=1e-12)
    # forward somersault of 90 deg about the hip centre: the head goes forward (+x)
    q = V.pack({"somersault": 90, "pelvis_vertical": 1.0}, display=True)
    head0 = zero[names.index("head")]
    np.testing.assert_allclose(kin.joint_centres(q)[names.index("head")], [head0[2], 0, 1.0], atol=1e-12)
    # knee flexion moves the ankle backward (-x)
    q = V.pack({"l_calf_elevation": 90}, display=True)
    knee, ankle0 = zero[names.index("l_calf")], zero[names.index("l_foot")]
    shank = np.linalg.norm(knee - ankle0)
    np.testing.assert_allclose(kin.joint_centres(q)[names.index("l_foot")], knee + [-shank, 0, 0], atol=1e-12)


def test_numpy_and_drjit_paths_agree(mi, body, rng):
    import drjit as dr

    kin = Kinematics(body)
    mesh = body_mesh(body)
    for _ in range(3):
        q = random_pose(body, rng)
        ref = kin.transform_points(q, mesh.vertices, mesh.segment)
        got = kin.transform_points_dr(mi.Float64(q), mesh.vertices, mesh.segment)
        got = np.stack([np.array(got[k]) for k in range(3)], -1)
        assert np.abs(got - ref).max() < 1e-6  # metres (float32 output of a float64 chain)
        for (Rd, pd), R, p in zip(kin.segment_transforms_dr(mi.Float64(q)), *kin.segment_transforms(q)):
            assert abs(np.array(pd).ravel() - p).max() < 1e-12
            assert abs(np.array([[Rd[r][k][0] for k in range(3)] for r in range(3)]) - R).max() < 1e-12
        dr.eval()


def test_drjit_path_has_gradients(mi, body):
    import drjit as dr

    kin = Kinematics(body)
    V = body.variables
    q = V.pack({"l_arm_abduction": 30}, display=True)
    qd = mi.Float64(q)
    dr.enable_grad(qd)
    i = V.index["l_arm_abduction"]
    pts = np.array([[0.0, 0.0, -0.3]])  # 0.3 m down the left upper arm
    seg = np.array([body.segment_index("l_upper_arm")])
    y = kin.transform_points_dr(qd, pts, seg)
    dr.backward(y[1])
    g = np.array(dr.grad(qd))
    assert g[i] == pytest.approx(0.3 * np.cos(np.radians(30)), rel=1e-5)  # d y / d angle


def test_mass_centre_is_plausible(body):
    kin = Kinematics(body)
    c = kin.mass_centre(body.variables.pack({"pelvis_vertical": 1.0}, display=True))
    assert abs(c[0]) < 0.02 and abs(c[1]) < 0.01 and 0.95 < c[2] < 1.1


def test_meshes_are_closed_and_outward(body):
    for b in (body, load_body(default_body_path(smooth=True))):
        m = body_mesh(b)
        edges = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), 1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert np.all(counts == 2)  # every edge shared by two faces: closed
        for k in np.unique(m.face_part):
            f = m.faces[m.face_part == k]
            a, b_, c = m.vertices[f[:, 0]], m.vertices[f[:, 1]], m.vertices[f[:, 2]]
            assert np.einsum("ij,ij->i", a, np.cross(b_, c)).sum() > 0
    m = body_mesh(body)
    assert m.n_vertices == 4818 and len(m.faces) == 9504
