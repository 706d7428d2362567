"""Pass 0 of a field: the paper's hierarchy placed on part-colour silhouettes, and the
colour score's pick among its candidates (:class:`Hierarchy`).

The stage plan (Yeadon, Trewartha & Knight 2004) tracks the torso first, then the limbs
outward, each stage drawing only its own and earlier stages' segments. The part silhouettes
(:meth:`mitrack.score.fieldview.FieldView.part_silhouette`) give a basin as wide as a limb's
reach, the colour score one a limb's width; so the silhouettes place each stage and then the
whole body, and the colour score picks among the candidates (:meth:`Hierarchy.pick`) and vets
their limb stages (:meth:`Hierarchy.vet_stages`). Measurements: docs/tracking.md, *The loop*.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..optimise import search
from .config import TrackConfig
from .phases import FieldState

__all__ = ["Hierarchy", "RIDE_ALONG"]

#: Variable groups whose later stages do not hide their segments (see Hierarchy.stage_segments).
RIDE_ALONG = ("pelvis", "trunk", "head")

#: Names of pass 0's candidates, in the order of ``FieldState.candidates``.
CANDIDATES = ("start", "stages", "all")


class Hierarchy:
    """Pass 0 of every field of a run.

    Parameters
    ----------
    config : TrackConfig
    body : mitrack.body.model.Body
        The tracked body (its segments, ancestors and pose variables).
    plan : mitrack.data.dataset.StagePlan
        The stages, in order.
    tracked : ndarray of int
        Indices of the plan's variables.
    base_steps : ndarray, shape (n,)
        Pass 0's increments per variable (m, rad).
    views : object
        Gives ``view(frame, scale, q_window)`` and ``objective(frame, scale, segments,
        q_window)`` (:class:`mitrack.track.tracker.Tracker`).
    """

    def __init__(self, config: TrackConfig, body, plan, tracked, base_steps, views):
        self.config, self.body, self.plan, self.tracked = config, body, plan, tracked
        self.base_steps, self.views = base_steps, views
        self.V = body.variables
        self.kinds = np.array([v.kind for v in self.V])

    def stage_segments(self, k: int) -> list:
        """Segments drawn at stage ``k`` (no limbs while the torso is tracked): every segment
        whose chain from the root holds no *limb* variable that a later stage tracks.
        Untracked segments ride along, and so do the trunk and head while a later stage
        tracks their joints (at their current values): drawn alone, the pelvis's
        torso-coloured pixels fit anywhere on the target's torso."""
        later = set(self.plan.variables) - set(self.plan.cumulative(k))
        moved_later = {self.V[n].segment for n in later if self.V[n].group not in RIDE_ALONG}
        keep = []
        for i in range(len(self.body.segments)):
            chain = [i, *self.body.ancestors(i)]
            if not any(self.body.segments[j].name in moved_later for j in chain):
                keep.append(i)
        return keep

    def run(self, state: FieldState, q: np.ndarray) -> np.ndarray:
        """Pass 0 from ``q`` (the start estimate) at the coarse scale.

        Each stage is placed on the part silhouettes with its segments drawn, then the
        whole body (all tracked variables, the torso's twist and position now pinned by the
        limbs); the colour score picks among the start estimate, the stages' result and the
        whole body's (:meth:`pick`). Sets ``state.candidates``; returns the pose picked
        (``q`` itself without ``hierarchy.silhouette``).
        """
        cfg = self.config
        if not cfg.hierarchy.silhouette:
            return q
        frame, first = state.frame, cfg.first_scale
        for s, stage in enumerate(self.plan.stages):
            q = self.align_parts(state, q, self.V.indices(stage.variables), s, state.seed + 11 * s, stage.name)
        obj = self.views.objective(frame, first, None, state.q_start)
        seed = state.seed + 97
        q_parts = self.align_parts(state, q, self.tracked, None, seed, "all")
        # the colour score picks (monotone; the part chamfer's own minimum can be centimetres off)
        state.candidates = [state.q_start, q, q_parts]
        q, kept, swapped, n = self.pick(frame, obj, state.candidates, state.q_start, seed)
        state.history[-1]["kept"] = kept
        if swapped:
            state.history[-1]["swapped"] = swapped
        state.evaluations += obj.evaluations + n
        return q

    def align_parts(self, state: FieldState, q, idx, s, seed: int, name: str) -> np.ndarray:
        """Wide-basin placement of a stage: part-colour silhouettes, grid scan then stepping.

        The stage's variables ``idx`` are scanned one at a time on a grid
        (``hierarchy.scan_deg`` / ``scan_m`` either side, ``scan_step_*`` apart; with the
        whole body drawn, ``s`` None, only the body's orientation) and then refined by
        downhill stepping, both on the part silhouettes with stage ``s``'s segments drawn.
        Appends a ``phase="parts"`` record (``chamfer_px``: the mean chamfer distance,
        pixels). Returns the placed pose.
        """
        h = self.config.hierarchy
        t0 = time.perf_counter()
        view = self.views.view(state.frame, self.config.first_scale, state.q_start)
        segs = None if s is None else self.stage_segments(s)
        f = view.part_silhouette(segs)
        lo, hi = state.lo, state.hi
        cand, n = q, 0
        if h.scan_deg > 0 or h.scan_m > 0:
            ang = np.array([self.V.variables[i].is_angle for i in idx])
            half = np.where(ang, math.radians(h.scan_deg), h.scan_m)
            step = np.where(ang, math.radians(h.scan_step_deg), h.scan_step_m)
            # with the whole body drawn only the body's orientation is scanned (the torso-only
            # stage cannot see its twist); a limb scanned there could jump to a far minimum
            # where another limb hides it (one thigh over the other when the legs are together)
            sel = (half > 0) & ((self.kinds[idx] == "orientation") if s is None else True)
            if sel.any():
                sc = search.grid_scan(f, cand, idx[sel], half[sel], step[sel], lo, hi, seed)
                cand, n = sc.q, sc.evaluations
        st = search.downhill_stepping(f, cand, idx, 4.0 * self.base_steps[idx], lo, hi, seed, levels=3, refine=False)
        state.history.append({"pass": 0, "stage": name, "phase": "parts", "kept": True,
                              "chamfer_px": float(st.score), "evaluations": n + st.evaluations,
                              "seconds": time.perf_counter() - t0, "q": [float(x) for x in st.q[idx]]})  # fmt: skip
        return st.q

    def pick(self, frame: int, coarse, cands: list, q_start, seed: int):
        """The colour score picks the best of pass 0's candidates (start estimate, stages,
        whole body), then vets its stages (:meth:`vet_stages`).

        The score is taken at ``render.scale`` with ``checks.pick_fine``, else with
        ``coarse`` (pass 0's coarse objective): the coarse score can prefer a start estimate
        whose twist is far off.

        Returns
        -------
        q : ndarray, shape (n,)
        kept : str
            ``"start"``, ``"stages"`` or ``"all"``: the candidate picked.
        swapped : list of str
            The stages swapped in from other candidates.
        evaluations : int
            Forward evaluations at ``render.scale`` (0 without ``pick_fine``).
        """
        cfg = self.config
        fine = cfg.checks.pick_fine
        pick = self.views.objective(frame, cfg.render.scale, None, q_start) if fine else coarse
        vals = [pick.value(c, seed) for c in cands]
        best = int(np.argmin(vals))
        q, _, swapped = self.vet_stages(pick, cands[best], vals[best], cands, seed, torso=fine)
        return q, CANDIDATES[best], swapped, (pick.evaluations if pick is not coarse else 0)

    def vet_stages(self, obj, q, value: float, cands: list, seed: int, torso: bool = False):
        """Limb stage by limb stage, the colour score vets the chosen pose's variables
        against every other candidate's values for them.

        The candidates are whole poses, so one wrong limb can ride along with a better
        torso. A stage's variables are swapped in only where that lowers ``obj``'s score
        (monotone); at most ``(stages - 1) x 2`` evaluations (up to 4 more with ``torso``).
        The first (torso) stage is vetted only with ``torso`` (the fine score's pick), its
        orientation and position apart, and never from the start estimate: extrapolated,
        not fitted to the field, its torso can score better while far off in twist.

        Returns
        -------
        q : ndarray, shape (n,)
        value : float
            Its score by ``obj``.
        swapped : list of str
            ``"STAGE<-CANDIDATE"`` (``"STAGE.KIND<-CANDIDATE"`` for the torso) per swap kept.
        """
        names = list(CANDIDATES)
        swapped = []
        groups = []
        if torso and self.plan.stages:
            first = self.plan.stages[0]
            fidx = np.asarray(self.V.indices(first.variables))
            kinds = [k for k in ("orientation", "translation") if (self.kinds[fidx] == k).any()]
            groups = [(f"{first.name}.{k}", fidx[self.kinds[fidx] == k], names[1:]) for k in kinds]
        groups += [(stage.name, self.V.indices(stage.variables), names) for stage in self.plan.stages[1:]]
        for gname, sidx, among in groups:
            for name, c in zip(names, cands):
                if name not in among or np.array_equal(c[sidx], q[sidx]):
                    continue
                trial = q.copy()
                trial[sidx] = c[sidx]
                v = obj.value(trial, seed)
                if v < value:
                    q, value = trial, v
                    swapped.append(f"{gname}<-{name}")
        return q, value, swapped
