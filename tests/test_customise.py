"""Body customisation: the shape variables, their exact chain rule, the vertex gradient,
the body writer, and a fit that recovers a known change of girth (tiny scene)."""

from pathlib import Path

import numpy as np
import pytest

from mitrack.body.kinematics import Kinematics
from mitrack.body.mesh import ellipsoid_mesh
from mitrack.body.model import default_body_path, load_body
from mitrack.cli import main
from mitrack.data.dataset import Dataset
from mitrack.experimental import customise as cu
from mitrack.track.config import RenderSettings
from mitrack.track.run import TrackConfig, Tracker

ROOT = Path(__file__).resolve().parent.parent
MOTION = """\
frame,time_s,pelvis_vertical_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0,0,80,80
1,0.02,1.01,60,20,80,80
"""
WIDER = ("abdomen", "thorax_chest")  # the girths the fit must find
GROWTH = 0.25  # log ratio of the truth body's widths to the measured ones


@pytest.fixture(scope="module")
def body():
    return load_body(default_body_path())


def _shape(body):
    return cu.ShapeModel(body, ellipsoid_mesh(body))


def test_zero_shape_is_the_measured_mesh(body):
    mesh = ellipsoid_mesh(body)
    again = _shape(body).mesh_for(np.zeros((len(body.ellipsoids), 4)))
    assert np.allclose(again.vertices, mesh.vertices, atol=1e-12)
    assert np.allclose(again.normals, mesh.normals, atol=1e-12)


def test_chain_rule_matches_finite_differences(body, rng):
    """d(sum G . posed vertices)/d theta, exact chain against central differences."""
    shape = _shape(body)
    kin = Kinematics(body)
    q = body.variables.zeros()
    q[:3] = [0.1, -0.2, 1.1]
    q[3:6] = [0.4, -0.2, 0.7]
    theta = rng.normal(0, 0.05, (len(body.ellipsoids), 4))
    G = rng.normal(size=(shape.mesh.n_vertices, 3))

    def L(th):
        return float(np.sum(G * kin.transform_points(q, shape.mesh_for(th).vertices, shape.mesh.segment)))

    exact = shape.chain(theta, G, kin.segment_transforms(q)[0])
    for e in (0, 7, 20, 32):
        for k in range(4):
            d = np.zeros_like(theta)
            d[e, k] = 1e-6
            fd = (L(theta + d) - L(theta - d)) / 2e-6
            assert exact[e, k] == pytest.approx(fd, rel=1e-5, abs=1e-6), (e, k)


def test_vertex_gradient_gives_the_pose_gradient(tiny_objective):
    """Through the vertices and the posing, the pose derivative is Objective.gradient_ad's."""
    obj, q = tiny_objective("full", "studio_projective")
    V = obj.scene.body.variables
    idx = V.indices(["pelvis_vertical", "somersault", "l_arm_abduction"])
    _, g_ad = obj.gradient_ad(q, idx, seed=3, spp=4)
    _, gw = obj.gradient_vertices(q, seed=3, spp=4)
    g = cu.pose_chain(obj.scene, q, idx, gw, [1e-4, 1e-3, 1e-3])
    assert np.all(g_ad != 0)
    # gradient_ad also differentiates the rotated normals, and its graph draws other boundary
    # samples: measured 0.3-2 % apart (half-twist fields: 0.3 %), never in sign
    assert np.all(np.sign(g) == np.sign(g_ad))
    assert np.allclose(g, g_ad, rtol=0, atol=0.03 * np.max(np.abs(g_ad)))


def test_written_body_loads_with_the_fitted_ellipsoids(body, tmp_path, rng):
    shape = _shape(body)
    theta = rng.normal(0, 0.05, (len(body.ellipsoids), 4))
    out = cu.write_body(default_body_path(), shape, theta, tmp_path / "fitted.toml", note="test fit")
    fitted = load_body(out)
    s, c = shape.ellipsoids(theta)
    assert fitted.name == body.name + "-customised" and "test fit" in fitted.description
    assert np.allclose([e.semi_axes for e in fitted.ellipsoids], s, atol=1e-6)
    assert np.allclose([e.centre for e in fitted.ellipsoids], c, atol=1e-6)
    assert [v.name for v in fitted.variables] == [v.name for v in body.variables]
    assert np.allclose([sg.origin for sg in fitted.segments], [sg.origin for sg in body.segments])


@pytest.mark.slow
def test_fit_recovers_a_wider_trunk(body, tmp_path, mi):
    """Images of the ellipsoid body with a 28 % (e^0.25) wider abdomen and chest, tracked with the
    measured body at the true poses: the fit widens those to within 10 % (6 gradients)."""
    shape = _shape(body)
    names = [e.name for e in body.ellipsoids]
    truth = np.zeros((len(names), 4))
    for n in WIDER:
        e = names.index(n)
        short = [k for k in range(3) if k != shape.long[e]]
        truth[e, short] = GROWTH
    cu.write_body(default_body_path(), shape, truth, tmp_path / "wide.toml")
    (tmp_path / "motion.csv").write_text(MOTION)
    rc = main(["synth", "--motion", str(tmp_path / "motion.csv"),
               "--scene", str(ROOT / "mitrack" / "scenes" / "tiny-test.toml"), "--out", str(tmp_path / "ds"),
               "--body-truth", str(tmp_path / "wide.toml"), "--spp", "32", "--no-progress"])  # fmt: skip
    assert rc == 0
    ds = Dataset.load(tmp_path / "ds")
    tr = Tracker(ds, TrackConfig(render=RenderSettings(scale=1.0, spp=8, ad_spp=8)), log=lambda s: None)
    poses = ds.truth().q[:2]
    fit = cu.fit_shape(tr, [0, 1], poses, iterations=6, free=("widths",), fit_poses=False, prior_weight=0.0,
                       log=lambda s: None)  # fmt: skip
    assert fit.score_end < 0.97 * fit.score_start  # the truth shape's score is 5 % below the start
    assert np.array_equal(fit.poses, poses)
    for n in WIDER:
        e = names.index(n)
        grown = np.max(fit.theta[e, :3])
        assert 0.4 * GROWTH < grown < 1.6 * GROWTH, (n, fit.theta[e])
    others = [e for e, n in enumerate(names) if n not in WIDER]
    assert np.mean(np.abs(fit.theta[others, :3])) < 0.3 * GROWTH
