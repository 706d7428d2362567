"""Pose optimisers: line search and gradient descent (the multi-variable phase).

Common parameters (every function below takes them, with these meanings):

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
    Bounds of every variable (e.g. from :func:`bound_around`).
f0 : float, optional
    ``f(q, seed)`` if already known (saves an evaluation).

Every optimiser is monotone: its result never scores worse than the start at that seed.
Non-finite scores count as ``+inf`` (never accepted). The final phase, per-variable
quadratic refinement, is :mod:`mitrack.optimise.refine`; the derivative-free searches (the paper's
downhill stepping, grid scans) are in :mod:`mitrack.optimise.search`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MAX_ANGLE_CHANGE = np.radians(8.0)  # rad per field: the paper's bound
MAX_POSITION_CHANGE = 0.1  # m per field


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
    """

    q: np.ndarray
    score: float
    evaluations: int
    gradient_evaluations: int = 0
    improved: bool = False
    history: list = field(default_factory=list)
    inverse_hessian: np.ndarray | None = None


# ---------------------------------------------------------------------------------------------
# Validation and evaluation plumbing
# ---------------------------------------------------------------------------------------------


def _vec(fname, name, a, n=None, inf_ok=False):
    a = np.array(a, dtype=np.float64).reshape(-1)
    if n is not None and a.size != n:
        raise ValueError(f"{fname}(): {name} has length {a.size}, expected {n}")
    if np.any(np.isnan(a)) or not (inf_ok or np.all(np.isfinite(a))):
        raise ValueError(f"{fname}(): {name} must be finite, got {a.tolist()}")
    return a


def _check(fname, q, idx, lower, upper, steps=None, direction=None):
    """Validate the common arguments; return (q, idx, lo[idx], hi[idx], steps)."""
    q = _vec(fname, "q", q)
    idx = np.asarray(idx) if np.size(idx) else np.zeros(0, int)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"{fname}(): idx must be a 1-D integer array, got {idx!r}")
    if idx.size and (idx.min() < 0 or idx.max() >= q.size or np.unique(idx).size != idx.size):
        raise ValueError(f"{fname}(): idx {idx.tolist()} must be distinct indices < {q.size}")
    lower = _vec(fname, "lower", lower, q.size, inf_ok=True)
    upper = _vec(fname, "upper", upper, q.size, inf_ok=True)
    if np.any(bad := lower > upper):
        j = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{fname}(): lower > upper for variable {j}: {lower[j]} > {upper[j]}")
    if steps is not None:
        steps = _vec(fname, "steps", steps, idx.size)
        if np.any(steps <= 0):
            raise ValueError(f"{fname}(): steps must be > 0, got {steps.tolist()}")
    if direction is not None:
        steps = _vec(fname, "direction", direction, idx.size)
    return q, idx, lower[idx], upper[idx], steps


def _start(fc, q, idx, lo, hi, f0):
    """Project q[idx] into the bounds; score it unless f0 is known for that very point."""
    x = np.clip(q[idx], lo, hi)
    moved = np.any(x != q[idx])
    q = _with(q, idx, x)
    return q, (fc(q) if f0 is None or moved else float(f0))


class _Counted:
    """``f`` at a fixed seed, counting calls; non-finite scores become +inf so never win."""

    def __init__(self, f, seed):
        self.f, self.seed, self.n = f, seed, 0

    def __call__(self, q):
        self.n += 1
        v = float(self.f(q, self.seed))
        return v if np.isfinite(v) else np.inf


def _with(q, idx, x):
    out = q.copy()
    out[idx] = x
    return out


# ---------------------------------------------------------------------------------------------
# Start estimates, per-field bounds, finite differences, noise
# ---------------------------------------------------------------------------------------------


