"""The colour score's checks after a field's coarse joint pass (:class:`CoarseChecks`).

The coarse pass can end in a false minimum that no later pass leaves: a torso twisted too far
(then its score stands out against the last fields': :meth:`CoarseChecks.retry`), a limb
from the wrong candidate of pass 0 (:meth:`mitrack.track.hierarchy.Hierarchy.vet_stages`,
again now that the torso is refined), or a limb that every candidate holds in the same false
minimum (:meth:`CoarseChecks.scan_limbs`, whose moves must beat the pass repeated without
them: :meth:`CoarseChecks.undo_scan`). Measurements: docs/tracking.md, *The loop*.
"""

from __future__ import annotations

import math

import numpy as np

from ..optimise import with_values
from .config import JointPass, TrackConfig
from .phases import FieldState

__all__ = ["CoarseChecks", "coarse_reference"]


def coarse_reference(previous: list) -> float | None:
    """Median over the last three fields of the coarse joint pass's end score (pass 1, whole
    body; the lowest of its retries where there were any), None before the second field."""
    ends = []
    for r in previous[-3:]:
        scores = [h["score"] for h in r.history
                  if h.get("pass") == 1 and h.get("stage") in ("all", "retry") and "score" in h]  # fmt: skip
        if scores:
            ends.append(min(scores))
    return float(np.median(ends)) if ends else None


