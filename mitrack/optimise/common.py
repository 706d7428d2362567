"""What every optimiser shares: the result type, argument checks and the counted score.

Common parameters (every optimiser in :mod:`mitrack.optimise` takes them, with these meanings):

f : callable ``f(q, seed) -> float``
    The score of a pose (smaller is better): rendered, noisy, but deterministic for a seed.
    All evaluations of one call use the same ``seed`` (common random numbers), so that
    score differences between nearby poses are not swamped by Monte Carlo noise.
q : ndarray, shape (n,)
    Full pose vector, internal units (metres, radians). Only ``q[idx]`` is changed, after
    it has been projected into ``[lower, upper]``.
idx : int ndarray, shape (m,)
    Indices of the variables being optimised.
steps : ndarray, shape (m,)
    Typical useful change of each optimised variable (its units, > 0); also the diagonal
    preconditioner between variables of different units.
lower, upper : ndarray, shape (n,)
    Bounds of every variable (e.g. from :func:`mitrack.optimise.start.bound_around`).
f0 : float, optional
    ``f(q, seed)`` if already known (saves an evaluation).

Every optimiser is monotone: its result never scores worse than the start at that seed.
Non-finite scores count as ``+inf`` (never accepted): :class:`CountedScore` sees to both the
seed and that rule, :func:`start_point` to the projected, scored start, and
:func:`check_arguments` raises a ``ValueError`` that names the function and the bad value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CountedScore", "OptimResult", "as_vector", "check_arguments", "start_point", "with_values"]


@dataclass(kw_only=True)
class OptimResult:
    """Outcome of an optimiser.

    Attributes
    ----------
    q : ndarray, shape (n,)
        Best pose found; variables outside ``idx`` are unchanged.
    score : float
        ``f(q, seed)``, never worse than the start.
    evaluations, gradient_evaluations : int
        Calls of ``f`` (the start included unless ``f0`` was given) and of the gradient.
    improved : bool
        ``score`` is strictly better than the start.
    history : list of dict
        Records with ``phase``, ``evaluations`` (cumulative), ``score`` and ``step`` (an
        increment or line-search step in units of ``steps``), plus phase-specific keys.
    inverse_hessian : ndarray, shape (m, m), optional
        The final BFGS estimate of :func:`mitrack.optimise.descent.gradient_descent`
        (variable units); None for every other optimiser and method.
    """

    q: np.ndarray
    score: float
    evaluations: int
    gradient_evaluations: int = 0
    improved: bool = False
    history: list = field(default_factory=list)
    inverse_hessian: np.ndarray | None = None


def as_vector(fname, name, a, n=None, inf_ok=False):
    """``a`` as a new flat float64 array, checked at the boundary of ``fname``.

    Parameters
    ----------
    fname, name : str
        The calling function and the argument, for the error message.
    a : array_like
        Any shape; flattened.
    n : int, optional
        Required length.
    inf_ok : bool
        Allow infinite entries (bounds); NaN is never allowed.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    ValueError
        ``"fname(): name has length k, expected n"`` or ``"fname(): name must be finite, got [...]"``.
    """
    a = np.array(a, dtype=np.float64).reshape(-1)
    if n is not None and a.size != n:
        raise ValueError(f"{fname}(): {name} has length {a.size}, expected {n}")
    if np.any(np.isnan(a)) or not (inf_ok or np.all(np.isfinite(a))):
        raise ValueError(f"{fname}(): {name} must be finite, got {a.tolist()}")
    return a


def check_arguments(fname, q, idx, lower, upper, steps=None, direction=None):
    """Validate the common arguments of an optimiser named ``fname``.

    Parameters
    ----------
    q, idx, lower, upper, steps
        As in the module docstring; ``steps`` is optional (checked > 0 when given).
    direction : array_like, shape (m,), optional
        A search direction (finite, any sign) to check instead of ``steps``.

    Returns
    -------
    q : ndarray, shape (n,)
    idx : int ndarray, shape (m,)
    lo, hi : ndarray, shape (m,)
        ``lower[idx]``, ``upper[idx]``.
    steps : ndarray, shape (m,) or None
        ``steps``, or ``direction`` when that was given.

    Raises
    ------
    ValueError
        Naming ``fname`` and the bad argument: lengths, non-finite values, repeated or
        out-of-range indices, ``lower > upper``, steps that are not positive.
    """
    q = as_vector(fname, "q", q)
    idx = np.asarray(idx) if np.size(idx) else np.zeros(0, int)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"{fname}(): idx must be a 1-D integer array, got {idx!r}")
    if idx.size and (idx.min() < 0 or idx.max() >= q.size or np.unique(idx).size != idx.size):
        raise ValueError(f"{fname}(): idx {idx.tolist()} must be distinct indices < {q.size}")
    lower = as_vector(fname, "lower", lower, q.size, inf_ok=True)
    upper = as_vector(fname, "upper", upper, q.size, inf_ok=True)
    if np.any(bad := lower > upper):
        j = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{fname}(): lower > upper for variable {j}: {lower[j]} > {upper[j]}")
    if steps is not None:
        steps = as_vector(fname, "steps", steps, idx.size)
        if np.any(steps <= 0):
            raise ValueError(f"{fname}(): steps must be > 0, got {steps.tolist()}")
    if direction is not None:
        steps = as_vector(fname, "direction", direction, idx.size)
    return q, idx, lower[idx], upper[idx], steps


class CountedScore:
    """``f`` at a fixed seed, counting its calls; a non-finite score becomes ``+inf``.

    Holding the seed fixed gives every evaluation of one optimiser call the same noise draw
    (common random numbers); mapping NaN and infinities to ``+inf`` makes a failed render
    lose every comparison instead of winning one.

    Parameters
    ----------
    f : callable ``f(q, seed) -> float``
    seed : int

    Attributes
    ----------
    n : int
        Calls so far. An optimiser that runs another one (e.g. a line search) adds that
        one's ``evaluations`` here, so ``n`` is the total cost of the call.
    """

    def __init__(self, f, seed):
        self.f, self.seed, self.n = f, seed, 0

    def __call__(self, q):
        """Score ``q`` (shape (n,)) at the fixed seed: a float, ``+inf`` if not finite."""
        self.n += 1
        v = float(self.f(q, self.seed))
        return v if np.isfinite(v) else np.inf


def with_values(q, idx, x):
    """A copy of ``q`` (shape (n,)) with ``q[idx] = x``; the caller's array is left alone."""
    out = q.copy()
    out[idx] = x
    return out


def start_point(fc, q, idx, lo, hi, f0):
    """The start of an optimiser: ``q[idx]`` projected into ``[lo, hi]``, and its score.

    Parameters
    ----------
    fc : CountedScore
    q : ndarray, shape (n,)
    idx : int ndarray, shape (m,)
    lo, hi : ndarray, shape (m,)
        Bounds of the optimised variables.
    f0 : float or None
        The caller's score of ``q``: used only if the projection did not move ``q``
        (otherwise it belongs to another point, and the start is scored again).

    Returns
    -------
    q : ndarray, shape (n,)
        The projected start (a copy).
    score : float
    """
    x = np.clip(q[idx], lo, hi)
    moved = np.any(x != q[idx])
    q = with_values(q, idx, x)
    return q, (fc(q) if f0 is None or moved else float(f0))
