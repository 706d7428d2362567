"""A monotone line search along a projected direction, and the parabola vertex it steps to.

The common parameters (``f(q, seed)``, ``q``, ``idx``, ``lower``, ``upper``, ``seed``, ``f0``;
monotone results) are those of :mod:`mitrack.optimise.common`.
"""

from __future__ import annotations

import numpy as np

from .common import CountedScore, OptimResult, check_arguments, start_point, with_values

__all__ = ["line_search", "parabola_vertex"]


def parabola_vertex(t, v):
    """Abscissa of the vertex of the parabola through three samples.

    Parameters
    ----------
    t : sequence of 3 floats
        Sample positions, ascending.
    v : sequence of 3 floats
        Values there, the middle one the lowest (a bracketed minimum).

    Returns
    -------
    float
        The vertex; the middle position ``t[1]`` when the three are collinear.
    """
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
        One ``phase="line"`` record; ``history[-1]["step"]`` is the accepted ``t``: 0 if
        nothing improved, and then ``q`` comes back unchanged with ``improved`` False.

    Raises
    ------
    ValueError
        For a bad common argument, ``initial_step <= 0``, ``shrink`` outside (0, 1),
        ``grow <= 1``, ``max_evals < 1`` or ``min_step < 0``.
    """
    fname = "line_search"
    q, idx, lo, hi, d = check_arguments(fname, q, idx, lower, upper, direction=direction)
    if not (initial_step > 0 and 0 < shrink < 1 and grow > 1 and max_evals >= 1):
        raise ValueError(f"{fname}(): need initial_step > 0, 0 < shrink < 1, grow > 1, max_evals"
                         f" >= 1; got {initial_step}, {shrink}, {grow}, {max_evals}")  # fmt: skip
    if not min_step >= 0:
        raise ValueError(f"{fname}(): need min_step >= 0, got {min_step}")
    fc = CountedScore(f, seed)
    q, f0 = start_point(fc, q, idx, lo, hi, f0)
    n0, x0 = fc.n, q[idx]
    d = np.where(((x0 <= lo) & (d < 0)) | ((x0 >= hi) & (d > 0)), 0.0, d)
    samples = {0.0: f0}

    def point(t):
        return np.clip(x0 + t * d, lo, hi)

    def trial(t):
        samples[t] = fc(with_values(q, idx, point(t)))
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
            tv = parabola_vertex(ts[b - 1 : b + 2], [samples[s] for s in ts[b - 1 : b + 2]])
            if ts[b - 1] < tv < ts[b + 1] and abs(tv - ts[b]) > 1e-9 * ts[b]:
                trial(tv)
    t_best = min(samples, key=lambda s: (samples[s], abs(s)))
    improved = samples[t_best] < f0
    t_best = t_best if improved else 0.0
    score = samples[t_best]
    hist = [dict(phase="line", evaluations=fc.n, score=score, step=t_best)]
    return OptimResult(q=with_values(q, idx, point(t_best)) if improved else q, score=score,
                       evaluations=fc.n, improved=bool(improved), history=hist)  # fmt: skip
