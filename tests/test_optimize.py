"""Tests for the optimisers of mitrack.optimise on cheap analytic scores, some with render-like seeded noise."""

import hashlib

import numpy as np
import pytest

from mitrack import optimise as opt


def seeded_noise(q, seed, sigma):
    """Noise that, like a render, is a fixed function of (pose, seed)."""
    key = np.asarray(q, np.float64).tobytes() + int(seed).to_bytes(8, "little", signed=True)
    digest = hashlib.blake2b(key, digest_size=8).digest()
    return sigma * np.random.default_rng(int.from_bytes(digest, "little")).standard_normal()


class Counting:
    """A score with a call count and a record of the points it was asked for."""

    def __init__(self, fun):
        self.fun, self.calls, self.points = fun, 0, []

    def __call__(self, q, seed):
        self.calls += 1
        self.points.append(np.array(q))
        return self.fun(q, seed)


# Six variables as in a pelvis stage: three positions (m), three angles (rad), with a
# correlated, anisotropic quadratic score whose curvature spreads by 4 in step units.
STEPS = np.array([0.01] * 3 + [0.05] * 3)
Q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(6, 6)))
HESS = np.diag(1 / STEPS) @ (Q @ np.diag([1, 1.5, 2, 2.5, 3, 4.0]) @ Q.T) @ np.diag(1 / STEPS)
QSTAR = np.array([0.1, -0.2, 1.0, 0.3, -0.5, 0.2])
Q0 = QSTAR + STEPS * np.array([3.3, -2.1, 2.2, -3.4, 1.3, 2.7])
IDX = np.arange(6)
LO, HI = QSTAR - 1, QSTAR + 1


def bowl(q, seed=0):
    d = q - QSTAR
    return 0.5 * d @ HESS @ d


def step_error(q):
    return np.max(np.abs(q - QSTAR) / STEPS)


# ---------------------------------------------------------------------------------------------
# quadratic_refine
# ---------------------------------------------------------------------------------------------


def test_quadratic_step_finds_the_vertex_of_a_parabola():
    a, centre = np.array([3.0, 0.5, 40.0]), np.array([0.13, -0.02, 0.007])
    f = Counting(lambda q, s: float(np.sum(a * (q - centre) ** 2)) + 1.0)
    h = np.array([0.1, 0.1, 0.01])
    q0 = centre + np.array([0.07, -0.15, 0.004])  # all within max_step * h of the vertex
    r = opt.quadratic_refine(f, q0, np.arange(3), h, np.full(3, -1.0), np.full(3, 1.0), 7,
                            rounds=1)  # fmt: skip
    np.testing.assert_array_less(np.abs(r.q - centre) / h, 1e-9)
    np.testing.assert_allclose(r.vertex, centre, atol=1e-9 * h.min())
    np.testing.assert_allclose(r.curvature, 2 * a, rtol=1e-6)
    assert r.score == pytest.approx(1.0, abs=1e-12) and r.improved
    # start + 2 side points + 1 vertex per variable: the centre score is reused
    assert r.evaluations == f.calls == 1 + 3 * 3
    # an exact quadratic leaves no residual, so the pooled noise estimate is 0
    assert r.sigma_f == pytest.approx(0.0, abs=1e-12) and r.sigma_f_dof == 3
    assert [rec["phase"] for rec in r.history] == ["quadratic"] * 3


