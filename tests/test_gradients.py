"""AD derivatives of the score against central finite differences (tiny scene)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from mitrack.objective import AD_RATIO_BAND, gradient_table, quantise_gradient

TOOL = Path(__file__).resolve().parent.parent / "tools" / "check_gradients.py"


def _tool():
    spec = importlib.util.spec_from_file_location("check_gradients", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["direct_projective", "studio_projective"])
def test_ad_matches_finite_differences_per_kind(mi, integrator):
    tool = _tool()
    obj, q = tool.build("full", integrator)
    rows = gradient_table(obj, q, ["pelvis_vertical", "somersault", "r_thigh_elevation"], tool.STEPS)
    assert {r["kind"] for r in rows} == {"translation", "orientation", "joint"}
    for r in rows:
        assert abs(r["fd"]) > 1e-4, r  # the perturbation is large enough to be seen
        assert np.sign(r["ad_sign"]) == np.sign(r["fd"]), r
        lo, hi = AD_RATIO_BAND[r["kind"]]
        assert lo <= r["ratio"] <= hi, r


def test_finite_difference_is_symmetric_and_seeded(mi):
    tool = _tool()
    obj, q = tool.build("full")
    i = obj.scene.body.variables.index["pelvis_vertical"]
    a = obj.gradient_fd(q, [i], 2e-3, seed=3, spp=8)
    b = obj.gradient_fd(q, [i], 2e-3, seed=3, spp=8)
    assert a[0] == b[0]  # common random numbers: same seed, same value
    assert a[0] > 0  # the perturbed pose is 2 cm too high: raising it makes things worse
    assert math.isfinite(obj.value(q, seed=1))


def test_ad_gradients_are_reproducible(mi):
    """Atomic sums make raw AD differ by ~1e-8 between runs; the quantised one does not."""
    tool = _tool()
    obj, q = tool.build("full", "studio_projective")
    V = obj.scene.body.variables
    idx = [V.index[n] for n in ("pelvis_vertical", "somersault", "l_arm_abduction")]
    a = [obj.gradient_ad(q, idx, seed=3, spp=4)[1] for _ in range(3)]
    assert np.all(a[0] != 0) and all(np.array_equal(a[0], b) for b in a[1:])


def test_outline_samples_follow_edge_spp(mi):
    """``edge_spp`` sets the outline term's samples per pixel on its own, and one sample
    per pixel gives the gradient of four (the outline is a curve, not an area)."""
    tool = _tool()
    obj4, q = tool.build("full", "studio_projective")
    obj1, _ = tool.build("full", "studio_projective", edge_spp=1)
    integ = obj1.scene.integrator("studio_projective")
    assert integ.override_spp(integ.sppp, 4, 16) == 1  # outline: edge_spp
    assert integ.override_spp(integ.sppc, 4, 16) == 4  # interior: the render's spp
    assert obj4.scene.integrator("studio_projective").override_spp(integ.sppp, 4, 16) == 4
    V = obj1.scene.body.variables
    idx = [V.index[n] for n in ("pelvis_vertical", "pelvis_ap", "somersault", "l_arm_abduction")]
    g4 = np.mean([obj4.gradient_ad(q, idx, seed=s, spp=4)[1] for s in (1, 2)], axis=0)
    g1 = np.mean([obj1.gradient_ad(q, idx, seed=s, spp=4)[1] for s in (1, 2)], axis=0)
    assert g1 @ g4 / (np.linalg.norm(g1) * np.linalg.norm(g4)) > 0.97, (g1, g4)


def test_quantise_gradient_keeps_a_direction_to_a_thousandth():
    g = np.array([3.0e-3, -1.234567e-4, 7.7e-7, 0.0])
    qg = quantise_gradient(g)
    assert np.all(np.abs(qg - g) <= 2.0**-10 * 2.0**-9)  # |g| max in [2^-9, 2^-8)
    assert qg[0] == pytest.approx(g[0], rel=1e-3) and qg[3] == 0.0
    assert np.array_equal(quantise_gradient(g * (1 + 1e-9)), qg)  # run-to-run jitter is absorbed
    assert np.array_equal(quantise_gradient(np.zeros(3)), np.zeros(3))
