"""The final phase: per-variable 3-point quadratic refinement, with standard errors.

Parameters ``f``, ``q``, ``idx``, ``steps``, ``lower``, ``upper``, ``seed`` and ``f0`` mean
what they mean in :mod:`mitrack.optimise.common`; the refinement is monotone too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .common import CountedScore, OptimResult, check_arguments, start_point, with_values


@dataclass(kw_only=True)
class RefineResult(OptimResult):
    """:class:`OptimResult` plus the statistics of :func:`quadratic_refine`, shape (m,) each.

    Attributes
    ----------
    curvature : ndarray
        d2 score / dx2 from the parabola of the last round that refined the variable
        (score per unit^2); nan if not fitted.
    se : ndarray
        Standard error of that round's vertex estimate (variable units); inf where the
        curvature is not positive, nan where ``sigma_f`` is unknown.
    vertex : ndarray
        That round's unclamped vertex (absolute, variable units); nan if none.
    sigma_f : float
        Score noise used for ``se``; ``sigma_f_dof`` residual dof behind it (0 if given).
    """

    curvature: np.ndarray
    se: np.ndarray
    vertex: np.ndarray
    sigma_f: float
    sigma_f_dof: int = 0


def score_noise(f, q, seeds):
    """Score noise: sample standard deviation of ``f(q, s)`` over ``seeds`` (at least 2).

    Noise across seeds is independent, so this bounds from above the noise of differences
    at one seed (common random numbers cancel part of it): a conservative ``sigma_f`` for
    :func:`quadratic_refine`. Costs ``len(seeds)`` evaluations.
    """
    if len(seeds) < 2:
        raise ValueError(f"score_noise(): need at least 2 seeds, got {list(seeds)}")
    return float(np.std([f(q, s) for s in seeds], ddof=1))


# ---------------------------------------------------------------------------------------------
# Final phase: per-variable 3-point quadratic refinement
# ---------------------------------------------------------------------------------------------


def _stencil(x, h, lo, hi):
    """Three points h apart in [lo, hi], containing x where possible: (points, h, index of x)."""
    if hi - lo < 2 * h:  # the interval is narrower than the stencil: span it
        h = 0.5 * (hi - lo)
        pts = np.array([lo, lo + h, hi])
    else:
        for s in (0, 1, -1):  # centred, or shifted inward by one increment at a bound
            pts = x + (s + np.array([-1.0, 0.0, 1.0])) * h
            if pts[0] >= lo and pts[2] <= hi:
                return pts, h, 1 - s  # pts[1 - s] is exactly x: its score is known
        c = np.clip(x, lo + h, hi - h)
        pts = np.array([c - h, c, c + h])
    hit = np.flatnonzero(pts == x)
    return pts, h, (int(hit[0]) if hit.size else None)


def _vertex_move(fc, q, fq, j, x, pts, h, known, lo, hi, max_step):
    """Score variable ``j``'s stencil ``pts`` and keep the best of it and its parabola's vertex.

    The vertex move is at most ``max_step * h`` from ``x`` and within ``[lo, hi]``; where the
    parabola is not convex the best of the three points is the candidate. ``known`` is the
    index of the stencil point whose score is ``fq`` (None if off the stencil).

    Returns
    -------
    q, fq
        The pose and score after the move (unchanged unless it scored better).
    vals : list of 3 floats
        The stencil's scores.
    line : dict
        Every score on this line, by the variable's value (stencil, start, candidate).
    vertex : float
        The unclamped vertex (nan if not convex).
    """
    vals = [fq if i == known else fc(with_values(q, [j], p)) for i, p in enumerate(pts)]
    line = dict(zip(pts.tolist(), vals, strict=True))  # all scores on this line
    line.setdefault(float(x), fq)
    fm, fz, fp = vals
    D = fm - 2 * fz + fp
    cand = pts[int(np.argmin(vals))]
    if D > 0:
        u = h * (fm - fp) / (2 * D)
        cand = np.clip(pts[1] + u, max(x - max_step * h, lo), min(x + max_step * h, hi))
    vertex = pts[1] + u if D > 0 else np.nan
    if float(cand) not in line and np.min(np.abs(pts - cand)) > 1e-12 * h:
        line[float(cand)] = fc(with_values(q, [j], cand))
    if line[p_new := min(line, key=line.get)] < fq:
        q, fq = with_values(q, [j], p_new), line[p_new]
    return q, fq, vals, line, vertex


def _line_statistics(vals, line, centre, h):
    """Curvature, standard error per unit noise, and the residual of one variable's line.

    ``vals`` are the stencil's scores at ``centre - h, centre, centre + h``; ``line`` every
    score on the line. Returns ``(curvature, se / sigma_f, rss, dof)``: see
    :func:`quadratic_refine` for the formulas; ``rss`` and ``dof`` are those of a
    least-squares parabola through four or more finite scores (else 0, 0).
    """
    fm, fz, fp = vals
    D = fm - 2 * fz + fp
    spread = np.sqrt((fp - fz) ** 2 + (fz - fm) ** 2 + (fm - fp) ** 2)
    se = h * spread / D**2 if D > 0 else np.inf
    ys = np.array(list(line.values()))
    rss, dof = 0.0, 0
    if len(line) >= 4 and np.all(np.isfinite(ys)):
        V = np.vander((np.array(list(line)) - centre) / h, 3)
        res = ys - V @ np.linalg.lstsq(V, ys, rcond=None)[0]
        rss, dof = float(res @ res), len(ys) - 3
    return D / h**2, se, rss, dof


def _check_settings(fname, rounds, shrink, max_step, sigma_f, settle):
    """Raise a ``ValueError`` naming ``fname`` for a setting of :func:`quadratic_refine` out of range."""
    if not (rounds >= 1 and 0 < shrink <= 1 and max_step > 0):
        raise ValueError(f"{fname}(): need rounds >= 1, 0 < shrink <= 1, max_step > 0; "
                         f"got {rounds}, {shrink}, {max_step}")  # fmt: skip
    if sigma_f is not None and not sigma_f >= 0:
        raise ValueError(f"{fname}(): sigma_f must be >= 0, got {sigma_f}")
    if not settle >= 0:
        raise ValueError(f"{fname}(): settle must be >= 0, got {settle}")


def _pooled_noise(rss, dof):
    """Score noise pooled over the variables' line fits, shape (m,) each: ``(sigma_f, dof)``; nan with no dof."""
    return (float(np.sqrt(rss.sum() / dof.sum())) if dof.sum() else np.nan), int(dof.sum())


