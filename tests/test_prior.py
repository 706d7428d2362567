"""The motion prior (mitrack.score.prior): its penalty and gradient, how an objective adds it,
how the tracker makes it per field, and what it does in a descent: it holds a combination the
score does not see at the previous field's value and leaves the ones the score sees alone."""

import math
from dataclasses import replace

import numpy as np
import pytest

from mitrack import optimise as opt
from mitrack.score.prior import PosePrior


def test_penalty_is_zero_at_the_reference_log_far_from_it_and_its_gradient_is_exact():
    ref = np.array([0.1, -0.2, 1.0])
    p = PosePrior(ref, [0, 2], [0.1, 0.2, 0.3], 0.5)
    assert p.value(ref) == 0.0
    # one scale away costs weight * log 2; the untracked variable costs nothing
    assert p.value(ref + [0.1, 5.0, 0.0]) == pytest.approx(0.5 * math.log(2))
    # ten scales away costs log(101), not 100: a far move pays little more than a near one
    assert p.value(ref + [1.0, 0, 0]) == pytest.approx(0.5 * math.log(101))
    q = ref + np.array([0.07, 0.3, -0.45])
    h = 1e-6
    fd = [(p.value(q + h * e) - p.value(q - h * e)) / (2 * h) for e in np.eye(3)]
    assert np.allclose(p.gradient(q, [0, 1, 2]), fd, rtol=1e-6, atol=1e-9)
    assert p.gradient(q, [1]).tolist() == [0.0]


@pytest.mark.parametrize(
    "args, message",
    [(([np.nan, 0], [0], [1, 1], 1.0), "ref must be finite"),
     (([0, 0], [2], [1, 1], 1.0), "outside"),
     (([0, 0], [0], [0, 1], 1.0), "scale must be > 0"),
     (([0, 0], [0], [1, 1], -1.0), "weight"),
     (([0, 0], [0], [1, 1], np.inf), "weight")],
)  # fmt: skip
def test_bad_arguments_are_errors_that_say_what(args, message):
    with pytest.raises(ValueError, match=message):
        PosePrior(*args)


def _flat_valley(q, seed=0):
    """A score that sees x0 sharply and x1 - x2 (a compensating pair) not at all."""
    return 50.0 * (q[0] - 0.3) ** 2 + 40.0 * (q[1] + q[2] - 0.2) ** 2


def _grad(f):
    def g(q, idx, seed):
        return None, opt.fd_gradient(f, q, idx, np.full(len(idx), 1e-5), seed)

    return g


def test_in_a_descent_the_prior_holds_what_the_score_cannot_see_and_nothing_else():
    ref = np.zeros(3)
    start = np.array([0.0, 0.25, 0.05])  # x1 + x2 = 0.3: off by 0.1 along the seen direction only
    idx, steps = np.arange(3), np.full(3, 0.02)
    lo, hi = ref - 1, ref + 1
    prior = PosePrior(ref, idx, np.full(3, 0.14), 1e-3)

    def with_prior(q, seed=0):
        return _flat_valley(q) + prior.value(q)

    plain = opt.gradient_descent(_flat_valley, _grad(_flat_valley), start, idx, steps, lo, hi, 0, iterations=30)
    held = opt.gradient_descent(with_prior, _grad(with_prior), start, idx, steps, lo, hi, 0, iterations=30)
    for r in (plain, held):  # the seen variables reach the score's minimum either way
        assert r.q[0] == pytest.approx(0.3, abs=2e-3)
        assert r.q[1] + r.q[2] == pytest.approx(0.2, abs=2e-3)
    # without the prior the unseen difference stays wherever the start put it ...
    assert abs(plain.q[1] - plain.q[2]) > 0.15
    # ... with it the change from the previous field is shared out: x1 = x2 = 0.1
    assert held.q[1] == pytest.approx(0.1, abs=0.01) and held.q[2] == pytest.approx(0.1, abs=0.01)


def test_an_objective_adds_its_prior_to_the_score_and_the_ad_gradient(tiny_objective):
    obj, q = tiny_objective("full", "studio_projective")
    V = obj.scene.body.variables
    idx = np.array([V.index[n] for n in ("pelvis_vertical", "somersault", "l_arm_abduction")])
    image = obj.value(q, seed=3, spp=4)
    v0, g0 = obj.gradient_ad(q, idx, seed=3, spp=4)
    ref = q.copy()
    ref[idx] += [0.05, 0.1, -0.2]
    obj.prior = PosePrior(ref, idx, np.full(len(q), 0.14), 1e-2)
    obj.forget()
    assert obj.image_value(q, seed=3, spp=4) == image
    assert obj.value(q, seed=3, spp=4) == pytest.approx(image + obj.prior.value(q), rel=1e-12)
    v1, g1 = obj.gradient_ad(q, idx, seed=3, spp=4)
    assert v1 == pytest.approx(v0 + obj.prior.value(q), rel=1e-9)
    assert np.allclose(g1, g0 + obj.prior.gradient(q, idx), rtol=1e-12, atol=0)
    assert np.all(obj.prior.gradient(q, idx) != 0)


def test_the_tracker_holds_each_field_to_the_previous_one_weighted_by_its_score():
    from types import SimpleNamespace

    from mitrack.track.config import StartSettings, TrackConfig
    from mitrack.track.tracker import Tracker

    tr = Tracker.__new__(Tracker)  # motion_prior needs only the config, the tracked set and the bounds
    tr.config = TrackConfig()
    tr.tracked = np.array([0, 2])
    tr.max_change = np.array([0.1, 0.1, math.radians(8.0)])
    prev = [SimpleNamespace(q=[1.0, 2.0, 0.3], score=0.01)]
    assert tr.motion_prior(0, []) is None  # the first field has no previous one
    p = tr.motion_prior(1, prev)
    assert p.weight == pytest.approx(tr.config.start.prior_weight * 0.01)
    assert p.ref.tolist() == [1.0, 2.0, 0.3] and p.idx.tolist() == [0, 2]
    assert p.value([1.1, 9.0, 0.3]) == pytest.approx(p.weight * math.log(2))
    assert tr.motion_prior(1, [SimpleNamespace(q=[0, 0, 0], score=float("inf"))]) is None
    tr.config = replace(tr.config, start=StartSettings(prior_weight=0.0))
    assert tr.motion_prior(1, prev) is None
