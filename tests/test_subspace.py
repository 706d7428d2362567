"""Tests for mitrack.optimise.subspace and mitrack.track.valley (the valley step) on analytic scores."""

import numpy as np
import pytest

from mitrack.optimise.subspace import subspace_newton

STEPS = np.array([0.0025, 0.0025, 0.0025, 0.0087, 0.0087])  # m, m, m, rad, rad
IDX = np.arange(5)
LO, HI = np.full(5, -1.0), np.full(5, 1.0)
# a long valley in step units: soft along VALLEY (curvature 0.01), stiff across (1-4)
VALLEY = np.array([0.0, -0.2, 1.0, 0.4, 0.4])
VALLEY /= np.linalg.norm(VALLEY)
_Q, _ = np.linalg.qr(np.c_[VALLEY, np.random.default_rng(7).normal(size=(5, 4))])
CURV = _Q @ np.diag([0.01, 1.0, 2.0, 3.0, 4.0]) @ _Q.T  # per squared step


class Score:
    """``0.5 z^T CURV z`` with ``z = (q - qstar) / STEPS``, counting calls and points."""

    def __init__(self, qstar, noise=0.0, hole=None):
        self.qstar, self.noise, self.hole = qstar, noise, hole
        self.points = []

    def __call__(self, q, seed):
        self.points.append(np.array(q))
        z = (q - self.qstar)[IDX] / STEPS
        if self.hole is not None and np.allclose(q, self.hole):
            return float("nan")
        rng = np.random.default_rng(abs(hash((np.asarray(q).tobytes(), seed))) % 2**32)
        return float(0.5 * z @ CURV @ z + self.noise * rng.standard_normal())


def test_a_minimum_along_the_valley_is_reached_in_one_step():
    q0 = np.zeros(5)
    qstar = q0 + 6.0 * STEPS * VALLEY  # 6 steps down the valley: gradient steps crawl here
    f = Score(qstar)
    basis = np.c_[VALLEY + 0.3 * np.eye(5)[0], np.eye(5)[2]]  # spans VALLEY only approximately...
    basis = np.c_[basis, VALLEY]  # ...until VALLEY itself is in it
    r = basis.shape[1]
    res = subspace_newton(f, q0, IDX, basis, STEPS, LO, HI, 0, f0=f(q0, 0), h=2.0)
    assert res.improved and res.score < 1e-3 * f(q0, 0)
    assert np.max(np.abs((res.q - qstar) / STEPS)) < 0.05
    # the model costs 2r + r(r-1)/2 evaluations, the line search at most max_evals more
    model = 2 * r + r * (r - 1) // 2
    assert model < res.evaluations <= model + 6
    rec = res.history[-1]
    assert rec["phase"] == "subspace" and not rec["stencil"]
    # the model's Hessian (per stencil step squared) is the score's, projected
    B, _ = np.linalg.qr(basis)
    np.testing.assert_allclose(rec["eigenvalues"], np.linalg.eigvalsh(4.0 * B.T @ CURV @ B), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rec["newton"], 6.0 * VALLEY, atol=1e-6)  # in increments


def test_never_worse_and_unchanged_at_the_minimum():
    qstar = np.zeros(5)
    for noise in (0.0, 0.05):
        f = Score(qstar, noise=noise)
        f0 = f(qstar, 3)
        res = subspace_newton(f, qstar, IDX, np.eye(5)[:, :3], STEPS, LO, HI, 3, f0=f0)
        assert res.score <= f0
        if res.improved:  # noise can make a stencil point win, never a worse one
            assert res.score == f(res.q, 3)
        else:
            np.testing.assert_array_equal(res.q, qstar)


def test_a_concave_model_goes_downhill_along_the_least_curvature():
    def saddle(q, seed):  # concave in variable 0, convex in 1
        z = q[IDX] / STEPS
        return float(-0.5 * (z[0] - 0.3) ** 2 + 0.5 * z[1] ** 2 + 0.01 * np.sum(z[2:] ** 2))

    q0 = np.zeros(5)
    res = subspace_newton(saddle, q0, IDX, np.eye(5)[:, :2], STEPS, LO, HI, 0, h=1.0)
    rec = res.history[-1]
    assert rec["eigenvalues"][0] < 0 < rec["eigenvalues"][1]
    # the gradient along variable 0 is +0.3 per step at q0: downhill is its negative sense
    assert res.improved and res.q[0] < -0.5 * STEPS[0] and abs(res.q[1]) < 1e-12


def test_points_stay_within_the_bounds():
    qstar = 20.0 * STEPS * VALLEY
    f = Score(qstar)
    hi = np.full(5, 1.0)
    hi[2] = 3 * STEPS[2]  # the minimum is beyond the upper bound of variable 2
    res = subspace_newton(f, np.zeros(5), IDX, np.c_[VALLEY, np.eye(5)[1]], STEPS, LO, hi, 0, max_newton=40.0)
    pts = np.array(f.points)
    assert np.all(pts <= hi + 1e-15) and np.all(pts >= LO - 1e-15)
    assert res.improved and res.q[2] > 0.5 * hi[2]


def test_a_non_finite_stencil_score_leaves_the_best_stencil_point():
    q0 = np.zeros(5)
    qstar = 3.0 * STEPS * np.eye(5)[0]
    hole = q0 + 2.0 * STEPS * np.eye(5)[1]  # the +e_1 stencil point scores nan
    f = Score(qstar, hole=hole)
    res = subspace_newton(f, q0, IDX, np.eye(5)[:, :2], STEPS, LO, HI, 0, h=2.0)
    rec = res.history[-1]
    assert np.all(np.isnan(rec["eigenvalues"])) and rec["stencil"] and rec["step"] == 0.0
    np.testing.assert_allclose(res.q, q0 + 2.0 * STEPS * np.eye(5)[0])  # the best stencil point
    assert res.evaluations == 6  # start, 2 + 2 stencil points and one cross term: no line search
    assert res.score == pytest.approx(f(res.q, 0))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(basis=np.ones((4, 2))), r"subspace_newton\(\): basis must be a finite \(5, r >= 1\) array, got shape"),
        (dict(basis=np.c_[VALLEY, 2 * VALLEY]), r"subspace_newton\(\): basis of shape \(5, 2\) is rank-deficient"),
        (dict(basis=VALLEY, h=0.0), r"subspace_newton\(\): need h > 0.* got 0.0"),
    ],
)
def test_bad_arguments_raise_value_error_naming_function_and_value(kw, match):
    args = dict(basis=VALLEY, h=2.0)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        subspace_newton(Score(np.zeros(5)), np.zeros(5), IDX, args.pop("basis"), STEPS, LO, HI, 0, **args)


def test_valley_search_names_an_unknown_method():
    from mitrack.optimise import OptimResult
    from mitrack.track.valley import valley_search

    start = OptimResult(q=np.zeros(5), score=1.0, evaluations=0)
    with pytest.raises(ValueError, match=r"valley_search\(\): method must be 'newton' or 'lines', got 'bfgs'"):
        valley_search(None, start, IDX, STEPS, LO, HI, 0, method="bfgs")
