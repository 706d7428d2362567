"""AD derivatives of the score against central finite differences (tiny scene)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from mitrack.objective import AD_RATIO_BAND, gradient_table

TOOL = Path(__file__).resolve().parent.parent / "tools" / "check_gradients.py"


def _tool():
    spec = importlib.util.spec_from_file_location("check_gradients", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_ad_matches_finite_differences_per_kind(mi):
    tool = _tool()
    obj, q = tool.build("full")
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