def extrapolate(prev2, prev1):
    """Start pose of a field: ``2 * prev1 - prev2``, shape (n,), internal units.

    ``prev2``, ``prev1`` are the results of the fields two and one before (shape (n,)); with
    ``prev2`` None (the second field) a copy of ``prev1`` is returned. Angles are unwrapped
    variables, so nothing wraps.
    """
    p1 = _vec("extrapolate", "prev1", prev1)
    return p1 if prev2 is None else 2.0 * p1 - _vec("extrapolate", "prev2", prev2, p1.size)


def bound_around(q_prev, max_change, lower, upper):
    """Per-field bounds: each variable within ``max_change`` of the previous field's value.

    Parameters
    ----------
    q_prev : ndarray, shape (n,)
        Previous field's pose; projected into the global bounds first, so the box is never
        empty.
    max_change : float or ndarray, shape (n,)
        Largest change per variable (internal units, >= 0), e.g. :data:`MAX_ANGLE_CHANGE`
        (8 deg) for angles, :data:`MAX_POSITION_CHANGE` (0.1 m) for positions.
    lower, upper : ndarray, shape (n,)
        Global bounds.

    Returns
    -------
    lo, hi : ndarray, shape (n,)
        ``max(q_prev - max_change, lower)``, ``min(q_prev + max_change, upper)``.
    """
    q = _vec("bound_around", "q_prev", q_prev)
    mc = np.broadcast_to(_vec("bound_around", "max_change", max_change), q.shape)
    if np.any(mc < 0):
        raise ValueError(f"bound_around(): max_change must be >= 0, got {mc.tolist()}")
    q, _, lower, upper, _ = _check("bound_around", q, np.arange(q.size), lower, upper)
    q = np.clip(q, lower, upper)
    return np.maximum(q - mc, lower), np.minimum(q + mc, upper)


def fd_gradient(f, q, idx, steps, seed, lower=None, upper=None, *, scheme="central"):
    """Finite-difference gradient at a common seed, shape (m,), score per variable unit.

    ``steps`` are the increments h. ``scheme="central"`` costs 2 m evaluations; near a
    bound (default: none) the difference becomes one-sided over the actual spacing.
    ``"forward"`` costs m + 1 (the centre once; one that ``f`` caches costs nothing), with
    an error of order h in the gradient: enough for a search direction whose final
    accuracy comes from the quadratic refinement. As the ``grad`` of
    :func:`gradient_descent`: ``lambda q, i, s: (None, fd_gradient(f, q, i, h, s))``.
    """
    if scheme not in ("central", "forward"):
        raise ValueError(f"fd_gradient(): scheme must be 'central' or 'forward', got {scheme!r}")
    lower = np.full(np.size(q), -np.inf) if lower is None else lower
    upper = np.full(np.size(q), np.inf) if upper is None else upper
    q, idx, lo, hi, steps = _check("fd_gradient", q, idx, lower, upper, steps)
    q = _with(q, idx, np.clip(q[idx], lo, hi))
    g = np.zeros(idx.size)
    f0 = f(q, seed) if scheme == "forward" else None
    for k, j in enumerate(idx):
        if scheme == "forward":
            x = q[j] + steps[k] if q[j] + steps[k] <= hi[k] else q[j] - steps[k]
            if lo[k] <= x <= hi[k] and x != q[j]:
                g[k] = (f(_with(q, [j], x), seed) - f0) / (x - q[j])
            continue
        xm, xp = max(q[j] - steps[k], lo[k]), min(q[j] + steps[k], hi[k])
        if xp > xm:  # a fixed variable keeps a zero gradient
            g[k] = (f(_with(q, [j], xp), seed) - f(_with(q, [j], xm), seed)) / (xp - xm)
    return g


# ---------------------------------------------------------------------------------------------
# Line search along a direction
# ---------------------------------------------------------------------------------------------


def _parabola_vertex(t, v):
    """Vertex of the parabola through three (t, v) samples, the middle one lowest."""
    (a, b, c), (fa, fb, fc) = t, v
    den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
    return b - 0.5 * ((b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)) / den if den else b


