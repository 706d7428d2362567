"""Pass 0 of a field: the paper's hierarchy placed on part-colour silhouettes, and the
colour score's checks of the limbs it placed (:class:`StageSearch`, a part of
:class:`mitrack.track.tracker.Tracker`).

The part silhouettes (:meth:`mitrack.score.fieldview.FieldView.part_silhouette`) give a basin
as wide as a limb's reach, the colour score one a limb's width; so the silhouettes place
each stage, the colour at the fine scale picks among the candidates
(:meth:`StageSearch._pick_candidate`, :meth:`StageSearch._vet_stages`), and
after the coarse joint pass a colour grid checks every limb angle
(:meth:`StageSearch._scan_limbs`). Measurements: docs/tracking.md, *The loop*.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..optimise import search
from ..optimise.descent import _with

__all__ = ["StageSearch"]

#: Variable groups whose later stages do not hide their segments (see StageSearch.stage_segments).
RIDE_ALONG = ("pelvis", "trunk", "head")


class StageSearch:
    """Pass-0 methods of :class:`mitrack.track.tracker.Tracker` (they use its ``config``, ``V``,
    ``plan``, ``kinds``, ``base_steps``, ``body`` and :meth:`view`)."""

    def stage_segments(self, k: int) -> list:
        """Segments drawn at stage ``k`` (Yeadon et al. 2004: no limbs while the torso is
        tracked): every segment whose chain from the root holds no *limb* variable that a
        later stage tracks. Untracked segments ride along, and so do the trunk and head
        while a later stage tracks their joints (at their current values): with the
        star jump's abdomen flexion in a later stage, the pelvis stage drew the pelvis
        alone, whose torso-coloured pixels then fitted on the target's chest, 191 mm high."""
        later = set(self.plan.variables) - set(self.plan.cumulative(k))
        moved_later = {self.V[n].segment for n in later if self.V[n].group not in RIDE_ALONG}
        keep = []
        for i in range(len(self.body.segments)):
            chain = [i, *self.body.ancestors(i)]
            if not any(self.body.segments[j].name in moved_later for j in chain):
                keep.append(i)
        return keep

    def _pick_candidate(self, frame, coarse, cands, q_start, seed):
        """The colour score picks the best of pass 0's candidates (start estimate, stages,
        whole body), then vets its limb stages (:meth:`_vet_stages`).

        The score is taken at ``scale`` with ``pick_fine``, else with ``coarse`` (the
        coarse objective of pass 0). In the half-twist's field 7 (render seed 1) the coarse
        score preferred the start estimate, its twist 21 deg short, to the stages' pose,
        0.5 deg off (0.0320 against 0.0338); at 0.5 scale the stages' pose scored lower
        (0.0299 against 0.0322). Picked at the coarse scale, the field ended 17 deg off.

        Returns
        -------
        q : ndarray, shape (n,)
        kept : str
            ``"start"``, ``"stages"`` or ``"all"``: the candidate picked.
        swapped : list of str
            The limb stages swapped in from other candidates.
        evaluations : int
            Forward evaluations at ``scale`` (0 without ``pick_fine``).
        """
        cfg = self.config
        pick = self.objective(frame, cfg.scale, None, q_start) if cfg.pick_fine else coarse
        vals = [pick.value(c, seed) for c in cands]
        best = int(np.argmin(vals))
        q, _, swapped = self._vet_stages(pick, cands[best], vals[best], cands, seed, torso=cfg.pick_fine)
        return q, ["start", "stages", "all"][best], swapped, (pick.evaluations if pick is not coarse else 0)

    def _vet_stages(self, obj, q, value, cands, seed, torso=False):
        """Limb stage by limb stage, the colour score vets the chosen pose's variables
        against every other candidate's values for them (start estimate, hierarchy, whole
        body).

        The candidates are whole poses, so one wrong limb can ride along with a better
        torso: in the half-twist's field 1 (render seed 2) the part silhouettes swung both
        arms from 170 deg, where they were, to the 200 deg bound, and the whole-body pose
        that carried them still scored best. A stage's variables are swapped in only where
        that lowers the score (monotone); costs at most ``(stages - 1) x 2`` evaluations
        (up to 4 more with ``torso``).
        The first (torso) stage is vetted only with ``torso`` (the fine score's pick), by
        variable kind (its orientation and its position separately) and never from the
        start estimate: in field 9 (seed 2, 8 spp) the fine score picked the stages' pose,
        twist 13.5 deg off, over the whole body's, whose twist was 0.6 deg off but its
        pelvis 16 mm to the side; the coarse pass kept the twist 11 deg off and an arm
        followed it 41 deg off. The start estimate's torso, extrapolated, not fitted to
        the field, scored better where it was 17 deg off in twist, at the coarse scale
        (field 7, seed 1; final score 0.0221 against 0.0175) and at the fine one (field 7,
        seed 2, 8 spp: 20 deg off, and the field ended 14 deg off).

        Returns
        -------
        q : ndarray, shape (n,)
        value : float
            Its score by ``obj``.
        swapped : list of str
            ``"STAGE<-CANDIDATE"`` (``"STAGE.KIND<-CANDIDATE"`` for the torso) for every
            swap kept.
        """
        names = ["start", "stages", "all"]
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

    def _scan_limbs(self, obj, q, value, q_start, lo, hi, seed):
        """Each limb-stage angle in turn, scored by the colour on a grid around its start
        estimate (``limb_scan_deg`` either side, ``limb_scan_step_deg`` apart), the other
        variables held; the best grid value replaces the current one if it scores lower.
        Run after the coarse joint pass, when the torso is refined.

        The part silhouettes can hold a limb in a false minimum that every candidate of
        pass 0 shares: in the half-twist's field 2 (render seed 0, 2026-12-17) the
        whole-body chamfer swung the left thigh from 42 to 92 deg (truth 32), where it
        also scored lower than the hierarchy's 42 deg, and the coarse colour score has a
        barrier between 60 and 75 deg. Scanned in pass 0 instead, with the torso still at
        its start estimate, field 8 lost an arm: the colour there preferred the right arm
        40 deg down the side, also at 0.5 scale. A move must lower the score by
        ``limb_scan_margin`` (relative) and also at a second render seed: in field 5
        (seed 1, baked indirect light) the left arm scored 0.01528 at 46 deg off against
        0.01529 where it was, 3 deg off (0.07 %), within noise at other seeds too, and it
        was moved. Before that, the limb's value half a grid step either side must score
        worse than the grid's best: in field 5 (seed 1, valley steps by subspace Newton) the
        left arm sat 5.7 deg off on the wall of a well 10 deg wide (the arm along a line of
        sight), and the grid's 46 deg off scored lower than the wall but not than the well
        (0.01528 against 0.01534 and 0.01492, 8 spp); the nearer point is taken instead
        where it improves. Costs at most ``2 x limb_scan_deg / limb_scan_step_deg + 4``
        coarse evaluations per limb angle.

        Returns
        -------
        q : ndarray, shape (n,)
        moved : dict
            Variable name -> change kept (deg), for the variables that moved.
        """
        cfg = self.config
        moved = {}
        if cfg.limb_scan_deg <= 0 or cfg.limb_scan_step_deg <= 0:
            return q, moved
        half, step = math.radians(cfg.limb_scan_deg), math.radians(cfg.limb_scan_step_deg)
        offsets = np.arange(-half, half + 1e-9, step)
        for stage in self.plan.stages[1:]:
            for i in self.V.indices(stage.variables):
                if not self.V.variables[i].is_angle:
                    continue
                best, x0 = value, q[i]
                for x in np.unique(np.clip(q_start[i] + offsets, lo[i], hi[i])):
                    if abs(x - q[i]) < cfg.limb_scan_skip * step:
                        continue  # the incumbent, and with limb_scan_skip >= 1 its own basin
                    trial = q.copy()
                    trial[i] = x
                    v = obj.value(trial, seed)
                    if v < best:
                        best, bx = v, x
                if best < value * (1.0 - cfg.limb_scan_margin):
                    # the incumbent may sit on the wall of a well narrower than the grid (an
                    # arm along the line of sight): its neighbours half a grid step away
                    # stand for its basin, and the nearer of the two minima wins a tie
                    near = [(obj.value(_with(q, i, x), seed), x)
                            for x in np.clip(x0 + np.array([-0.5, 0.5]) * step, lo[i], hi[i]) if x != x0]  # fmt: skip
                    vn, xn = min(near, default=(np.inf, x0))
                    if vn <= best:
                        if vn < value:
                            q, value = _with(q, i, xn), vn
                        continue
                    # by a margin, and confirmed at a second seed: a limb that the score
                    # barely sees scores the same anywhere, and one seed's noise (0.07 %)
                    # once moved such an arm by 49 deg
                    trial = _with(q, i, bx)
                    if obj.value(trial, seed + 1) < obj.value(q, seed + 1):
                        q, value = trial, best
                        moved[self.V.variables[i].name] = round(math.degrees(bx - x0), 2)
        return q, moved

    def _undo_scan(self, frame, obj, q, q_vetted, q_start, lo, hi, seed, effort, history, se, record):
        """A limb scan's move must also beat the coarse pass repeated without it, judged at
        ``scale`` with ``pick_fine`` (else by ``obj``). With the torso still wrong after the
        coarse pass, a limb can compensate for it: in the half-twist's field 9 (render seed 1,
        no coarse refinement) the twist was 12 deg off and the scan moved the right arm 42 deg
        down the side, where the repeated pass left it. Returns the pose kept and the fine
        evaluations spent judging. ``effort``: ``(shrink, iterations, rounds)`` of the pass."""
        cfg = self.config
        hinv = self._hinv  # the BFGS curvature that the kept pass hands to the fine one
        alt, _ = self._optimise(obj, q_vetted, self.tracked, effort[0], lo, hi, seed, effort[1], effort[2],
                                history, se, record)  # fmt: skip
        judge = self.objective(frame, cfg.scale, None, q_start) if cfg.pick_fine else obj
        n0 = judge.evaluations
        undo = judge.value(alt, seed) < judge.value(q, seed)
        history[-1]["kept"] = bool(undo)
        if not undo:
            self._hinv = hinv
        return (alt if undo else q), (judge.evaluations - n0 if judge is not obj else 0)

    @staticmethod
    def _coarse_reference(previous) -> float | None:
        """Median over the last three fields of the coarse joint pass's end score (pass 1,
        whole body; the lowest of its retries where there were any), None before the
        second field."""
        ends = []
        for r in previous[-3:]:
            scores = [h["score"] for h in r.history
                      if h.get("pass") == 1 and h.get("stage") in ("all", "retry") and "score" in h]  # fmt: skip
            if scores:
                ends.append(min(scores))
        return float(np.median(ends)) if ends else None

    def _retry_coarse(self, obj, q, score, q_entry, cands, previous, effort, lo, hi, seed, history, se, record):
        """The coarse joint pass again from pass 0's other candidates (``cands`` but
        ``q_entry``, the pose it started from; the last candidate first), where its end
        score ``score`` is over ``coarse_retry`` times that of the last fields
        (:meth:`_coarse_reference`), until an end is back within that bound.

        Returns ``(q, score)``: the end with the lowest score (``q`` if no retry beats
        it). Each retry is a ``stage="retry"`` record of the history, the kept one marked
        ``kept``; the BFGS estimate carried to the next pass is the kept end's. Each try is
        :meth:`_optimise` with the pass's own effort and seed, so ``stepping`` retries too.

        In the half-twist's field 9 (render seed 1) the start estimate had the twist 29 deg
        off and the hierarchy's pick the pelvis 28 mm to the side; the coarse pass from that
        pick ended with the twist 15.6 deg off, scoring 0.0175 (the truth: 0.0131; fields
        6-8: 0.0145), and the field was lost.
        """
        ref = self._coarse_reference(previous)
        limit = self.config.coarse_retry
        if not (limit > 0 and ref is not None and score > limit * ref):
            return q, score
        shrink, iterations, rounds = effort
        best = (score, q, None, self._hinv)
        tried = [q_entry]
        for k in reversed(range(len(cands))):  # the whole body's silhouettes first, the start last
            if any(np.array_equal(cands[k], t) for t in tried):
                continue
            tried.append(cands[k])
            self._hinv = None  # each try starts as the pass did, from the image-motion metric
            qr, _ = self._optimise(obj, cands[k].copy(), self.tracked, shrink, lo, hi, seed, iterations, rounds,
                                   history, se, dict(record, stage="retry", candidate=k, reference=ref))  # fmt: skip
            if history[-1]["score"] < best[0]:
                best = (history[-1]["score"], qr, len(history) - 1, self._hinv)
            if best[0] <= limit * ref:  # back in line with the last fields: no more tries
                break
        self._hinv = best[3]
        if best[2] is not None:
            history[best[2]]["kept"] = True
        return best[1], best[0]

    def _align_parts(self, frame, scale, q_start, q, idx, s, lo, hi, seed, check, history, name):
        """Wide-basin start of a stage: part-colour silhouettes, grid scan then stepping.

        The stage's variables are scanned one at a time on a grid (``scan_deg`` /
        ``scan_m`` either side, ``scan_step_*`` apart) and then refined by downhill stepping,
        both on :meth:`FieldView.part_silhouette` with the stage's segments drawn (all with
        ``s`` None). With a ``check`` objective the answer is kept only if its colour score
        agrees (the stage stays monotone).
        """
        cfg = self.config
        t0 = time.perf_counter()
        view = self.view(frame, scale, q_start)
        segs = None if s is None else self.stage_segments(s)
        f = view.part_silhouette(segs)
        cand, n = q, 0
        if cfg.scan_deg > 0 or cfg.scan_m > 0:
            ang = np.array([self.V.variables[i].is_angle for i in idx])
            half = np.where(ang, math.radians(cfg.scan_deg), cfg.scan_m)
            step = np.where(ang, math.radians(cfg.scan_step_deg), cfg.scan_step_m)
            # with the whole body drawn only the body's orientation is scanned (the torso-only
            # stage cannot see its twist); a limb scanned there could jump to a far minimum
            # where another limb hides it (one thigh over the other when the legs are together)
            sel = (half > 0) & ((self.kinds[idx] == "orientation") if s is None else True)
            if sel.any():
                sc = search.grid_scan(f, cand, idx[sel], half[sel], step[sel], lo, hi, seed)
                cand, n = sc.q, sc.evaluations
        st = search.downhill_stepping(f, cand, idx, 4.0 * self.base_steps[idx], lo, hi, seed, levels=3, refine=False)
        keep = True if check is None else check.value(st.q, seed) < check.value(q, seed)
        history.append({"pass": 0, "stage": name, "phase": "parts", "kept": bool(keep),
                        "chamfer_px": float(st.score), "evaluations": n + st.evaluations,
                        "seconds": time.perf_counter() - t0, "q": [float(x) for x in st.q[idx]]})  # fmt: skip
        return st.q if keep else q