def test_quadratic_step_is_bounded_by_max_step_and_by_the_bounds():
    f = lambda q, s: float((q[0] - 1.0) ** 2)  # noqa: E731
    r = opt.quadratic_refine(f, np.array([0.0]), np.array([0]), np.array([0.1]), np.array([-2.0]),
                            np.array([2.0]), 0, rounds=1, max_step=2.0)  # fmt: skip
    assert r.q[0] == pytest.approx(0.2)  # the vertex is 10 h away: the move stops at 2 h
    assert r.vertex[0] == pytest.approx(1.0)
    f = Counting(lambda q, s: float((q[0] - 1.0) ** 2))
    r = opt.quadratic_refine(f, np.array([0.45]), np.array([0]), np.array([0.1]),
                            np.array([0.4]), np.array([0.5]), 0, rounds=3)  # fmt: skip
    assert r.q[0] == 0.5  # vertex beyond the upper bound: stop at the bound
    assert all(0.4 <= p[0] <= 0.5 for p in f.points)  # never evaluated out of bounds
    f = Counting(lambda q, s: float((q[0] - 1.0) ** 2 + q[1] ** 2))
    r = opt.quadratic_refine(f, np.array([0.0, 0.3]), np.array([0, 1]), np.array([0.1, 0.1]),
                            np.array([-1.0, 0.3]), np.array([0.0, 1.0]), 0, rounds=2)  # fmt: skip
    assert r.q.tolist() == [0.0, 0.3]  # both at a bound the score pushes against
    assert all(-1 <= p[0] <= 0 and 0.3 <= p[1] <= 1 for p in f.points)
    assert not r.improved and r.score == f(np.array([0.0, 0.3]), 0)


def test_quadratic_refine_leaves_settled_variables_alone():
    a, centre = np.array([3.0, 0.5]), np.array([0.13, -0.02])
    h = np.array([0.1, 0.1])
    q0 = centre + np.array([0.0, 0.15])  # the first variable starts at its vertex
    f = Counting(lambda q, s: float(np.sum(a * (q - centre) ** 2 + 0.4 * (q - centre) ** 3)))
    lo, hi = np.full(2, -1.0), np.full(2, 1.0)
    every = opt.quadratic_refine(f, q0, np.arange(2), h, lo, hi, 0, rounds=2)
    n_every, f.calls = f.calls, 0
    settled = opt.quadratic_refine(f, q0, np.arange(2), h, lo, hi, 0, rounds=2, settle=0.25)
    # round 2 refines only the second variable (it moved 0.15 in round 1; the first did not)
    assert [rec["var"] for rec in settled.history] == [0, 1, 1]
    assert f.calls == n_every - 3  # its two side points and its vertex in round 2
    assert settled.score <= f(q0, 0) and abs(settled.q[0] - q0[0]) < 0.25 * h[0]
    assert settled.score == pytest.approx(every.score, abs=1e-5)
    # statistics: the first variable's from round 1 (its second difference at the centre
    # is 2 a exactly: the cubic cancels), the second's from round 2
    assert settled.curvature[0] == pytest.approx(2 * a[0], rel=1e-9)
    assert settled.curvature[1] == pytest.approx(every.curvature[1], rel=1e-9)
    assert np.isfinite(settled.se).all() and np.isfinite(settled.vertex).all()
    with pytest.raises(ValueError, match=r"quadratic_refine\(\): settle must be >= 0, got -1"):
        opt.quadratic_refine(f, q0, np.arange(2), h, lo, hi, 0, settle=-1)


def test_quadratic_takes_the_best_point_where_the_score_is_concave():
    f = lambda q, s: float(-((q[0] - 0.02) ** 2))  # noqa: E731
    r = opt.quadratic_refine(f, np.array([0.0]), np.array([0]), np.array([0.1]), np.array([-1.0]),
                            np.array([1.0]), 0, rounds=1)  # fmt: skip
    assert r.q[0] == pytest.approx(-0.1) and r.curvature[0] < 0
    assert r.se[0] == np.inf and np.isnan(r.vertex[0])