def line_search(f, q, direction, idx, lower, upper, seed, f0=None, initial_step=1.0, *,
                grow=2.0, shrink=0.5, max_evals=8, parabolic=True, min_step=0.0):  # fmt: skip
    """Monotone expanding/backtracking search along a projected direction.

    Trial points are ``clip(q[idx] + t * d, lower, upper)`` where ``d`` is ``direction``
    (shape (m,), variable units per unit ``t``) without the components that push against an
    active bound (they would only be clipped). From ``t = initial_step`` the step grows by
    ``grow`` while the score improves, else shrinks by ``shrink`` until it improves
    (``max_evals`` evaluations at most, and never below ``min_step``: a move too short to
    matter, which at a noisy score mostly fits the noise); then one parabolic-interpolation
    step through the best sample and its neighbours in ``t`` (``t = 0`` included), if
    ``parabolic``.

    Returns
    -------
    OptimResult
        ``history[-1]["step"]`` is the accepted ``t``: 0 if nothing improved, and then ``q``
        comes back unchanged with ``improved`` False.
    """
    fname = "line_search"
    q, idx, lo, hi, d = _check(fname, q, idx, lower, upper, direction=direction)
    if not (initial_step > 0 and 0 < shrink < 1 and grow > 1 and max_evals >= 1):
        raise ValueError(f"{fname}(): need initial_step > 0, 0 < shrink < 1, grow > 1, max_evals"
                         f" >= 1; got {initial_step}, {shrink}, {grow}, {max_evals}")  # fmt: skip
    if not min_step >= 0:
        raise ValueError(f"{fname}(): need min_step >= 0, got {min_step}")
    fc = _Counted(f, seed)
    q, f0 = _start(fc, q, idx, lo, hi, f0)
    n0, x0 = fc.n, q[idx]
    d = np.where(((x0 <= lo) & (d < 0)) | ((x0 >= hi) & (d > 0)), 0.0, d)
    samples = {0.0: f0}

    def point(t):
        return np.clip(x0 + t * d, lo, hi)

    def trial(t):
        samples[t] = fc(_with(q, idx, point(t)))
        return samples[t]

    if np.any(d != 0):
        t = max(float(initial_step), min_step)
        if trial(t) < f0:  # expand while it keeps improving (and is not clipped still)
            while fc.n - n0 < max_evals and np.any(point(t * grow) != point(t)):
                if trial(t * grow) >= samples[t]:
                    break
                t *= grow
        else:
            while fc.n - n0 < max_evals and t * shrink >= min_step:
                t *= shrink
                if trial(t) < f0:
                    break
        ts = sorted(samples)
        b = int(np.argmin([samples[s] for s in ts]))
        if parabolic and 0 < b < len(ts) - 1:  # bracketed: interpolate once
            tv = _parabola_vertex(ts[b - 1 : b + 2], [samples[s] for s in ts[b - 1 : b + 2]])
            if ts[b - 1] < tv < ts[b + 1] and abs(tv - ts[b]) > 1e-9 * ts[b]:
                trial(tv)
    t_best = min(samples, key=lambda s: (samples[s], abs(s)))
    improved = samples[t_best] < f0
    t_best = t_best if improved else 0.0
    score = samples[t_best]
    hist = [dict(phase="line", evaluations=fc.n, score=score, step=t_best)]
    return OptimResult(q=_with(q, idx, point(t_best)) if improved else q, score=score,
                       evaluations=fc.n, improved=bool(improved), history=hist)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Multi-variable phase: preconditioned gradient directions + line search
# ---------------------------------------------------------------------------------------------


