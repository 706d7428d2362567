"""Gradient descent, the multi-variable phase: preconditioned directions and line searches.

The loop (:func:`gradient_descent`) asks for a gradient, turns it into a direction, searches
along it (:func:`mitrack.optimise.linesearch.line_search`) and decides whether to go on, fall
back to a second gradient or stop. How a gradient becomes a direction is a small strategy,
one class per ``method``:

- :class:`Steepest` (``"steepest"``): ``d = -P g`` with the preconditioner
  ``P = diag(steps**2)``, which puts variables of different units on one scale.
- :class:`ConjugateGradient` (``"cg"``): Polak-Ribiere+ directions in the metric ``P``.
- :class:`BFGS` (``"bfgs"``): a quasi-Newton inverse Hessian learnt from gradient
  differences, started from ``P`` (or from a carried estimate).

Each strategy remembers what its rule needs of the last accepted step and forgets it when
the loop switches gradients (a pair of two gradients' values is no curvature).

The common parameters (``f(q, seed)``, ``q``, ``idx``, ``steps``, ``lower``, ``upper``,
``f0``; monotone results) are those of :mod:`mitrack.optimise.common`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .common import CountedScore, OptimResult, as_vector, check_arguments, start_point
from .linesearch import line_search

__all__ = ["BFGS", "METHODS", "ConjugateGradient", "DirectionRule", "Steepest", "gradient_descent"]


class DirectionRule:
    """How a descent turns a gradient into a search direction (base: steepest descent).

    All arrays have shape (m,) (the optimised variables) unless stated otherwise.

    Parameters
    ----------
    preconditioner : ndarray, shape (m, m)
        ``P = diag(steps**2)``: the steepest-descent metric, variable units squared per
        step.
    """

    def __init__(self, preconditioner):
        self.preconditioner = preconditioner

    @property
    def inverse_hessian(self):
        """The rule's inverse-Hessian estimate, shape (m, m); None for rules without one."""
        return None

    def direction(self, x, g, z):
        """The search direction at ``x`` from the gradient ``g`` and ``z = P @ g``.

        ``g`` has its components that push against an active bound already zeroed. A rule
        with a memory may update it here from its last accepted step.
        """
        return -z

    def initial_step(self, scale, t):
        """First trial length of a line search along this rule's direction.

        ``scale`` is ``max |d_i / steps_i|`` of the direction (the line search runs along
        ``d / scale``); ``t`` is the last accepted length, the default start.
        """
        return t

    def accepted(self, x, g, z, d, rescued):
        """Note a step from ``x`` along ``d`` that improved the score.

        ``g`` and ``z`` are the gradient and ``P @ g`` at ``x``; ``rescued`` is True when the
        loop had to take the steepest direction ``-z`` because this rule's failed.
        """

    def forget(self):
        """Drop the memory of the last step (the next gradient comes from another source)."""


class Steepest(DirectionRule):
    """Preconditioned steepest descent, ``d = -P g``: no memory, the length is the line search's."""


class ConjugateGradient(DirectionRule):
    """Polak-Ribiere+ conjugate gradients in the metric ``P``.

    ``d = -z + beta d_prev`` with ``beta = max(0, z . (g - g_prev) / (z_prev . g_prev))``;
    the clip at 0 restarts along ``-z`` when the gradients stop being conjugate.
    """

    def __init__(self, preconditioner):
        super().__init__(preconditioner)
        self._last = None  # (g, z, d) of the last accepted step

    def direction(self, x, g, z):
        if self._last is not None:
            g0, z0, d0 = self._last
            if z0 @ g0 > 0:
                return -z + max(0.0, z @ (g - g0) / (z0 @ g0)) * d0
        return -z

    def accepted(self, x, g, z, d, rescued):
        self._last = (g, z, d)

    def forget(self):
        self._last = None


class BFGS(DirectionRule):
    """BFGS directions ``d = -H g`` with ``H`` an inverse-Hessian estimate (variable units).

    ``H`` starts as ``P`` (or a carried estimate) and is scaled once to the first observed
    curvature pair, so that its step length means something: from then on the line search
    starts at the quasi-Newton step's own length. Learning the curvature from gradient
    differences also absorbs a consistent per-kind scale error of the gradient. A pair that
    noise has made non-convex (``s . y <= 0``) is skipped; a step that only the steepest
    direction could make resets ``H`` (its curvature no longer describes the score).

    Parameters
    ----------
    preconditioner : ndarray, shape (m, m)
    inverse_hessian : ndarray, shape (m, m), optional
        A start estimate, e.g. from an earlier descent of the same variables; only its shape
        matters until it is scaled.
    """

    def __init__(self, preconditioner, inverse_hessian=None):
        super().__init__(preconditioner)
        self._H = inverse_hessian
        self._scaled = False  # has H been scaled to an observed curvature pair yet?
        self._last = None  # (x, g) of the last accepted step

    @property
    def inverse_hessian(self):
        return self._H

    def update(self, s, y):
        """Fold one curvature pair in: the move ``s`` and the gradient change ``y``, shape (m,).

        After it, ``H @ y == s`` (the secant condition), unless ``s . y <= 0`` and the pair
        was skipped.
        """
        if (sy := s @ y) > 0:  # skip pairs that noise has made non-convex
            if self._H is None or not self._scaled:  # scale the first estimate to the observed curvature
                H0 = self.preconditioner if self._H is None else self._H
                self._H, self._scaled = H0 * (sy / (y @ H0 @ y)), True
            V = np.eye(s.size) - np.outer(s, y) / sy
            self._H = V @ self._H @ V.T + np.outer(s, s) / sy

    def direction(self, x, g, z):
        if self._last is not None:
            x0, g0 = self._last
            self.update(x - x0, g - g0)
        return -self._H @ g if self._H is not None else -z

    def initial_step(self, scale, t):
        # a curvature-scaled direction proposes its own length (the quasi-Newton step, in steps)
        return float(np.clip(scale, 0.05, 8.0)) if self._scaled else t

    def accepted(self, x, g, z, d, rescued):
        if rescued:  # steepest had to rescue: forget the curvature
            self._H = None
        self._last = (x, g)

    def forget(self):
        self._last = None


