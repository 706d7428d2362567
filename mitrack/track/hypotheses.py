"""Hypotheses along the images' soft directions: a lost field's second recovery.

A field can be lost in a valley that the images barely see. In the piked somersault filmed by
three cameras, trunk flexion trades against the somersault and the thighs: the outline stays
nearly the truth's, the line from the lost pose to the truth descends all the way, but its
slope is drowned by the gradients' noise, and the passes stop where they are
(docs/results.md, *Piked, lamps on the left*). The limb-chain scan of
:meth:`mitrack.track.loss.LossCheck.recover` does not reach such a trade: it moves a limb, not
the trunk against the pelvis.

:func:`soft_hypotheses` samples the valley instead. The outline-motion metric
(:func:`mitrack.score.metric.motion_metric`) at the lost pose names the combinations of the
tracked variables that move the outline least. From the lost pose, a start is placed along each
of the ``checks.recover_directions`` softest ones, both ways, far enough to leave the valley's
noisy floor (``checks.recover_reach_deg`` on the variable moving most, positions in proportion
to their increments), and the last fine pass runs from each. The end whose score is lowest
(mean over two render seeds at the loss check's sample count, all in one window made at the
lost pose) is the hypothesis the loss check judges (:meth:`mitrack.track.tracker.Tracker.check_field`).
The passes run without the motion prior: it would pull every start back to the previous field's
pose, whose trade a lost track carries on.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..score.metric import motion_metric
from .config import JointPass
from .loss import CHECK_SPP

__all__ = ["soft_hypotheses"]

#: Seed offsets of the hypotheses' passes and of the scores that rank their ends.
PASS_SEED, RANK_SEED = 307, 331
#: Render seeds averaged per ranking score.
RANK_SEEDS = 2


def soft_hypotheses(tracker, state, q: np.ndarray) -> tuple[np.ndarray | None, dict, dict]:
    """The last fine pass from starts along the outline's softest directions at lost pose ``q``.

    Parameters
    ----------
    tracker : mitrack.track.tracker.Tracker
    state : mitrack.track.phases.FieldState
        The lost field's state: its bounds and seed (its history, SEs and BFGS estimate are
        left alone; its evaluations grow by the passes').
    q : ndarray, shape (n,)
        The lost pose (m, rad).

    Returns
    -------
    q_best : ndarray or None
        The end scoring lowest, if it scores below ``q`` (else None).
    se : dict
        That end's standard errors from its pass's refinement (empty without one).
    record : dict
        ``phase = "hypotheses"``: per start its ``direction`` (0: softest), ``sign`` and the
        end's ``score``, the lost pose's ``score``, ``seconds``.
    """
    t0 = time.perf_counter()
    cfg = tracker.config
    scale = cfg.render.scale
    idx = np.asarray(tracker.tracked)
    last = JointPass(max(len(cfg.joint_passes), 1), scale, cfg.fine.iterations, cfg.refine.rounds)
    steps = tracker.base_steps[idx] * last.shrink
    tracker.forget_view(state.frame, scale)  # the window is made at the lost pose (the passes' margin)
    obj = tracker.objective(state.frame, scale, None, q)
    _, U = np.linalg.eigh(motion_metric(obj.scene, q, idx, steps) * np.outer(steps, steps))
    reach = math.radians(cfg.checks.recover_reach_deg) / (math.radians(cfg.start.step_deg) * last.shrink)

    def rank(x) -> float:
        return float(np.mean([obj.image_value(x, state.seed + RANK_SEED + s, CHECK_SPP) for s in range(RANK_SEEDS)]))

    best, best_score, best_se = None, rank(q), {}
    record = {"pass": 0, "stage": "hypotheses", "phase": "hypotheses", "score": best_score, "starts": []}
    for j in range(min(cfg.checks.recover_directions, len(idx))):
        d = U[:, j] / np.abs(U[:, j]).max()
        for sign in (1, -1):
            q0 = np.array(q, float)
            q0[idx] += sign * reach * steps * d
            scratch = replace(state, history=[], se={}, hinv=None, q_final=None, prior=None, evaluations=0)
            seed = state.seed + PASS_SEED + 2 * j + (sign < 0)
            end = tracker.passes.run(scratch, obj, np.clip(q0, state.lo, state.hi), last, seed, stage="hypothesis")
            score = rank(end)
            record["starts"].append({"direction": j, "sign": sign, "score": score})
            if score < best_score:
                best, best_score, best_se = end, score, scratch.se
    state.evaluations += obj.evaluations
    tracker.forget_view(state.frame, scale)  # nothing after it is scored in the lost pose's window
    record["seconds"] = time.perf_counter() - t0
    return best, best_se, record