def test_quadratic_curvature_and_standard_error_match_monte_carlo():
    sigma, k, xstar, h = 1e-4, 2.0, 0.31, 0.1
    f = lambda q, s: float(0.5 * k * (q[0] - xstar) ** 2 + seeded_noise(q, s, sigma))  # noqa: E731
    runs = [opt.quadratic_refine(f, np.array([xstar + 0.03]), np.array([0]), np.array([h]),
                                np.array([-1.0]), np.array([1.0]), seed, rounds=1, **kw)
            for kw in ({"sigma_f": sigma}, {}) for seed in range(200)]  # fmt: skip
    given, estimated = runs[:200], runs[200:]
    vertex = np.array([r.vertex[0] for r in given])
    final = np.array([r.q[0] for r in given])
    spread = np.std(vertex)
    assert abs(np.mean(vertex) - xstar) < 3 * spread / np.sqrt(200)  # unbiased
    se_given = np.mean([r.se[0] for r in given])
    assert 1 / 1.5 < se_given / spread < 1.5
    # the accepted point is the vertex nearly always, so its spread is the same
    assert 1 / 1.5 < se_given / np.std(final) < 1.5
    # noise estimated from the fit residual (1 dof per run): right on average
    assert 1 / 1.5 < np.sqrt(np.mean([r.sigma_f**2 for r in estimated])) / sigma < 1.5
    se_est = np.sqrt(np.mean([r.se[0] ** 2 for r in estimated]))
    assert 1 / 1.5 < se_est / spread < 1.5
    np.testing.assert_allclose([r.curvature[0] for r in given], k, rtol=0.05)
    # after shrinking rounds the reported se (last round's fit) is not an underestimate
    more = [opt.quadratic_refine(f, np.array([xstar + 0.03]), np.array([0]), np.array([h]),
                                np.array([-1.0]), np.array([1.0]), seed, rounds=3, sigma_f=sigma)
            for seed in range(200)]  # fmt: skip
    assert np.std([r.q[0] for r in more]) < 1.5 * np.mean([r.se[0] for r in more])


# ---------------------------------------------------------------------------------------------
# line_search
# ---------------------------------------------------------------------------------------------


def test_line_search_never_accepts_a_worse_score(rng):
    f = lambda q, s: bowl(q) + seeded_noise(q, s, 0.05)  # noqa: E731
    lo, hi = QSTAR - 0.05, QSTAR + 0.08
    for trial in range(300):
        q = np.clip(QSTAR + STEPS * rng.normal(size=6) * 3, lo, hi)
        d = STEPS * rng.normal(size=6)
        if trial % 2:  # half of them uphill
            g = HESS @ (q - QSTAR)
            d = d if d @ g > 0 else -d
        f0 = f(q, trial)
        r = opt.line_search(f, q, d, IDX, lo, hi, trial, f0=f0,
                           initial_step=float(rng.uniform(0.1, 5)))  # fmt: skip
        assert r.score <= f0 and r.score == f(r.q, trial)
        assert np.all(r.q >= lo) and np.all(r.q <= hi)
        if not r.improved:
            assert np.array_equal(r.q, q) and r.history[-1]["step"] == 0.0
        assert r.evaluations <= 8 + 1


def test_line_search_lands_on_the_line_minimum_of_a_quadratic():
    d = -(STEPS**2) * (HESS @ (Q0 - QSTAR))
    t_exact = -(d @ HESS @ (Q0 - QSTAR)) / (d @ HESS @ d)
    r = opt.line_search(bowl, Q0, d, IDX, LO, HI, 0, initial_step=0.3 * t_exact)
    assert r.history[-1]["step"] == pytest.approx(t_exact, rel=1e-9)
    z = opt.line_search(bowl, Q0, np.zeros(6), IDX, LO, HI, 0, f0=bowl(Q0))
    assert not z.improved and z.evaluations == 0