class CoarseChecks:
    """Checks of the coarse joint pass's result.

    Parameters
    ----------
    config : TrackConfig
    variables : mitrack.body.variables.PoseVariables
    plan : mitrack.data.dataset.StagePlan
        Its limb stages (all but the first) are scanned.
    runner : object
        Runs a joint pass: ``run(state, obj, q, plan, seed, stage, **extra) -> q``
        (:class:`mitrack.track.passes.PassRunner`).
    views : object
        Gives ``objective(frame, scale, segments, q_window)`` (the Tracker).
    hierarchy : mitrack.track.hierarchy.Hierarchy
        Vets the stages against pass 0's candidates.
    """

    def __init__(self, config: TrackConfig, variables=None, plan=None, runner=None, views=None, hierarchy=None):
        self.config, self.V, self.plan = config, variables, plan
        self.runner, self.views, self.hierarchy = runner, views, hierarchy

    def after_coarse(self, state: FieldState, obj, q, q_entry, plan: JointPass, seed: int) -> np.ndarray:
        """Retry, stage vetting and limb scan after the coarse pass ``plan`` (scored by
        ``obj``, entered at ``q_entry``, ended at ``q``); a moved limb gets the pass again,
        its torso having fitted the old one. Records ``revetted`` and ``limb_scan`` on the
        history; adds the fine evaluations of the undo judgement to ``state.evaluations``.
        """
        q, value = self.retry(state, obj, q, state.history[-1]["score"], q_entry, plan, seed)
        q, value, swapped = self.hierarchy.vet_stages(obj, q, value, state.candidates, seed)
        q_vetted = q
        q, moved = self.scan_limbs(obj, q, value, state.q_start, state.lo, state.hi, seed)
        if swapped:
            state.history[-1]["revetted"] = swapped
        if moved:
            state.history[-1]["limb_scan"] = moved
        if moved or swapped:
            q = self.runner.run(state, obj, q, plan, seed, stage="rescan")
        if moved:
            q, m = self.undo_scan(state, obj, q, q_vetted, plan, seed)
            state.evaluations += m
        return q

    def retry(self, state: FieldState, obj, q, score: float, q_entry, plan: JointPass, seed: int):
        """The coarse pass again from pass 0's other candidates (``state.candidates`` but
        ``q_entry``, the pose it started from; the last candidate first), where its end
        score ``score`` is over ``checks.coarse_retry`` times that of the last fields
        (:func:`coarse_reference`), until an end is back within that bound.

        Returns ``(q, score)``: the end with the lowest score (``q`` if no retry beats it).
        Each retry is a ``stage="retry"`` record of the history, the kept one marked
        ``kept``; the BFGS estimate carried to the next pass is the kept end's. Each try runs
        with the pass's own effort and seed, so ``stepping`` retries too.
        """
        ref = coarse_reference(state.previous)
        limit = self.config.checks.coarse_retry
        if not (limit > 0 and ref is not None and score > limit * ref):
            return q, score
        history, cands = state.history, state.candidates
        best = (score, q, None, state.hinv)
        tried = [q_entry]
        for k in reversed(range(len(cands))):  # the whole body's silhouettes first, the start last
            if any(np.array_equal(cands[k], t) for t in tried):
                continue
            tried.append(cands[k])
            state.hinv = None  # each try starts as the pass did, from the image-motion metric
            qr = self.runner.run(state, obj, cands[k].copy(), plan, seed, stage="retry", candidate=k, reference=ref)
            if history[-1]["score"] < best[0]:
                best = (history[-1]["score"], qr, len(history) - 1, state.hinv)
            if best[0] <= limit * ref:  # back in line with the last fields: no more tries
                break
        state.hinv = best[3]
        if best[2] is not None:
            history[best[2]]["kept"] = True
        return best[1], best[0]

    def scan_limbs(self, obj, q, value: float, q_start, lo, hi, seed: int):
        """Each limb-stage angle in turn, scored by ``obj`` on a grid around its start
        estimate (``checks.limb_scan_deg`` either side, ``limb_scan_step_deg`` apart), the
        other variables held; the best grid value replaces the current one if it scores
        lower by ``limb_scan_margin`` (relative) and also at a second render seed.

        Run after the coarse pass, once the torso is refined (scanned with the torso at its
        start estimate, the colour can prefer a limb that hides the torso's error). Grid
        values within ``limb_scan_skip`` grid steps of the current value are not scored. If
        the current value's neighbours half a grid step away score no worse than the grid's
        best (the limb on the wall of a well narrower than the grid), the better neighbour is
        taken instead. At most ``2 x limb_scan_deg / limb_scan_step_deg + 4`` evaluations
        per limb angle.

        Returns
        -------
        q : ndarray, shape (n,)
        moved : dict
            Variable name -> change kept (deg), for the variables that moved to the grid.
        """
        c = self.config.checks
        moved = {}
        if c.limb_scan_deg <= 0 or c.limb_scan_step_deg <= 0:
            return q, moved
        half, step = math.radians(c.limb_scan_deg), math.radians(c.limb_scan_step_deg)
        offsets = np.arange(-half, half + 1e-9, step)
        for stage in self.plan.stages[1:]:
            for i in self.V.indices(stage.variables):
                if not self.V.variables[i].is_angle:
                    continue
                best, x0 = value, q[i]
                for x in np.unique(np.clip(q_start[i] + offsets, lo[i], hi[i])):
                    if abs(x - q[i]) < c.limb_scan_skip * step:
                        continue  # the incumbent, and with limb_scan_skip >= 1 its own basin
                    trial = q.copy()
                    trial[i] = x
                    v = obj.value(trial, seed)
                    if v < best:
                        best, bx = v, x
                if best < value * (1.0 - c.limb_scan_margin):
                    # the incumbent may sit on the wall of a well narrower than the grid (an
                    # arm along the line of sight): its neighbours half a grid step away
                    # stand for its basin, and the nearer of the two minima wins a tie
                    near = [(obj.value(with_values(q, i, x), seed), x)
                            for x in np.clip(x0 + np.array([-0.5, 0.5]) * step, lo[i], hi[i]) if x != x0]  # fmt: skip
                    vn, xn = min(near, default=(np.inf, x0))
                    if vn <= best:
                        if vn < value:
                            q, value = with_values(q, i, xn), vn
                        continue
                    # by a margin, and confirmed at a second seed: a limb that the score
                    # barely sees scores the same anywhere, and one seed's noise can move it
                    trial = with_values(q, i, bx)
                    if obj.value(trial, seed + 1) < obj.value(q, seed + 1):
                        q, value = trial, best
                        moved[self.V.variables[i].name] = round(math.degrees(bx - x0), 2)
        return q, moved

    def undo_scan(self, state: FieldState, obj, q, q_vetted, plan: JointPass, seed: int):
        """A limb scan's move must also beat the coarse pass repeated without it (from
        ``q_vetted``), judged at ``render.scale`` with ``checks.pick_fine`` (else by ``obj``):
        with the torso still wrong after the coarse pass, a limb can compensate for it.

        The repeated pass is a ``stage="unscanned"`` record, marked ``kept`` where it wins.
        Returns the pose kept and the fine evaluations spent judging.
        """
        cfg = self.config
        hinv = state.hinv  # the BFGS curvature that the kept pass hands to the fine one
        alt = self.runner.run(state, obj, q_vetted, plan, seed, stage="unscanned")
        fine = cfg.checks.pick_fine
        judge = self.views.objective(state.frame, cfg.render.scale, None, state.q_start) if fine else obj
        n0 = judge.evaluations
        undo = judge.value(alt, seed) < judge.value(q, seed)
        state.history[-1]["kept"] = bool(undo)
        if not undo:
            state.hinv = hinv
        return (alt if undo else q), (judge.evaluations - n0 if judge is not obj else 0)
