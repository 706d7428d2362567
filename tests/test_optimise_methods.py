"""The direction rules of mitrack.optimise.gradient_descent (BFGS, conjugate gradients, steepest
descent), each on its own and through the descent, on a quadratic with coupled variables."""

import numpy as np
import pytest

from mitrack import optimise as opt

# Six variables of two units (m, rad) whose score couples them all: the Hessian's eigenvectors
# are rotated away from the axes, with curvatures spread by 40 in step units.
STEPS = np.array([0.01] * 3 + [0.05] * 3)
_R, _ = np.linalg.qr(np.random.default_rng(11).normal(size=(6, 6)))
HESS = np.diag(1 / STEPS) @ (_R @ np.diag([1.0, 2.0, 4.0, 8.0, 16.0, 40.0]) @ _R.T) @ np.diag(1 / STEPS)
QSTAR = np.array([0.1, -0.2, 1.0, 0.3, -0.5, 0.2])
Q0 = QSTAR + STEPS * np.array([3.3, -2.1, 2.2, -3.4, 1.3, 2.7])
IDX = np.arange(6)
LO, HI = QSTAR - 1, QSTAR + 1
P = np.diag(STEPS**2)


def bowl(q, seed=0):
    d = q - QSTAR
    return 0.5 * d @ HESS @ d


def grad(q, idx, seed):
    return None, (HESS @ (q - QSTAR))[idx]


def step_error(q):
    return np.max(np.abs(q - QSTAR) / STEPS)


def descend(method, iterations=40, **kw):
    return opt.gradient_descent(bowl, grad, Q0, IDX, STEPS, LO, HI, 0, iterations=iterations, method=method, **kw)


def test_methods_name_their_rules():
    assert opt.METHODS == {"bfgs": opt.BFGS, "cg": opt.ConjugateGradient, "steepest": opt.Steepest}
    assert all(issubclass(rule, opt.DirectionRule) for rule in opt.METHODS.values())


@pytest.mark.parametrize("method", ["bfgs", "cg"])
def test_bfgs_and_cg_reach_the_minimum_of_a_coupled_quadratic_in_m_gradients(method):
    """Both learn the coupling: on a quadratic they end at the minimum after one step per
    variable (the line search's parabola is exact there), where steepest descent zig-zags."""
    r = descend(method)
    steepest = descend("steepest")
    assert step_error(r.q) < 1e-9 and r.gradient_evaluations <= IDX.size + 1  # m steps + the check
    assert r.history[-1]["reason"] == "no improvement"  # nothing left to gain, not out of iterations
    assert steepest.gradient_evaluations > r.gradient_evaluations
    assert step_error(steepest.q) > 1e3 * step_error(r.q) + 1e-4
    # after the same number of gradients, steepest descent is still far away
    same = descend("steepest", iterations=IDX.size)
    assert step_error(same.q) > 1e-2
    assert r.inverse_hessian is None if method == "cg" else r.inverse_hessian.shape == (6, 6)


@pytest.mark.parametrize("method", ["bfgs", "cg", "steepest"])
def test_every_method_is_monotone_and_records_each_line_search(method):
    r = descend(method, iterations=8)
    scores = [bowl(Q0)] + [h["score"] for h in r.history]
    assert all(b <= a for a, b in zip(scores, scores[1:]))
    assert {h["phase"] for h in r.history} == {"gradient"}
    assert all(set(h) >= {"phase", "evaluations", "score", "step"} for h in r.history)
    assert r.history[-1]["evaluations"] == r.evaluations and r.score == bowl(r.q)


def test_a_carried_exact_inverse_hessian_gives_the_newton_step_at_once():
    start = QSTAR + STEPS * np.array([-2.0, 1.5, 2.5, 1.0, -3.0, 2.0])
    r = opt.gradient_descent(bowl, grad, start, IDX, STEPS, LO, HI, 0, iterations=5,
                             inverse_hessian=np.linalg.inv(HESS))  # fmt: skip
    assert r.history[0]["score"] < 1e-20 * bowl(start)  # the first line search lands on the minimum
    assert r.gradient_evaluations == 2  # that step, then the gradient that confirms the stop
    cold = opt.gradient_descent(bowl, grad, start, IDX, STEPS, LO, HI, 0, iterations=5)
    assert cold.history[0]["score"] > 1e3 * r.history[0]["score"]


@pytest.mark.parametrize("method", ["cg", "steepest"])
def test_other_methods_ignore_a_carried_inverse_hessian(method):
    plain = descend(method, iterations=4)
    carried = descend(method, iterations=4, inverse_hessian=np.eye(2))  # not even its shape is checked
    assert carried.inverse_hessian is None
    assert np.array_equal(carried.q, plain.q) and carried.history == plain.history


