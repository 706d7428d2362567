"""Finite-difference gradients of a score at a common seed.

The common parameters (``f(q, seed)``, ``q``, ``idx``, ``steps``, ``lower``, ``upper``) are
those of :mod:`mitrack.optimise.common`.
"""

from __future__ import annotations

import numpy as np

from .common import check_arguments, with_values

__all__ = ["fd_gradient"]


def fd_gradient(f, q, idx, steps, seed, lower=None, upper=None, *, scheme="central"):
    """Finite-difference gradient at a common seed, shape (m,), score per variable unit.

    ``steps`` are the increments h. ``scheme="central"`` costs 2 m evaluations; near a
    bound (default: none) the difference becomes one-sided over the actual spacing.
    ``"forward"`` costs m + 1 (the centre once; one that ``f`` caches costs nothing), with
    an error of order h in the gradient: enough for a search direction whose final
    accuracy comes from the quadratic refinement. As the ``grad`` of
    :func:`mitrack.optimise.descent.gradient_descent`:
    ``lambda q, i, s: (None, fd_gradient(f, q, i, h, s))``.

    A variable fixed by its bounds (``lower == upper``) keeps a zero gradient.

    Raises
    ------
    ValueError
        For a bad common argument or an unknown ``scheme``.
    """
    if scheme not in ("central", "forward"):
        raise ValueError(f"fd_gradient(): scheme must be 'central' or 'forward', got {scheme!r}")
    lower = np.full(np.size(q), -np.inf) if lower is None else lower
    upper = np.full(np.size(q), np.inf) if upper is None else upper
    q, idx, lo, hi, steps = check_arguments("fd_gradient", q, idx, lower, upper, steps)
    q = with_values(q, idx, np.clip(q[idx], lo, hi))
    g = np.zeros(idx.size)
    f0 = f(q, seed) if scheme == "forward" else None
    for k, j in enumerate(idx):
        if scheme == "forward":
            x = q[j] + steps[k] if q[j] + steps[k] <= hi[k] else q[j] - steps[k]
            if lo[k] <= x <= hi[k] and x != q[j]:
                g[k] = (f(with_values(q, [j], x), seed) - f0) / (x - q[j])
            continue
        xm, xp = max(q[j] - steps[k], lo[k]), min(q[j] + steps[k], hi[k])
        if xp > xm:  # a fixed variable keeps a zero gradient
            g[k] = (f(with_values(q, [j], xp), seed) - f(with_values(q, [j], xm), seed)) / (xp - xm)
    return g