def test_line_search_tries_no_step_below_min_step():
    d = (STEPS**2) * (HESS @ (Q0 - QSTAR))  # uphill: every trial fails, the step shrinks
    f = Counting(bowl)
    r = opt.line_search(f, Q0, d, IDX, LO, HI, 0, f0=bowl(Q0), initial_step=1.0, max_evals=8, min_step=0.1)
    steps = [np.max(np.abs(p - Q0) / np.abs(d)) for p in f.points]
    assert not r.improved and r.evaluations == 4  # t = 1, 1/2, 1/4, 1/8; 1/16 < 0.1 is not tried
    assert min(steps) == pytest.approx(0.125)
    # a start below min_step begins at min_step
    f = Counting(bowl)
    opt.line_search(f, Q0, -d, IDX, LO, HI, 0, f0=bowl(Q0), initial_step=1e-4, min_step=0.05)
    assert np.max(np.abs(f.points[0] - Q0) / np.abs(d)) == pytest.approx(0.05)


# ---------------------------------------------------------------------------------------------
# gradient_descent and downhill_stepping
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind_scale", [(1.0, 1.0), (0.5, 2.0), (2.0, 0.5)])
def test_gradient_descent_converges_with_a_wrong_magnitude_gradient(kind_scale):
    scale = np.repeat(kind_scale, 3)  # positions and angles mis-scaled differently
    grad = lambda q, idx, s: (None, scale * (HESS @ (q - QSTAR)))  # noqa: E731
    r = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, iterations=20)
    assert step_error(r.q) < 1e-3, step_error(r.q)
    assert r.gradient_evaluations <= 15 and r.improved
    scores = [rec["score"] for rec in r.history]
    assert scores == sorted(scores, reverse=True)
    if kind_scale == (1.0, 1.0):
        assert step_error(r.q) < 1e-9 and r.gradient_evaluations <= 7  # n steps + the check


def test_a_descent_still_moving_takes_its_extra_iterations_and_a_converged_one_does_not():
    """Past ``iterations`` the descent goes on (at most ``extra_iterations`` more) only while
    its last line search lowered the score by ``extra_gain`` of its value."""
    grad = lambda q, idx, s: (None, HESS @ (q - QSTAR))  # noqa: E731
    kw = dict(method="steepest", iterations=2)
    base = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, **kw)
    more = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, extra_iterations=3, extra_gain=1e-3, **kw)
    assert base.gradient_evaluations == 2 and more.gradient_evaluations == 5  # still gaining: all 3 taken
    assert more.score < base.score
    strict = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, extra_iterations=3, extra_gain=10.0, **kw)
    assert strict.gradient_evaluations == 2 and strict.score == base.score  # no step gains 1000 %
    # the extra steps stop after the first line search that gains less than extra_gain
    full = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, method="steepest", iterations=8)
    scores = [bowl(Q0)] + [h["score"] for h in full.history]
    gains = [(a - b) / a for a, b in zip(scores, scores[1:])]
    threshold = float(np.median(gains))
    expect = 1 + next(i for i, g in enumerate(gains) if g < threshold)
    cut = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, method="steepest", iterations=1,
                              extra_iterations=7, extra_gain=threshold)  # fmt: skip
    assert 1 < expect < 8 and cut.gradient_evaluations == expect


def test_a_carried_inverse_hessian_follows_the_valley_from_the_first_step():
    grad = lambda q, idx, s: (None, HESS @ (q - QSTAR))  # noqa: E731
    coarse = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, iterations=4)
    assert coarse.inverse_hessian.shape == (6, 6)
    start = QSTAR + STEPS * np.array([-2.0, 1.5, 2.5, 1.0, -3.0, 2.0])  # the next, finer pass
    cold = opt.gradient_descent(bowl, grad, start, IDX, STEPS, LO, HI, 0, iterations=3)
    warm = opt.gradient_descent(bowl, grad, start, IDX, STEPS, LO, HI, 0, iterations=3,
                               inverse_hessian=coarse.inverse_hessian)  # fmt: skip
    assert warm.score < 0.1 * cold.score and warm.score <= bowl(start)
    with pytest.raises(ValueError, match=r"gradient_descent\(\): inverse_hessian has length 4, expected 36"):
        opt.gradient_descent(bowl, grad, start, IDX, STEPS, LO, HI, 0, inverse_hessian=np.eye(2))


