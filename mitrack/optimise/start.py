"""Start estimates of a field: extrapolation from the fields before, and per-field bounds.

The largest change per field is the caller's setting (the tracker's configuration is the
one source of its default); nothing here assumes a value.
"""

from __future__ import annotations

import numpy as np

from .common import as_vector, check_arguments

__all__ = ["bound_around", "extrapolate"]


def extrapolate(prev2, prev1):
    """Start pose of a field: ``2 * prev1 - prev2``, shape (n,), internal units.

    Parameters
    ----------
    prev2 : ndarray, shape (n,), or None
        The result of the field two before; None for the second field, which then starts
        at a copy of ``prev1``.
    prev1 : ndarray, shape (n,)
        The result of the field before.

    Returns
    -------
    ndarray, shape (n,)
        A new array. Angles are unwrapped variables, so nothing wraps.
    """
    p1 = as_vector("extrapolate", "prev1", prev1)
    return p1 if prev2 is None else 2.0 * p1 - as_vector("extrapolate", "prev2", prev2, p1.size)


def bound_around(q_prev, max_change, lower, upper):
    """Per-field bounds: each variable within ``max_change`` of the previous field's value.

    Parameters
    ----------
    q_prev : ndarray, shape (n,)
        Previous field's pose; projected into the global bounds first, so the box is never
        empty.
    max_change : float or ndarray, shape (n,)
        Largest change per variable per field (internal units: rad for angles, m for
        positions; >= 0).
    lower, upper : ndarray, shape (n,)
        Global bounds.

    Returns
    -------
    lo, hi : ndarray, shape (n,)
        ``max(q_prev - max_change, lower)``, ``min(q_prev + max_change, upper)``.

    Raises
    ------
    ValueError
        For a negative ``max_change`` or bad bounds.
    """
    q = as_vector("bound_around", "q_prev", q_prev)
    mc = np.broadcast_to(as_vector("bound_around", "max_change", max_change), q.shape)
    if np.any(mc < 0):
        raise ValueError(f"bound_around(): max_change must be >= 0, got {mc.tolist()}")
    q, _, lower, upper, _ = check_arguments("bound_around", q, np.arange(q.size), lower, upper)
    q = np.clip(q, lower, upper)
    return np.maximum(q - mc, lower), np.minimum(q + mc, upper)