def _refine_rounds(fc, q, fq, idx, steps, lo, hi, rounds, shrink, max_step, settle):
    """The rounds of :func:`quadratic_refine`: each active variable in turn moves to its vertex.

    Returns ``(q, fq, history, curvature, se / sigma_f, vertex, rss, dof)``, the last five
    shape (m,) and from each variable's last refined line (:func:`_line_statistics`).
    """
    hist = []
    curv, se, vert = (np.full(idx.size, np.nan) for _ in range(3))
    rss, dof = np.zeros(idx.size), np.zeros(idx.size, int)  # residuals of each variable's last line
    active = hi > lo  # fixed variables are never refined
    for r in range(int(rounds)):
        for k, j in enumerate(idx):
            if not active[k]:
                continue
            x = q[j]
            pts, h, known = _stencil(x, steps[k] * shrink**r, lo[k], hi[k])
            q, fq, vals, line, vert[k] = _vertex_move(fc, q, fq, j, x, pts, h, known, lo[k], hi[k], max_step)
            hist.append(dict(phase="quadratic", evaluations=fc.n, score=fq,
                             step=h / steps[k], var=int(j)))  # fmt: skip
            active[k] = abs(q[j] - x) >= settle * h
            # the local statistics of this line (a later round's replace them)
            curv[k], se[k], rss[k], dof[k] = _line_statistics(vals, line, pts[1], h)
    return q, fq, hist, curv, se, vert, rss, dof