def gradient_descent(f, grad, q, idx, steps, lower, upper, seed, iterations=10, *, f0=None,
                     method="bfgs", max_line_evals=8, min_step=1e-3, inverse_hessian=None,
                     fallback=None, extra_iterations=0, extra_gain=1e-3, reseeds=0):  # fmt: skip
    """Multi-variable descent along preconditioned gradient directions with line searches.

    The gradient serves as a direction only (AD magnitudes may be off by a factor 0.5-2
    per variable kind). Steepest descent uses ``d_i = -g_i * steps_i**2``; every direction
    is scaled so that ``max |d_i / steps_i| = 1`` and :func:`line_search` picks its length
    (starting from the last accepted one). ``"bfgs"`` starts from that preconditioner and
    learns the curvature from gradient differences, which also absorbs a consistent
    per-kind scale error of the gradient; ``"cg"`` uses Polak-Ribiere+ directions. When
    such a direction is not downhill or fails, one steepest-descent try with half the
    line-search budget follows (and the BFGS memory is reset) before giving up.

    Parameters
    ----------
    grad : callable ``grad(q, idx, seed) -> (value, gradient)``
        ``gradient`` shape (m,), score per variable unit. ``value`` is ignored: it may come
        from another render than ``f``, and acceptance must compare like with like.
    iterations : int
        Most gradient evaluations, unless the descent is still moving (``extra_iterations``).
    extra_iterations : int
        Up to this many more while the last line search lowered the score by at least
        ``extra_gain`` of its value (a descent cut off in mid-valley, not one creeping
        along a converged one).
    extra_gain : float
        Relative score decrease of the last line search that earns one more iteration.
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
        search sets the length).
    fallback : callable, optional
        A second gradient ``fallback(q, idx, seed) -> (value, gradient)`` (e.g. finite
        differences behind a Dr.Jit ``grad``): where no line search along ``grad``'s
        directions improves, its direction is tried before giving up, and the descent
        goes on with ``grad``. Each use is a ``"fallback"`` record in the history.
    reseeds : int
        Where no line search along ``grad``'s directions improves, ``grad`` is asked again
        at a fresh seed (``seed + 7919 k``, ``k`` = 1, 2, ...) before the ``fallback`` or
        the stop, up to this many times per descent (a ``"reseed"`` record each); the
        line searches keep ``seed``. For a Monte Carlo gradient whose noise has a heavy
        tail near the minimum, where the true gradient is small: one seed's direction can
        point uphill while the next one's does not.

    Returns
    -------
    OptimResult
        A ``phase="gradient"`` record per line search, ``step`` the move in steps;
        ``inverse_hessian`` the final BFGS estimate (None for other methods).
    """
    fname = "gradient_descent"
    q, idx, lo, hi, steps = _check(fname, q, idx, lower, upper, steps)
    if method not in ("bfgs", "cg", "steepest"):
        raise ValueError(f"{fname}(): method must be 'bfgs', 'cg' or 'steepest', got {method!r}")
    fc = _Counted(f, seed)
    q, fq = _start(fc, q, idx, lo, hi, f0)
    start = fq
    hist, ngrad, t, P = [], 0, 1.0, np.diag(steps**2)
    Hinv = prev = None  # BFGS inverse-Hessian estimate; (x, g, z, d) of the last step
    if inverse_hessian is not None and method == "bfgs":
        Hinv = _vec(fname, "inverse_hessian", inverse_hessian, idx.size**2).reshape(idx.size, idx.size)
    rescue = False  # the next gradient comes from ``fallback``
    reseeded, gseed = 0, seed  # fresh seeds used so far, and the seed ``grad`` is asked at
    scaled = False  # has Hinv been scaled to an observed curvature pair yet?
    gain = float("inf")  # relative score decrease of the last accepted line search
    for it in range(int(iterations) + max(int(extra_iterations), 0)):
        if it >= int(iterations) and not gain >= extra_gain:
            break
        out = (fallback if rescue else grad)(q, idx, seed if rescue else gseed)
        ngrad += 1
        if not (isinstance(out, tuple) and len(out) == 2):
            raise TypeError(f"{fname}(): grad must return (value, gradient), got {out!r}")
        g = np.asarray(out[1], dtype=np.float64).reshape(-1)
        if g.size != idx.size or not np.all(np.isfinite(g)):
            hist.append(dict(phase="gradient", evaluations=fc.n, score=fq, step=0.0,
                             reason=f"bad gradient {g.tolist()}"))  # fmt: skip
            break
        x = q[idx]
        # Components pushing against an active bound cannot move: drop them so that they
        # neither eat the step normalisation nor pollute the curvature memory.
        g = np.where(((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)), 0.0, g)
        z = P @ g
        d = -z
        if method == "bfgs" and prev is not None:
            s, y = x - prev[0], g - prev[1]
            if (sy := s @ y) > 0:  # skip pairs that noise has made non-convex
                if Hinv is None or not scaled:  # scale the first estimate to the observed curvature
                    H0 = P if Hinv is None else Hinv
                    Hinv, scaled = H0 * (sy / (y @ H0 @ y)), True
                V = np.eye(idx.size) - np.outer(s, y) / sy
                Hinv = V @ Hinv @ V.T + np.outer(s, s) / sy
            d = -Hinv @ g if Hinv is not None else d
        elif method == "bfgs" and Hinv is not None:  # a carried-over estimate
            d = -Hinv @ g
        elif method == "cg" and prev is not None and prev[2] @ prev[1] > 0:
            d = -z + max(0.0, z @ (g - prev[1]) / (prev[2] @ prev[1])) * prev[3]
        ls = None
        for k, dk in enumerate([d, -z] if d @ g < 0 and not np.array_equal(d, -z) else [-z]):
            if not (scale := np.max(np.abs(dk / steps), initial=0.0)) > 0:
                break
            # a curvature-scaled BFGS direction proposes its own length (the quasi-Newton
            # step, in steps); other directions start from the last accepted length
            t0 = float(np.clip(scale, 0.05, 8.0)) if (k == 0 and scaled and method == "bfgs") else t
            # the rescue gets half the budget: near convergence it mostly confirms a stop
            ls = line_search(f, q, dk / scale, idx, lower, upper, seed, f0=fq, initial_step=t0,
                             max_evals=max(2, max_line_evals // (1 + k)), min_step=min_step)  # fmt: skip
            fc.n += ls.evaluations
            if ls.improved:
                d, Hinv = dk, (None if k else Hinv)  # steepest had to rescue: forget
                break
        if ls is None or not ls.improved:
            if not rescue and reseeded < int(reseeds):
                reseeded += 1
                gseed, prev = seed + 7919 * reseeded, None  # another noise draw: no curvature pair
                hist.append(dict(phase="reseed", evaluations=fc.n, score=fq, step=0.0, seed=gseed))
                continue
            if fallback is not None and not rescue:
                rescue, prev = True, None  # another gradient's direction, no curvature pair
                hist.append(dict(phase="fallback", evaluations=fc.n, score=fq, step=0.0))
                continue
            hist.append(dict(phase="gradient", evaluations=fc.n, score=fq, step=0.0,
                             reason="no improvement"))  # fmt: skip
            break
        gain = (fq - ls.score) / abs(fq) if fq else 0.0
        t, prev, q, fq = ls.history[-1]["step"], (x, g, z, d), ls.q, ls.score
        hist.append(dict(phase="gradient", evaluations=fc.n, score=fq, step=t, fallback=rescue))
        if t < min_step and fallback is not None and not rescue:
            rescue, prev = True, None  # a creeping main gradient: one step along the other
            continue
        if rescue:  # back to the main gradient; a pair of two gradients' values is no curvature
            rescue, prev = False, None
        if t < min_step:
            hist[-1]["reason"] = "small step"
            break
    return OptimResult(q=q, score=fq, evaluations=fc.n, gradient_evaluations=ngrad,
                       improved=fq < start, history=hist, inverse_hessian=Hinv)  # fmt: skip
