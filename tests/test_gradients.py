"""AD derivatives of the score against central finite differences (tiny scene)."""

import math

import numpy as np
import pytest

from mitrack.score.gradcheck import AD_RATIO_BAND, tiny_gradient_table, tiny_objective
from mitrack.score.objective import GRADIENT_QUANTUM_BITS, quantise_gradient


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["direct_projective", "studio_projective"])
def test_ad_matches_finite_differences_per_kind(mi, integrator):
    rows = tiny_gradient_table("full", integrator, ["pelvis_vertical", "somersault", "r_thigh_elevation"])
    assert {r["kind"] for r in rows} == {"translation", "orientation", "joint"}
    for r in rows:
        assert abs(r["fd"]) > 1e-4, r  # the perturbation is large enough to be seen
        assert np.sign(r["ad_sign"]) == np.sign(r["fd"]), r
        lo, hi = AD_RATIO_BAND[r["kind"]]
        assert lo <= r["ratio"] <= hi, r


def test_finite_difference_is_symmetric_and_seeded(mi):
    obj, q = tiny_objective("full")
    i = obj.scene.body.variables.index["pelvis_vertical"]
    a = obj.gradient_fd(q, [i], 2e-3, seed=3, spp=8)
    b = obj.gradient_fd(q, [i], 2e-3, seed=3, spp=8)
    assert a[0] == b[0]  # common random numbers: same seed, same value
    assert a[0] > 0  # the perturbed pose is 2 cm too high: raising it makes things worse
    assert math.isfinite(obj.value(q, seed=1))


def test_ad_gradients_are_reproducible(mi):
    """Atomic sums make raw AD differ by 1e-8 to 1e-7 between runs; the quantised one does not."""
    obj, q = tiny_objective("full", "studio_projective")
    V = obj.scene.body.variables
    idx = [V.index[n] for n in ("pelvis_vertical", "somersault", "l_arm_abduction")]
    a = [obj.gradient_ad(q, idx, seed=3, spp=4)[1] for _ in range(3)]
    assert np.all(a[0] != 0) and all(np.array_equal(a[0], b) for b in a[1:])


def test_outline_samples_follow_edge_spp(mi):
    """``edge_spp`` sets the outline term's samples per pixel on its own, and one sample
    per pixel gives the gradient of four (the outline is a curve, not an area)."""
    obj4, q = tiny_objective("full", "studio_projective")
    obj1, _ = tiny_objective("full", "studio_projective", edge_spp=1)
    integ = obj1.scene.integrator("studio_projective")
    assert integ.override_spp(integ.sppp, 4, 16) == 1  # outline: edge_spp
    assert integ.override_spp(integ.sppc, 4, 16) == 4  # interior: the render's spp
    assert obj4.scene.integrator("studio_projective").override_spp(integ.sppp, 4, 16) == 4
    V = obj1.scene.body.variables
    idx = [V.index[n] for n in ("pelvis_vertical", "pelvis_ap", "somersault", "l_arm_abduction")]
    g4 = np.mean([obj4.gradient_ad(q, idx, seed=s, spp=4)[1] for s in (1, 2)], axis=0)
    g1 = np.mean([obj1.gradient_ad(q, idx, seed=s, spp=4)[1] for s in (1, 2)], axis=0)
    assert g1 @ g4 / (np.linalg.norm(g1) * np.linalg.norm(g4)) > 0.97, (g1, g4)


def test_quantise_gradient_keeps_a_direction_to_its_quantum():
    g = np.array([3.0e-3, -1.234567e-4, 7.7e-7, 0.0])
    qg = quantise_gradient(g)
    bits = GRADIENT_QUANTUM_BITS
    assert np.all(np.abs(qg - g) <= 0.5 * 2.0**-bits * 2.0**-9)  # |g| max in [2^-9, 2^-8)
    assert qg[0] == pytest.approx(g[0], rel=2.0**-bits) and qg[3] == 0.0
    assert not np.array_equal(qg, g) and 2.0**-bits <= 1e-2  # rounded, to under 1 % of the largest
    assert np.array_equal(quantise_gradient(g * (1 + 1e-9)), qg)  # run-to-run jitter is absorbed
    assert np.array_equal(quantise_gradient(np.zeros(3)), np.zeros(3))


def test_window_gradient_without_films_is_the_film_gradient(mi):
    """The window score's AD gradient from pixel lists and outline samples
    (:mod:`mitrack.score.windowgrad`) estimates what Mitsuba's film gradient does, and agrees in
    sign and scale with central finite differences."""
    from mitrack.body.model import default_body_path, load_body
    from mitrack.io.toml import scenes_dir
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene, load_scene
    from mitrack.score.difference import ScoreSettings
    from mitrack.score.objective import Objective

    body = load_body(default_body_path())
    spec = load_scene(scenes_dir() / "tiny-test.toml").with_render(ad_integrator="studio_projective", edge_spp=1)
    scene = Scene(spec, body, scale=1.0)
    V = body.variables
    pose = {"pelvis_vertical": 1.1, "somersault": 20, "twist": 30, "l_arm_abduction": 100}
    scene.set_pose(V.pack(pose, display=True))
    r = Renderer(scene)
    targets = [r.image(c, spp=64, seed=4, integrator="studio") for c in range(len(spec.cameras))]
    windows = [np.ones_like(r.mask(c)) for c in range(len(spec.cameras))]
    q = V.pack({**pose, "pelvis_vertical": 1.12, "somersault": 23, "l_arm_abduction": 95}, display=True)
    idx = V.indices(["pelvis_vertical", "somersault", "l_arm_abduction"])
    settings = ScoreSettings(w_rgb=1.0, w_norm=0.0, region="window")
    objs = [Objective(scene, targets, settings, spp=8, windows=windows, integrator="studio", window_pixels=wp)
            for wp in (True, False)]  # fmt: skip
    assert objs[0].filmless() and not objs[1].filmless()
    pix, film = (np.array([o.gradient_ad(q, idx, seed=s, spp=8)[1] for s in range(6)]) for o in objs)
    assert objs[0].renders == objs[1].renders == 6 * len(spec.cameras)  # one render per camera, counted alike
    se = np.sqrt((pix.var(0) + film.var(0)) / 6)
    assert np.all(np.abs(pix.mean(0) - film.mean(0)) <= 3 * se + 0.1 * np.abs(film.mean(0)))
    steps = np.array([0.004, math.radians(0.5), math.radians(0.5)])
    fd = objs[0].gradient_fd(q, idx, steps, seed=5, spp=64)
    for k, i in enumerate(idx):  # the floor's cast shadow, whose motion AD leaves out, lowers the height's ratio
        lo, hi = AD_RATIO_BAND[V.variables[i].kind]
        assert lo <= pix.mean(0)[k] / fd[k] <= hi, (V.variables[i].name, pix.mean(0)[k], fd[k])