def test_a_fallback_gradient_rescues_a_descent_whose_gradient_points_uphill():
    wrong = lambda q, idx, s: (None, -(HESS @ (q - QSTAR)))  # noqa: E731  (an uphill "gradient")
    right = lambda q, idx, s: (None, HESS @ (q - QSTAR))  # noqa: E731
    alone = opt.gradient_descent(bowl, wrong, Q0, IDX, STEPS, LO, HI, 0, iterations=10)
    assert not alone.improved and np.array_equal(alone.q, Q0)
    helped = opt.gradient_descent(bowl, wrong, Q0, IDX, STEPS, LO, HI, 0, iterations=10, fallback=right)
    assert helped.score < 0.5 * bowl(Q0)
    assert any(h["phase"] == "fallback" for h in helped.history)
    assert any(h.get("fallback") for h in helped.history if h["phase"] == "gradient")
    scores = [h["score"] for h in helped.history]
    assert scores == sorted(scores, reverse=True)  # still monotone


def test_gradient_descent_with_finite_differences_and_noise_is_monotone():
    f = lambda q, s: bowl(q) + seeded_noise(q, s, 1e-4)  # noqa: E731
    grad = lambda q, idx, s: (None, opt.fd_gradient(f, q, idx, 0.1 * STEPS, s))  # noqa: E731
    for method in ("bfgs", "cg", "steepest"):
        r = opt.gradient_descent(f, grad, Q0, IDX, STEPS, LO, HI, 5, iterations=15, method=method)
        assert r.score <= f(Q0, 5) and r.score == f(r.q, 5)
        assert step_error(r.q) < 0.3, (method, step_error(r.q))


def test_downhill_stepping_converges_but_costs_more_than_gradients():
    ds = opt.downhill_stepping(bowl, Q0, IDX, STEPS, LO, HI, 0, levels=10)
    assert step_error(ds.q) < 1e-3
    scale = np.repeat([0.5, 2.0], 3)
    grad = lambda q, idx, s: (None, scale * (HESS @ (q - QSTAR)))  # noqa: E731
    gd = opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, iterations=12)
    qr = opt.quadratic_refine(bowl, gd.q, IDX, 0.1 * STEPS, LO, HI, 0, f0=gd.score, rounds=2)
    assert step_error(qr.q) < 1e-3
    # twice as many, even charging each gradient as 4 renders (forward + AD passes)
    assert ds.evaluations > 2 * (gd.evaluations + 4 * gd.gradient_evaluations + qr.evaluations)
    assert {rec["phase"] for rec in ds.history} == {"multi", "single", "quadratic"}
    assert ds.history[-1]["evaluations"] == ds.evaluations


def test_downhill_stepping_is_monotone_on_a_noisy_score():
    f = lambda q, s: bowl(q) + seeded_noise(q, s, 0.01)  # noqa: E731
    r = opt.downhill_stepping(f, Q0, IDX, STEPS, LO, HI, 3, levels=4)
    assert r.score <= f(Q0, 3) and r.score == f(r.q, 3)
    assert step_error(r.q) < 0.5


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


def test_extrapolate():
    p2, p1 = np.array([0.0, 1.0, -0.1]), np.array([0.5, 1.5, 0.1])
    np.testing.assert_allclose(opt.extrapolate(p2, p1), [1.0, 2.0, 0.3])
    one = opt.extrapolate(None, p1)
    np.testing.assert_array_equal(one, p1)
    one[0] = 9.0
    assert p1[0] == 0.5  # a copy, not the caller's array


