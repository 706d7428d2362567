"""A Newton step of the score in the span of a few directions (the valley step).

Where the score is a long, curved, nearly flat valley (e.g. pelvis height coupled with
both arms' abduction and the pelvis A-P position in a piked somersault), gradient steps
zig-zag across it and coordinate-wise refinement crawls along it. :func:`subspace_newton` fits the
score's gradient and Hessian in a few directions that are expected to span the valley,
from finite differences at one seed (common random numbers), and searches along the
Newton step of that quadratic model. Its cost is fixed by the number of directions ``r``:
``2 r + r (r - 1) / 2`` evaluations for the model plus a line search.

Parameters ``f``, ``q``, ``idx``, ``steps``, ``lower``, ``upper``, ``seed`` and ``f0`` mean
what they mean in :mod:`mitrack.optimise.common`; the step is monotone too.
"""

from __future__ import annotations

import numpy as np

from .common import CountedScore, OptimResult, check_arguments, start_point, with_values
from .linesearch import line_search

__all__ = ["subspace_newton"]


def _stencil_model(at, f0, r):
    """Gradient and Hessian, shapes (r,) and (r, r), of the score ``at(c)`` from its stencil.

    ``at`` scores the point of coefficients ``c`` (shape (r,), in stencil steps); ``f0`` is
    the score at ``c = 0``. The formulas are those of :func:`subspace_newton`.
    """
    E = np.eye(r)
    fp = np.array([at(E[i]) for i in range(r)])
    fm = np.array([at(-E[i]) for i in range(r)])
    H = np.diag(fp - 2 * f0 + fm)
    for i in range(r):
        for j in range(i + 1, r):
            H[i, j] = H[j, i] = at(E[i] + E[j]) - fp[i] - fp[j] + f0
    return 0.5 * (fp - fm), H


def _model_step(g, H):
    """The model's step ``c`` (stencil steps) and the eigenvalues ``w`` of ``H``.

    The Newton step where ``H`` is positive definite; else downhill along the least
    curvature, one stencil step; no step (and nan eigenvalues) where ``H`` is not finite.
    """
    if not np.all(np.isfinite(H)):  # a stencil point scored non-finite: no model
        return np.full(g.size, np.nan), np.zeros(g.size)
    w, V = np.linalg.eigh(H)
    if w[0] > 0:
        return w, -np.linalg.solve(H, g)
    return w, -V[:, 0] * (np.sign(V[:, 0] @ g) or 1.0)  # not convex: downhill along the least curvature


def subspace_newton(f, q, idx, basis, steps, lower, upper, seed, *, f0=None, h=2.0, max_evals=6,
                    max_newton=8.0):  # fmt: skip
    """One Newton step of ``f`` within ``span(basis)``, then a monotone line search along it.

    With ``b_i`` the orthonormalised columns of ``basis`` (in units of ``steps``) and
    ``x(c) = q[idx] + h * steps * (B @ c)``, the model's gradient and Hessian come from
    ``f`` at ``c = 0, +-e_i, e_i + e_j`` (all at ``seed``)::

        g_i = (f(+e_i) - f(-e_i)) / 2
        H_ii = f(+e_i) - 2 f(0) + f(-e_i)
        H_ij = f(e_i + e_j) - f(e_i) - f(e_j) + f(0)

    If ``H`` is positive definite the direction is the Newton step ``-H^-1 g`` (at most
    ``max_newton`` increments of the variable moving most: a nearly singular model's
    step only sets the line search's direction), else the eigenvector of the least
    curvature, downhill, one stencil step long. The line search starts at the model's step
    (``t = 1``). The best point of the search and of the stencil is returned: never worse
    than ``q``. A non-finite stencil score leaves no model: only the stencil's best counts.

    Parameters
    ----------
    basis : ndarray, shape (m, r)
        Directions in units of ``steps`` (need not be orthonormal; ``r >= 1``, rank ``r``).
    h : float
        Stencil spacing, in units of ``steps`` (> 0).
    max_evals : int
        Line-search budget.
    max_newton : float
        Largest model step, in units of ``steps`` of the variable moving most.

    Returns
    -------
    OptimResult
        One ``phase="subspace"`` record: ``eigenvalues`` of ``H`` (score per stencil
        step squared, ascending), ``newton`` (the model's step, in increments, per variable
        of ``idx``), ``step`` (the line search's accepted ``t``; 0 if it found nothing),
        ``stencil`` (True if a stencil point won).
    """
    fname = "subspace_newton"
    q, idx, lo, hi, steps = check_arguments(fname, q, idx, lower, upper, steps)
    B = np.asarray(basis, dtype=np.float64)
    if B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != idx.size or B.shape[1] < 1 or not np.all(np.isfinite(B)):
        raise ValueError(f"{fname}(): basis must be a finite ({idx.size}, r >= 1) array, got shape {B.shape}")
    if not (h > 0 and max_evals >= 1 and max_newton > 0):
        raise ValueError(f"{fname}(): need h > 0, max_evals >= 1, max_newton > 0; got {h}, {max_evals}, {max_newton}")
    B, R = np.linalg.qr(B)
    if np.min(np.abs(np.diag(R))) < 1e-9 * np.max(np.abs(np.diag(R))):
        raise ValueError(f"{fname}(): basis of shape {B.shape} is rank-deficient")
    fc = CountedScore(f, seed)
    q, fq = start_point(fc, q, idx, lo, hi, f0)
    start, x0, r = fq, q[idx], B.shape[1]

    def point(c):
        return with_values(q, idx, np.clip(x0 + h * steps * (B @ c), lo, hi))

    samples = []  # (score, pose) of every stencil point

    def at(c):
        p = point(c)
        samples.append((fc(p), p))
        return samples[-1][0]

    w, c = _model_step(*_stencil_model(at, fq, r))
    move = h * (B @ c)  # increments
    if (top := np.max(np.abs(move), initial=0.0)) > max_newton:
        c, move = c * (max_newton / top), move * (max_newton / top)
    f_ls, q_ls, t = np.inf, q, 0.0
    if np.any(move != 0):
        ls = line_search(f, q, steps * move, idx, lower, upper, seed, f0=fq, initial_step=1.0, max_evals=max_evals)
        fc.n += ls.evaluations
        f_ls, q_ls, t = ls.score, ls.q, ls.history[-1]["step"]
    f_st, q_st = min(samples, key=lambda s: s[0])
    stencil = f_st < min(f_ls, fq)
    f_out, q_out = (f_st, q_st) if stencil else ((f_ls, q_ls) if f_ls < fq else (fq, q))
    hist = [dict(phase="subspace", evaluations=fc.n, score=float(f_out), step=float(t), stencil=bool(stencil),
                 eigenvalues=[float(x) for x in w], newton=[float(x) for x in move])]  # fmt: skip
    return OptimResult(q=q_out, score=float(f_out), evaluations=fc.n, improved=bool(f_out < start), history=hist)