METHODS = {"bfgs": BFGS, "cg": ConjugateGradient, "steepest": Steepest}
"""The ``method`` names of :func:`gradient_descent` and their direction rules."""


def _direction_rule(fname, method, P, inverse_hessian):
    """The rule for ``method``; a carried ``inverse_hessian`` is checked and used by BFGS only."""
    if method not in METHODS:
        raise ValueError(f"{fname}(): method must be 'bfgs', 'cg' or 'steepest', got {method!r}")
    if method != "bfgs":
        return METHODS[method](P)
    if inverse_hessian is not None:
        inverse_hessian = as_vector(fname, "inverse_hessian", inverse_hessian, P.size).reshape(P.shape)
    return BFGS(P, inverse_hessian)


@dataclass(kw_only=True)
class _Descent:
    """What stays fixed during one descent: the score, the gradients, the variables, the rule.

    ``fc`` counts every evaluation (the line searches' included); ``lo``, ``hi`` are
    ``lower[idx]``, ``upper[idx]``.
    """

    fname: str
    f: Callable
    grad: Callable
    fallback: Callable | None
    fc: CountedScore
    rule: DirectionRule
    idx: np.ndarray
    steps: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    seed: int
    max_line_evals: int
    min_step: float

    def gradient(self, rescue, q):
        """The gradient at ``q`` (of ``fallback`` if ``rescue``) as a flat float64 array, unchecked."""
        out = (self.fallback if rescue else self.grad)(q, self.idx, self.seed)
        if not (isinstance(out, tuple) and len(out) == 2):
            raise TypeError(f"{self.fname}(): grad must return (value, gradient), got {out!r}")
        return np.asarray(out[1], dtype=np.float64).reshape(-1)

    def search(self, q, fq, d, g, z, t):
        """Line searches from ``q`` along the rule's direction ``d``, then, if that fails, ``-z``.

        ``-z`` is tried only where ``d`` is a different, downhill direction; otherwise ``-z``
        alone gets the first, full search. Every direction is scaled so that its largest
        component is one step; ``t`` is the last accepted length. The rescue gets half the
        budget: near convergence it mostly confirms a stop. Every evaluation is added to
        ``fc``.

        Returns
        -------
        ls : OptimResult or None
            The last line search (None if no direction could move).
        d : ndarray or None
            The direction that improved.
        rescued : bool
            The improving direction was the rescue ``-z``.
        """
        ls = None
        for k, dk in enumerate([d, -z] if d @ g < 0 and not np.array_equal(d, -z) else [-z]):
            if not (scale := np.max(np.abs(dk / self.steps), initial=0.0)) > 0:
                break
            t0 = self.rule.initial_step(scale, t) if k == 0 else t
            ls = line_search(self.f, q, dk / scale, self.idx, self.lower, self.upper, self.seed, f0=fq,
                             initial_step=t0, max_evals=max(2, self.max_line_evals // (1 + k)),
                             min_step=self.min_step)  # fmt: skip
            self.fc.n += ls.evaluations
            if ls.improved:
                return ls, dk, k > 0
        return ls, None, False

    def run(self, q, fq, iterations, extra_iterations, extra_gain):
        """The loop: gradients, line searches, the fallback, stopping. Returns ``(q, score, history, gradients)``."""
        hist, ngrad, t, fc, rule = [], 0, 1.0, self.fc, self.rule
        rescue = False  # the next gradient comes from ``fallback``
        gain = float("inf")  # relative score decrease of the last accepted line search
        for it in range(iterations + extra_iterations):
            if it >= iterations and not gain >= extra_gain:
                break
            g = self.gradient(rescue, q)
            ngrad += 1
            if g.size != self.idx.size or not np.all(np.isfinite(g)):
                hist.append(dict(phase="gradient", evaluations=fc.n, score=fq, step=0.0,
                                 reason=f"bad gradient {g.tolist()}"))  # fmt: skip
                break
            x = q[self.idx]
            # Components pushing against an active bound cannot move: drop them so that they
            # neither eat the step normalisation nor pollute the curvature memory.
            g = np.where(((x <= self.lo) & (g > 0)) | ((x >= self.hi) & (g < 0)), 0.0, g)
            z = rule.preconditioner @ g
            ls, d, rescued = self.search(q, fq, rule.direction(x, g, z), g, z, t)
            if ls is None or not ls.improved:
                if self.fallback is not None and not rescue:
                    rescue = True  # another gradient's direction, no curvature pair
                    rule.forget()
                    hist.append(dict(phase="fallback", evaluations=fc.n, score=fq, step=0.0))
                    continue
                hist.append(dict(phase="gradient", evaluations=fc.n, score=fq, step=0.0,
                                 reason="no improvement"))  # fmt: skip
                break
            gain = (fq - ls.score) / abs(fq) if fq else 0.0
            t, q, fq = ls.history[-1]["step"], ls.q, ls.score
            rule.accepted(x, g, z, d, rescued)
            hist.append(dict(phase="gradient", evaluations=fc.n, score=fq, step=t, fallback=rescue))
            if t < self.min_step and self.fallback is not None and not rescue:
                rescue = True  # a creeping main gradient: one step along the other
                rule.forget()
                continue
            if rescue:  # back to the main gradient; a pair of two gradients' values is no curvature
                rescue = False
                rule.forget()
            if t < self.min_step:
                hist[-1]["reason"] = "small step"
                break
        return q, fq, hist, ngrad


def gradient_descent(f, grad, q, idx, steps, lower, upper, seed, iterations=10, *, f0=None,
                     method="bfgs", max_line_evals=8, min_step=1e-3, inverse_hessian=None,
                     fallback=None, extra_iterations=0, extra_gain=1e-3):  # fmt: skip
    """Multi-variable descent along preconditioned gradient directions with line searches.

    The gradient serves as a direction only (AD magnitudes may be off by a constant factor
    per variable kind). ``method`` picks the direction rule (:data:`METHODS`); every
    direction is scaled so that ``max |d_i / steps_i| = 1`` and :func:`line_search` picks its
    length (starting from the last accepted one, or BFGS's own). When the rule's direction
    is not downhill or fails, one steepest-descent try with half the line-search budget
    follows (and the BFGS memory is reset) before giving up.

    Parameters
    ----------
    grad : callable ``grad(q, idx, seed) -> (value, gradient)``
        ``gradient`` shape (m,), score per variable unit. ``value`` is ignored: it may come
        from another render than ``f``, and acceptance must compare like with like.
    iterations : int
        Most gradient evaluations, unless the descent is still moving (``extra_iterations``).
    method : {"bfgs", "cg", "steepest"}
    max_line_evals : int
        Bracketing evaluations per line search.
    min_step : float
        Shortest move worth making, in steps (of the variable moving most): the line
        searches try no shorter one, and the descent stops after it accepts one (or, with
        a ``fallback``, tries the fallback's direction first).
    inverse_hessian : ndarray, shape (m, m), optional
        A BFGS estimate to start from (variable units), e.g. ``inverse_hessian`` of an
        earlier descent of the same variables at a coarser resolution: its directions
        follow the coupled valleys from the first step. Only its shape matters (the line
        search sets the length). Ignored by the other methods.
    fallback : callable, optional
        A second gradient ``fallback(q, idx, seed) -> (value, gradient)`` (e.g. finite
        differences behind a Dr.Jit ``grad``): where no line search along ``grad``'s
        directions improves, or its step was shorter than ``min_step``, its direction is
        tried before giving up, and the descent goes on with ``grad``. Each use is a
        ``"fallback"`` record in the history.
    extra_iterations : int
        Up to this many more while the last line search lowered the score by at least
        ``extra_gain`` of its value (a descent cut off in mid-valley, not one creeping
        along a converged one).
    extra_gain : float
        Relative score decrease of the last line search that earns one more iteration.

    Returns
    -------
    OptimResult
        A ``phase="gradient"`` record per line search (``step`` the move in steps,
        ``fallback`` whether the fallback's gradient gave it; a last record with a
        ``reason`` where the descent stopped early); ``inverse_hessian`` the final BFGS
        estimate (None for other methods).
    """
    fname = "gradient_descent"
    q, idx, lo, hi, steps = check_arguments(fname, q, idx, lower, upper, steps)
    rule = _direction_rule(fname, method, np.diag(steps**2), inverse_hessian)
    fc = CountedScore(f, seed)
    q, start = start_point(fc, q, idx, lo, hi, f0)
    descent = _Descent(fname=fname, f=f, grad=grad, fallback=fallback, fc=fc, rule=rule, idx=idx, steps=steps,
                       lower=lower, upper=upper, lo=lo, hi=hi, seed=seed, max_line_evals=max_line_evals,
                       min_step=min_step)  # fmt: skip
    q, fq, hist, ngrad = descent.run(q, start, int(iterations), max(int(extra_iterations), 0), extra_gain)
    return OptimResult(q=q, score=fq, evaluations=fc.n, gradient_evaluations=ngrad,
                       improved=fq < start, history=hist, inverse_hessian=rule.inverse_hessian)  # fmt: skip