def test_bound_around_intersects_with_the_global_bounds():
    q = np.array([0.0, 1.0, 0.5, 3.0])
    mc = np.array([0.1, 0.1, np.radians(8.0), 0.2])  # m, m, rad, m per field
    lo, hi = opt.bound_around(q, mc, np.array([-1.0, 0.95, 0.0, 0.0]), np.full(4, 2.0))
    np.testing.assert_allclose(lo, [-0.1, 0.95, 0.5 - np.radians(8), 1.8])
    np.testing.assert_allclose(hi, [0.1, 1.1, 0.5 + np.radians(8), 2.0])
    assert np.all(lo <= hi)  # q[3] outside the global bounds still gives a valid box
    lo, hi = opt.bound_around(q, 0.05, np.full(4, -5.0), np.full(4, 5.0))  # scalar change
    np.testing.assert_allclose(hi - lo, 0.1)


def test_fd_gradient_is_exact_on_a_quadratic_and_one_sided_at_a_bound():
    g = opt.fd_gradient(bowl, Q0, IDX, STEPS, 0)
    np.testing.assert_allclose(g, HESS @ (Q0 - QSTAR), rtol=1e-7)
    lo = Q0.copy()
    g1 = opt.fd_gradient(bowl, Q0, IDX[:1], STEPS[:1], 0, lower=lo, upper=HI)
    e = np.eye(6)[0] * STEPS[0]
    assert g1[0] == pytest.approx((bowl(Q0 + e) - bowl(Q0)) / STEPS[0])


def test_forward_fd_gradient_costs_m_plus_one_and_errs_by_half_the_curvature_step():
    f = Counting(bowl)
    g = opt.fd_gradient(f, Q0, IDX, STEPS, 0, scheme="forward")
    assert f.calls == 7  # the centre once, then one point per variable
    np.testing.assert_allclose(g, HESS @ (Q0 - QSTAR) + 0.5 * np.diag(HESS) * STEPS, rtol=1e-7)
    with pytest.raises(ValueError, match=r"fd_gradient\(\): scheme must be 'central' or 'forward', got 'back'"):
        opt.fd_gradient(bowl, Q0, IDX, STEPS, 0, scheme="back")


def wells(q, seed=0):
    """Two variables, each with a narrow global well far from a wide local one."""
    return float(sum(0.3 * (1 - np.exp(-((x - 1.0) ** 2) / 0.5)) + 1 - np.exp(-((x + 1.2) ** 2) / 0.02)
                     for x in q[:2]))  # fmt: skip


def test_grid_scan_finds_wells_that_local_search_misses_and_is_monotone():
    q0 = np.array([0.9, 1.1, 7.0])
    lo, hi = np.full(3, -2.0), np.full(3, 2.0)
    idx = np.array([0, 1])
    local = opt.downhill_stepping(wells, q0, idx, np.array([0.05, 0.05]), lo, hi, 0)
    assert np.all(local.q[:2] > 0.5)  # stepping stays in the wide, shallow well
    f = Counting(wells)
    r = opt.grid_scan(f, q0, idx, np.array([3.0, 3.0]), np.array([0.1, 0.1]), lo, hi, 0)
    np.testing.assert_allclose(r.q[:2], -1.2, atol=0.02)  # grid point, then parabola vertex
    assert r.q[2] == 7.0 and r.score < local.score and r.improved
    assert np.all(np.abs(np.array(f.points)[:, :2]) <= 2.0 + 1e-12)  # the grid stays in bounds
    assert r.evaluations == f.calls and r.history[-1]["phase"] == "scan"
    # monotone: a start at the optimum stays there, whatever the grid
    r2 = opt.grid_scan(wells, r.q, idx, np.array([1.0, 1.0]), np.array([0.3, 0.3]), lo, hi, 0, f0=r.score)
    assert r2.score <= r.score


def test_score_noise():
    f = lambda q, s: seeded_noise(q, s, 0.2)  # noqa: E731
    assert opt.score_noise(f, Q0, range(400)) == pytest.approx(0.2, rel=0.15)
    with pytest.raises(ValueError, match=r"score_noise\(\): need at least 2 seeds"):
        opt.score_noise(f, Q0, [1])