def test_steepest_is_the_preconditioned_gradient_and_has_no_memory():
    rule = opt.Steepest(P)
    g = HESS @ (Q0 - QSTAR)
    z = P @ g
    np.testing.assert_array_equal(rule.direction(Q0, g, z), -z)
    rule.accepted(Q0, g, z, -z, rescued=False)
    np.testing.assert_array_equal(rule.direction(Q0, g, z), -z)
    assert rule.inverse_hessian is None and rule.initial_step(3.0, 0.25) == 0.25


def test_bfgs_update_meets_the_secant_condition_and_skips_non_convex_pairs():
    rule = opt.BFGS(P)
    s = STEPS * np.array([1.0, -0.5, 0.3, 0.2, 0.1, -1.0])
    rule.update(s, -(HESS @ s))  # s . y < 0: noise, not curvature
    assert rule.inverse_hessian is None and rule.initial_step(3.0, 0.25) == 0.25
    rule.update(s, HESS @ s)
    np.testing.assert_allclose(rule.inverse_hessian @ (HESS @ s), s, rtol=1e-12, atol=1e-15)
    s2 = STEPS * np.array([0.2, 1.0, -0.4, 0.5, -0.3, 0.1])
    rule.update(s2, HESS @ s2)
    np.testing.assert_allclose(rule.inverse_hessian @ (HESS @ s2), s2, rtol=1e-12, atol=1e-15)
    H = rule.inverse_hessian
    np.testing.assert_allclose(H, H.T, rtol=1e-12, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(H) > 0)
    # once scaled to a curvature, the quasi-Newton step proposes its own length (clipped)
    assert rule.initial_step(3.0, 0.25) == 3.0 and rule.initial_step(100.0, 0.25) == 8.0


def test_bfgs_learns_from_its_accepted_steps_and_a_steepest_rescue_resets_it():
    rule = opt.BFGS(P)
    x0 = Q0.copy()
    g0 = HESS @ (x0 - QSTAR)
    d0 = rule.direction(x0, g0, P @ g0)
    np.testing.assert_array_equal(d0, -(P @ g0))  # no curvature yet: steepest descent
    x1 = x0 + 0.1 * d0
    rule.accepted(x0, g0, P @ g0, d0, rescued=False)
    g1 = HESS @ (x1 - QSTAR)
    d1 = rule.direction(x1, g1, P @ g1)  # folds (x1 - x0, g1 - g0) in first
    np.testing.assert_allclose(rule.inverse_hessian @ (g1 - g0), x1 - x0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(d1, -(rule.inverse_hessian @ g1))
    rule.accepted(x1, g1, P @ g1, -(P @ g1), rescued=True)
    assert rule.inverse_hessian is None
    rule.forget()  # the next gradient is another source's: no pair is formed with it
    g2 = 3.0 * g1
    np.testing.assert_array_equal(rule.direction(x1 + 0.01, g2, P @ g2), -(P @ g2))
    assert rule.inverse_hessian is None


def test_conjugate_gradient_directions_are_conjugate_after_an_exact_line_search():
    rule = opt.ConjugateGradient(P)
    x0 = Q0.copy()
    g0 = HESS @ (x0 - QSTAR)
    z0 = P @ g0
    d0 = rule.direction(x0, g0, z0)
    np.testing.assert_array_equal(d0, -z0)
    x1 = x0 - (g0 @ d0) / (d0 @ HESS @ d0) * d0  # the line minimum along d0
    rule.accepted(x0, g0, z0, d0, rescued=False)
    g1 = HESS @ (x1 - QSTAR)
    d1 = rule.direction(x1, g1, P @ g1)
    assert abs(d1 @ HESS @ d0) < 1e-9 * np.sqrt((d1 @ HESS @ d1) * (d0 @ HESS @ d0))
    assert not np.allclose(d1, -(P @ g1))
    rule.forget()
    np.testing.assert_array_equal(rule.direction(x1, g1, P @ g1), -(P @ g1))
    assert rule.inverse_hessian is None


def test_gradient_and_fallback_are_asked_at_the_descents_seed():
    """One seed for every score and gradient of a descent (common random numbers)."""
    seeds = []

    def uphill(q, idx, s):  # fails every line search, so the fallback is asked too
        seeds.append(("grad", s))
        return None, -grad(q, idx, s)[1]

    def right(q, idx, s):
        seeds.append(("fallback", s))
        return grad(q, idx, s)

    def f(q, s):
        seeds.append(("f", s))
        return bowl(q)

    r = opt.gradient_descent(f, uphill, Q0, IDX, STEPS, LO, HI, 11, iterations=6, fallback=right)
    assert r.improved and {kind for kind, _ in seeds} == {"f", "grad", "fallback"}
    assert {s for _, s in seeds} == {11}
