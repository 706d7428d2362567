"""Derivative-free pose searches: the paper's downhill stepping and coordinate grid scans.

The common parameters and conventions (``f(q, seed)``, ``q``, ``idx``, ``steps``,
``lower``, ``upper``, ``f0``; monotone results) are those of :mod:`mitrack.optimise.common`.
:func:`downhill_stepping` is the optimiser of Yeadon, Trewartha & Knight (2004), kept for
comparison (``--optimizer stepping``); :func:`grid_scan` gives the tracker's first pass the
wide basin that local searches lack.
"""

from __future__ import annotations

import numpy as np

from .common import CountedScore, OptimResult, as_vector, check_arguments, start_point, with_values
from .linesearch import parabola_vertex
from .refine import quadratic_refine


def _explore(fc, q, fq, idx, h, lo, hi):
    """One exploratory sweep: keep +h or -h of each variable where it improves."""
    for k, j in enumerate(idx):
        for s in (1.0, -1.0):
            x = np.clip(q[j] + s * h[k], lo[k], hi[k])
            if x != q[j] and (v := fc(with_values(q, [j], x))) < fq:
                q, fq = with_values(q, [j], x), v
                break
    return q, fq


def downhill_stepping(f, q, idx, steps, lower, upper, seed, *, f0=None, levels=4, shrink=0.5,
                      multi_levels=2, max_sweeps=50, refine=True):  # fmt: skip
    """Derivative-free downhill stepping after Yeadon, Trewartha & Knight (2004).

    Level ``l`` steps by ``h = steps * shrink**l``. The first ``multi_levels`` levels take
    multi-variable steps: Hooke-Jeeves pattern search (an exploratory +h/-h sweep, then
    moves of all variables together along the last gain while they improve). Later levels
    step one variable at a time, repeating a step while it improves. With ``refine`` the
    last level ends with one :func:`quadratic_refine` round at its increment.

    Parameters
    ----------
    levels : int
        Increment levels (>= 1); ``shrink`` in (0, 1) scales h between them.
    multi_levels : int
        How many of the first levels use multi-variable steps.
    max_sweeps : int
        Cap on sweeps per level (against endless creeping on a noisy score).

    Returns
    -------
    OptimResult
        A record per level (``phase`` ``"multi"`` or ``"single"``, ``step`` = h in steps),
        then the ``"quadratic"`` records.
    """
    fname = "downhill_stepping"
    q, idx, lo, hi, steps = check_arguments(fname, q, idx, lower, upper, steps)
    if not (levels >= 1 and 0 < shrink < 1):
        raise ValueError(f"{fname}(): need levels >= 1, 0 < shrink < 1; got {levels}, {shrink}")
    fc = CountedScore(f, seed)
    q, fq = start_point(fc, q, idx, lo, hi, f0)
    start = fq
    hist = []
    for lev in range(int(levels)):
        h = steps * shrink**lev
        for _ in range(int(max_sweeps)):
            f_sweep = fq
            if lev < multi_levels:
                # ---- multi-variable: exploratory sweep, then pattern moves ----
                q1, f1 = _explore(fc, q, fq, idx, h, lo, hi)
                while f1 < fq:  # accelerate along the last successful displacement
                    qp = with_values(q1, idx, np.clip(2 * q1[idx] - q[idx], lo, hi))
                    q, fq = q1, f1
                    q1, f1 = _explore(fc, qp, fc(qp), idx, h, lo, hi)
            else:
                # ---- single-variable: repeat a step while it improves ----
                for k, j in enumerate(idx):
                    for s in (1.0, -1.0):
                        f_var = fq
                        while (x := np.clip(q[j] + s * h[k], lo[k], hi[k])) != q[j]:
                            if not (v := fc(with_values(q, [j], x))) < fq:
                                break
                            q, fq = with_values(q, [j], x), v
                        if fq < f_var:
                            break
            if not fq < f_sweep:
                break
        hist.append(dict(phase="multi" if lev < multi_levels else "single",
                         evaluations=fc.n, score=fq, step=shrink**lev))  # fmt: skip
    n = fc.n
    if refine:
        qr = quadratic_refine(f, q, idx, steps * shrink ** (levels - 1), lower, upper, seed,
                              f0=fq, rounds=1)  # fmt: skip
        q, fq = qr.q, qr.score
        hist += [dict(rec, evaluations=n + rec["evaluations"]) for rec in qr.history]
        n += qr.evaluations
    return OptimResult(q=q, score=fq, evaluations=n, improved=fq < start, history=hist)


def grid_scan(f, q, idx, half_range, spacing, lower, upper, seed, *, f0=None, sweeps=1):
    """Coordinate-wise grid search: a wide basin for variables that move far between fields.

    Each variable in turn (the others fixed) is scored on a grid ``x + k * spacing``,
    ``|k * spacing| <= half_range``, inside the bounds; it moves to the best grid point, then
    to the vertex of the parabola through that point and its two neighbours if that scores
    better still. Local searches cannot find a limb that moved farther than its own width
    (in a twisting somersault the arms can swing by many times their width between
    fields); a grid of cheap coarse renders can.

    Parameters
    ----------
    half_range, spacing : ndarray, shape (m,)
        Half-width of the grid and its spacing per variable (units of the variable, > 0).
    sweeps : int
        Passes over the variables (a later sweep re-centres each grid on the new values).

    Returns
    -------
    OptimResult
        One record per sweep (``phase`` ``"scan"``).
    """
    fname = "grid_scan"
    q, idx, lo, hi, _ = check_arguments(fname, q, idx, lower, upper)
    spacing = as_vector(fname, "spacing", spacing, idx.size)
    half_range = as_vector(fname, "half_range", half_range, idx.size)
    if np.any(spacing <= 0) or np.any(half_range < 0):
        raise ValueError(f"{fname}(): need spacing > 0 and half_range >= 0, got {spacing.tolist()}, "
                         f"{half_range.tolist()}")  # fmt: skip
    fc = CountedScore(f, seed)
    q, fq = start_point(fc, q, idx, lo, hi, f0)
    start = fq
    hist = []
    for _ in range(int(sweeps)):
        for k, j in enumerate(idx):
            n = int(np.floor(half_range[k] / spacing[k] + 1e-9))
            grid = q[j] + spacing[k] * np.arange(-n, n + 1)
            grid = grid[(grid >= lo[k]) & (grid <= hi[k])]
            vals = np.array([fq if x == q[j] else fc(with_values(q, [j], x)) for x in grid])
            b = int(np.argmin(vals))
            if vals[b] < fq:
                q, fq = with_values(q, [j], grid[b]), float(vals[b])
            if 0 < b < len(grid) - 1 and vals[b] <= fq:
                x = float(np.clip(parabola_vertex(grid[b - 1 : b + 2], vals[b - 1 : b + 2]), grid[b - 1], grid[b + 1]))
                if x != q[j] and (v := fc(with_values(q, [j], x))) < fq:
                    q, fq = with_values(q, [j], x), v
        hist.append(dict(phase="scan", evaluations=fc.n, score=fq, step=float(np.max(spacing))))
    return OptimResult(q=q, score=fq, evaluations=fc.n, improved=fq < start, history=hist)