@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda: opt.quadratic_refine(bowl, Q0, IDX, STEPS[:5], LO, HI, 0),
            r"quadratic_refine\(\): steps has length 5, expected 6",
        ),
        (
            lambda: opt.quadratic_refine(bowl, Q0, IDX, -STEPS, LO, HI, 0),
            r"quadratic_refine\(\): steps must be > 0, got \[-0.01",
        ),
        (
            lambda: opt.gradient_descent(bowl, None, Q0, IDX, STEPS, HI, LO, 0),
            r"gradient_descent\(\): lower > upper for variable 0: 1.1 > -0.9",
        ),
        (
            lambda: opt.gradient_descent(bowl, None, Q0, IDX, STEPS, LO, HI, 0, method="adam"),
            r"gradient_descent\(\): method must be .* got 'adam'",
        ),
        (
            lambda: opt.line_search(bowl, Q0, np.ones(3), IDX, LO, HI, 0),
            r"line_search\(\): direction has length 3, expected 6",
        ),
        (
            lambda: opt.line_search(bowl, Q0, np.ones(6), IDX, LO, HI, 0, initial_step=0),
            r"line_search\(\): need initial_step > 0.* got 0",
        ),
        (
            lambda: opt.line_search(bowl, Q0, np.ones(6), IDX, LO, HI, 0, min_step=-1.0),
            r"line_search\(\): need min_step >= 0, got -1.0",
        ),
        (
            lambda: opt.downhill_stepping(bowl, Q0, IDX, STEPS, LO[:4], HI, 0),
            r"downhill_stepping\(\): lower has length 4, expected 6",
        ),
        (
            lambda: opt.downhill_stepping(bowl, Q0, np.array([0, 6]), STEPS[:2], LO, HI, 0),
            r"downhill_stepping\(\): idx \[0, 6\] must be distinct indices < 6",
        ),
        (lambda: opt.fd_gradient(bowl, Q0, IDX, np.zeros(6), 0), r"fd_gradient\(\): steps must be > 0, got \[0.0"),
        (lambda: opt.bound_around(Q0, -0.1, LO, HI), r"bound_around\(\): max_change must be >= 0, got \[-0.1"),
        (lambda: opt.extrapolate(np.zeros(2), np.zeros(3)), r"extrapolate\(\): prev2 has length 2, expected 3"),
        (
            lambda: opt.quadratic_refine(bowl, Q0, IDX, STEPS, LO, HI, 0, sigma_f=-1.0),
            r"quadratic_refine\(\): sigma_f must be >= 0, got -1.0",
        ),
        (
            lambda: opt.grid_scan(bowl, Q0, IDX, STEPS, np.zeros(6), LO, HI, 0),
            r"grid_scan\(\): need spacing > 0 and half_range >= 0, got \[0.0",
        ),
        (
            lambda: opt.grid_scan(bowl, Q0, IDX, STEPS[:2], STEPS, LO, HI, 0),
            r"grid_scan\(\): half_range has length 2, expected 6",
        ),
    ],
)
def test_bad_arguments_raise_value_error_naming_function_and_value(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_a_start_outside_the_bounds_is_projected_and_rescored():
    f = Counting(lambda q, s: float(q[0] ** 2 + q[1] ** 2))
    q = np.array([2.0, 0.5])  # extrapolated beyond the per-field box
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    r = opt.quadratic_refine(f, q, np.array([0]), np.array([0.1]), lo, hi, 0, f0=4.25, rounds=1)
    assert f.points[0].tolist() == [1.0, 0.5]  # the given f0 belonged to another point
    assert r.q[0] < 1.0 and r.q[1] == 0.5 and r.score == f(r.q, 0)


def test_gradient_callable_must_return_value_and_gradient():
    with pytest.raises(TypeError, match=r"gradient_descent\(\): grad must return \(value, "):
        opt.gradient_descent(bowl, lambda q, i, s: HESS @ (q - QSTAR), Q0, IDX, STEPS, LO, HI, 0)
