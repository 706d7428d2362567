"""One joint pass over the tracked variables: :class:`PassRunner`.

With ``optimizer = "gradient"`` a pass is the multi-variable phase (gradient directions from
Dr.Jit AD or finite differences, a monotone line search along each, BFGS carried from pass
to pass and started from the inverse outline-motion metric), at the fine scale the valley
step (:func:`mitrack.track.valley.valley_search`), then per-variable 3-point quadratic
refinement at a fixed seed (:func:`mitrack.optimise.refine.quadratic_refine`). With
``"stepping"`` it is the paper's derivative-free downhill stepping.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import optimise as opt
from ..optimise import search
from ..optimise.refine import quadratic_refine
from ..score.metric import motion_metric
from .config import JointPass, TrackConfig
from .phases import FieldState
from .valley import valley_search

__all__ = ["PassRunner"]


class PassRunner:
    """Runs joint passes with a run's settings.

    Parameters
    ----------
    config : TrackConfig
    variables : mitrack.body.variables.PoseVariables
        The body's pose variables.
    tracked : ndarray of int
        Indices of the tracked variables (those every pass moves).
    base_steps : ndarray, shape (n,)
        Pass 0's increments per variable (m, rad); pass ``p`` uses ``0.5**p`` of them.
    log : callable
        Takes one line per pass.

    Raises
    ------
    InputError
        ``fd.variables`` names a variable the body lacks.
    """

    def __init__(self, config: TrackConfig, variables, tracked, base_steps, log=print):
        self.config, self.V, self.tracked, self.base_steps, self.log = config, variables, tracked, base_steps, log
        self.kinds = np.array([v.kind for v in variables])
        masked = config.render.region == "masked"  # its AD misses the outline: every kind by differences
        self.fd_kinds = set(config.fd.kinds) | ({"translation", "orientation", "joint"} if masked else set())
        self.fd_mask = np.zeros(len(variables.variables), bool)  # variables with FD gradients by name
        self.fd_mask[variables.indices(list(config.fd.variables), "track.fd.variables")] = True

    def gradient(self, obj, f, ad: bool, fine: bool = True, scheme: str | None = None):
        """Gradient function ``grad(q, idx, seed) -> (value, g)`` for
        :func:`mitrack.optimise.descent.gradient_descent`.

        Dr.Jit AD if ``ad`` (kinds in ``fd_kinds`` excepted, and where ``fine`` the
        ``fd.variables``), else finite differences of ``f`` (``scheme``, default
        ``fd.scheme``; step ``fd.step`` increments). AD renders take ``render.ad_spp``
        samples per pixel where ``fine``, else ``coarse.ad_spp`` (0: ``render.ad_spp``).
        ``g`` has shape ``(len(idx),)``, per internal unit; ``value`` is AD's score (NaN
        without AD).
        """
        cfg = self.config
        fd_mask = self.fd_mask if fine else np.zeros_like(self.fd_mask)
        ad_spp = cfg.render.ad_spp if (fine or not cfg.coarse.ad_spp) else cfg.coarse.ad_spp

        def grad(q, idx, seed):
            kinds = self.kinds[idx]
            ad_mask = np.array([ad and k not in self.fd_kinds for k in kinds]) & ~fd_mask[idx]
            g = np.zeros(len(idx))
            value = float("nan")
            if ad_mask.any():
                value, g_ad = obj.gradient_ad(q, idx[ad_mask], seed=seed, spp=ad_spp)
                g[ad_mask] = g_ad
            if (~ad_mask).any():
                sub = idx[~ad_mask]
                g[~ad_mask] = opt.fd_gradient(f, q, sub, cfg.fd.step * self.base_steps[sub], seed,
                                              scheme=scheme or cfg.fd.scheme)  # fmt: skip
            return value, g

        return grad

    def run(self, state: FieldState, obj, q: np.ndarray, plan: JointPass, seed: int, stage: str = "all",
            **extra) -> np.ndarray:  # fmt: skip
        """One joint pass of ``plan``'s effort from ``q`` over the tracked variables.

        Appends the pass's record to ``state.history`` (``pass``, ``stage``, ``scale``, the
        ``extra`` keys, then how its phases ended), updates ``state.se`` from the refinement
        and ``state.hinv`` with the pass's BFGS estimate. Returns the pose it ends at.

        The descent and the refinement minimise the score plus the field's motion prior
        (``state.prior``); the record's ``score`` is the image score alone, which the checks
        compare between passes, candidates and fields.
        """
        cfg = self.config
        t0 = time.perf_counter()
        record = {"pass": plan.number, "stage": stage, "scale": plan.scale, **extra}
        idx = self.tracked
        steps = self.base_steps[idx] * plan.shrink
        f = obj.value
        obj.prior = state.prior
        try:
            if cfg.optimizer == "gradient":
                res = self._descend(state, obj, q, idx, steps, plan, seed)
                fin = res
                if plan.rounds:
                    fin = quadratic_refine(f, res.q, idx, steps, state.lo, state.hi, seed, f0=res.score,
                                           rounds=plan.rounds, settle=cfg.refine.settle)  # fmt: skip
            else:
                res = fin = search.downhill_stepping(f, q, idx, steps, state.lo, state.hi, seed)
        finally:
            obj.prior = None
        # the end's image score, without rendering it again (the pass's score is image + prior)
        image = fin.score - state.prior.value(fin.q) if state.prior is not None else fin.score
        self._record(state, obj, idx, res, fin, record, t0, image)
        return fin.q

    def _descend(self, state: FieldState, obj, q, idx, steps, plan: JointPass, seed: int):
        """The gradient steps (and at the fine scale the valley step) of a pass."""
        cfg = self.config
        f = obj.value
        hinv = state.hinv
        if hinv is None and cfg.descent.metric:
            hinv = self.metric_inverse(obj, q, idx, steps)
        fine = plan.scale == cfg.render.scale
        how = cfg.fine.gradient if fine else cfg.coarse.gradient
        # AD directions that fail their line search are retried along finite differences
        fallback = self.gradient(obj, f, False, scheme=cfg.fd.fallback_scheme) if (how == "ad" and fine) else None
        d = cfg.descent
        extra = cfg.fine.extra_iterations if fine else cfg.coarse.extra_iterations
        res = opt.gradient_descent(f, self.gradient(obj, f, how == "ad", fine), q, idx, steps, state.lo, state.hi,
                                   seed, iterations=plan.iterations, fallback=fallback, min_step=d.min_step,
                                   inverse_hessian=hinv, extra_iterations=extra, extra_gain=d.extra_gain)  # fmt: skip
        # the next (finer) pass over the same variables starts from this curvature estimate
        state.hinv = res.inverse_hessian
        if cfg.fine.valley_directions and fine:
            res = self.valley(obj, res, idx, steps, state.lo, state.hi, seed)
        return res

    def _record(self, state: FieldState, obj, idx, res, fin, record: dict, t0: float, image: float) -> None:
        """The pass's standard errors, its history record (``score``: ``image``, the end's image
        score; ``objective``: with the prior) and its log line."""
        if getattr(fin, "se", None) is not None:
            for i, e in zip(idx, fin.se):
                v = self.V.variables[i]
                state.se[v.name] = float(e * (180 / math.pi if v.is_angle else 1.0))
        steps_taken = [h for h in res.history if h.get("phase") == "gradient"]
        valley = [h["step"] for h in res.history if h.get("phase") == "valley"]
        if valley:  # moves along the valley directions (increments; 0: none improved)
            record = dict(record, valley_steps=[round(v, 3) for v in valley])
        if steps_taken:  # how the multi-variable phase ended: its last line search's outcome
            record = dict(record, line_searches=len(steps_taken),
                          fallbacks=sum(h.get("fallback", False) for h in steps_taken),
                          stop=steps_taken[-1].get("reason", "iterations"))  # fmt: skip
        state.history.append(dict(record, score=float(image), objective=float(fin.score), multi_score=float(res.score),
                                  evaluations=obj.evaluations, seconds=time.perf_counter() - t0,
                                  q_multi=[float(x) for x in res.q[idx]],
                                  q=[float(x) for x in fin.q[idx]]))  # fmt: skip
        fallback = f", {record['fallbacks']} step(s) along finite differences" if record.get("fallbacks") else ""
        self.log(f"  field pass {record['pass'] + 1} {record['stage']:6s} score {image:.5f}{fallback}")

    def valley(self, obj, res, idx, steps, lo, hi, seed: int):
        """:func:`mitrack.track.valley.valley_search` with this run's settings; the variables
        with finite-difference gradients (``fd.variables``, ``fd_kinds``) give its extra axes."""
        cfg = self.config
        fd = self.fd_mask[idx] | np.isin(self.kinds[idx], sorted(self.fd_kinds))
        return valley_search(obj, res, idx, steps, lo, hi, seed, directions=cfg.fine.valley_directions,
                             method=cfg.fine.valley_search, h=cfg.fine.valley_step, axes=fd)  # fmt: skip

    @staticmethod
    def metric_inverse(obj, q, idx, steps) -> np.ndarray:
        """Inverse of the image-motion metric (:func:`mitrack.score.metric.motion_metric`)
        at ``q``, the first BFGS estimate of a field (a small ridge keeps it invertible);
        shape ``(len(idx), len(idx))``."""
        H = motion_metric(obj.scene, q, idx, steps)
        ridge = 1e-6 * np.trace(H) / len(idx) + 1e-12
        return np.linalg.inv(H + ridge * np.eye(len(idx)))