def quadratic_refine(f, q, idx, steps, lower, upper, seed, *, f0=None, rounds=3, shrink=0.5,
                     max_step=2.0, sigma_f=None, settle=0.0):  # fmt: skip
    """Per-variable 3-point quadratic refinement, with curvatures and standard errors.

    Each variable in turn (the others fixed) is scored at ``x - h, x, x + h`` (the known
    centre score reused; at a bound the stencil shifts inward), a parabola is fitted and the
    variable moves to its vertex, at most ``max_step * h`` and within bounds; where the
    curvature is not positive, to the best of the three. A move is kept only if it scores
    better. Round ``r`` uses ``h = steps * shrink**r``. A variable that moved less than
    ``settle * h`` in a round is settled: later rounds leave it alone.

    Standard error: with scores ``f-, f0, f+`` at offsets ``-h, 0, +h`` from the stencil
    centre, ``D = f- - 2 f0 + f+``, the vertex offset is ``u = h (f- - f+) / (2 D)`` and the
    curvature ``k = D / h**2``. Independent noise ``sigma_f`` on each score, propagated to
    first order (du/df- = h (f+ - f0) / D**2, du/df0 = h (f- - f+) / D**2,
    du/df+ = h (f0 - f-) / D**2), gives::

        se = sigma_f * h * sqrt((f+ - f0)**2 + (f0 - f-)**2 + (f- - f+)**2) / D**2

    which is ``sigma_f / (sqrt(2) k h)`` at the vertex (f- = f+). ``curvature`` and ``se``
    come from the last round's fit (a settled variable's from the round that settled it),
    so ``se`` describes its vertex; the kept point, the best of all rounds, scatters no
    more (conservative). Trust it while ``se << h``.

    Noise: if ``sigma_f`` is None it is estimated at no extra cost from each variable's
    last round.
    Along each variable the stencil, the vertex and the start (if off the stencil) give
    four or more scores at one seed on one line; a least-squares parabola through them
    leaves ``n - 3`` residual dof, pooled over the variables. Non-quadratic score over the
    stencil inflates it (the safe side). With no dof it is nan: pass one instead, e.g.
    from :func:`score_noise`.

    Parameters
    ----------
    steps : ndarray, shape (m,)
        First-round increments h.
    rounds : int
        Passes over the variables (>= 1); ``shrink`` in (0, 1] scales h between them.
    max_step : float
        Largest move per variable and round, in units of h.
    sigma_f : float, optional
        Known score noise (score units).
    settle : float
        Move (in units of the round's h) below which a variable is not refined again
        (0: every variable in every round).

    Returns
    -------
    RefineResult
        A ``phase="quadratic"`` record per variable and round (``var``: its index in
        ``q``; ``step``: h in units of ``steps``).
    """
    fname = "quadratic_refine"
    q, idx, lo, hi, steps = check_arguments(fname, q, idx, lower, upper, steps)
    _check_settings(fname, rounds, shrink, max_step, sigma_f, settle)
    fc = CountedScore(f, seed)
    q, fq = start_point(fc, q, idx, lo, hi, f0)
    start = fq
    q, fq, hist, curv, se, vert, rss, dof = _refine_rounds(fc, q, fq, idx, steps, lo, hi, rounds, shrink,
                                                           max_step, settle)  # fmt: skip
    sig, dof = (float(sigma_f), 0) if sigma_f is not None else _pooled_noise(rss, dof)
    se = np.where(np.isinf(se), np.inf, se * sig)
    return RefineResult(
        q=q,
        score=fq,
        evaluations=fc.n,
        improved=fq < start,
        history=hist,
        curvature=curv,
        se=se,
        vertex=vert,
        sigma_f=sig,
        sigma_f_dof=dof,
    )
