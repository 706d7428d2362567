"""A field's loss check and its recovery (:class:`LossCheck`).

After a field's passes, the silhouette check (:mod:`mitrack.score.silhouette`) renders the
result once more in every camera, whole frames at ``render.scale``, and measures in absolute
terms what the colour score only sees relative to its neighbours: model pixels outside the
target's silhouette and target body pixels the model does not explain. A camera where either
opened region exceeds ``checks.lost_cm2`` makes the field *lost*, with the camera, the region
and the body segment it lies on as the reason.

A lost field is searched again (``checks.recover``): the variables of the implicated segments'
limb chains are scanned wide on the part-colour silhouettes with the whole body drawn, and the
joint passes run again from the scan's result; the pose whose check is better is kept (fewer
square centimetres off; the colour score between equals). A field still lost afterwards is
searched from hypotheses along the outline's soft directions (:mod:`mitrack.track.hypotheses`),
and if still lost stays flagged, with its reason, in ``track.csv``.
"""

from __future__ import annotations

import math

import numpy as np

from ..render.renderer import Renderer
from ..score.silhouette import view_mismatch
from .phases import FieldState, joint_passes

__all__ = ["LossCheck"]

#: Samples per pixel of the check's renders (at least; the images' own noise level or lower).
CHECK_SPP = 16
#: Seed offset of the check's renders (added to the field's seed; other phases use others).
CHECK_SEED = 53


class LossCheck:
    """The silhouette check of a field's result, and the recovery of a lost field.

    Parameters
    ----------
    tracker : mitrack.track.tracker.Tracker
        Gives the scenes, targets and plates per scale, the hierarchy and the pass runner.
    """

    def __init__(self, tracker):
        self.tracker = tracker
        self.config = tracker.config
        self._renderer = None
        self._part_segment = self._limb_parts = None
        #: (frame, pose bytes) -> the check's renders of that pose: (images, label maps) per
        #: camera, kept for the field's output images (:meth:`renders_of`); one frame at a time
        self._renders: dict = {}

    @property
    def enabled(self) -> bool:
        return self.config.checks.lost_cm2 > 0

    def _setup(self):
        scene = self.tracker.scene(self.config.render.scale)
        if self._renderer is None:
            self._renderer = Renderer(scene)
            mesh = scene.mesh
            self._part_segment = np.asarray(mesh.segment[mesh.part_first_vertex()], np.int64)
            torso = self._torso_segments()
            self._limb_parts = np.array([scene.body.segments[i].name not in torso for i in self._part_segment])
        return scene, self._renderer

    def check(self, frame: int, q: np.ndarray, seed: int) -> dict:
        """The silhouette check of pose ``q`` (m, rad) in ``frame``.

        Returns
        -------
        dict
            ``lost`` (bool), ``reason`` (str, empty when not lost), ``excess`` (the largest
            region of any camera over its limit; above 1: lost) and ``views``: per camera
            ``outside_cm2``, ``unexplained_cm2`` and the segments they lie on.
        """
        c = self.config.checks
        scene, r = self._setup()
        scene.set_pose(q)
        verts = scene.world_vertices(q)
        targets = self.tracker.targets(frame, self.config.render.scale)
        plates = self.tracker.plate(self.config.render.scale)
        names = [s.name for s in scene.body.segments]
        views, worst, reason = [], 0.0, ""
        renders = ([], [])
        for k, cam in enumerate(scene.cameras):
            mpp = max(float(np.median(cam.depth(verts))), 0.5) / cam.fx
            # the model's foreground is thresholded like the target's: its noise must be no higher
            image, labels = r.image(k, spp=max(CHECK_SPP, self.config.render.spp), seed=seed + k), r.labels(k)
            renders[0].append(image)
            renders[1].append(labels)
            limbs = self._limb_parts if self._limb_parts.any() else None
            vm = view_mismatch(cam.name, targets[k], plates[k], image, labels, self._part_segment, mpp,
                               c.lost_opening_mm / 1000.0, limbs)  # fmt: skip
            seg_o, seg_u = vm.outside_segment, vm.unexplained_segment
            rec = {"camera": cam.name, "outside_cm2": round(vm.outside_m2 * 1e4, 1),
                   "unexplained_cm2": round(vm.unexplained_m2 * 1e4, 1),
                   "outside_segment": None if seg_o is None else names[seg_o],
                   "unexplained_segment": None if seg_u is None else names[seg_u]}  # fmt: skip
            views.append(rec)
            for what in ("outside", "unexplained"):
                excess = rec[f"{what}_cm2"] / c.lost_cm2 if c.lost_cm2 > 0 else 0.0
                if excess > worst:
                    worst = excess
                    text = ("model outside the target's silhouette" if what == "outside"
                            else "target body the model does not explain")  # fmt: skip
                    reason = (f"camera {cam.name}: {rec[f'{what}_cm2']:.0f} cm2 of {text} at "
                              f"{rec[f'{what}_segment']} (limit {c.lost_cm2:g})")  # fmt: skip
        if any(f != frame for f, _ in self._renders):
            self._renders.clear()
        self._renders[(frame, np.asarray(q, float).tobytes())] = renders
        lost = worst > 1.0
        return {"lost": bool(lost), "reason": reason if lost else "", "excess": round(worst, 3), "views": views}

    def renders_of(self, frame: int, q) -> tuple | None:
        """The check's renders of pose ``q`` (m, rad) in ``frame``, if it checked that very pose
        in the frame it checked last: (model images, label maps), one per camera of
        ``render.scale``'s scene (linear RGB (H, W, 3) float32; part index, -1 off the body).
        Else None."""
        return self._renders.get((frame, np.asarray(q, float).tobytes()))

    @staticmethod
    def better(a: dict, b: dict, score_a: float, score_b: float) -> bool:
        """Whether check ``a`` (score ``score_a``) beats check ``b``: not lost where ``b`` is, or
        lost by less (``excess``), or both not lost and a lower colour score."""
        if a["lost"] != b["lost"]:
            return not a["lost"]
        if a["lost"]:
            return a["excess"] < b["excess"]
        return score_a < score_b

    def _torso_segments(self) -> set:
        """Names of the segments the first stage (the torso's) moves."""
        tr = self.tracker
        return {tr.V[n].segment for n in tr.plan.stages[0].variables} if tr.plan.stages else set()

    def implicated(self, check: dict) -> list:
        """Tracked variable indices of the limb chains of the segments the lost views name
        (the segment, its ancestors up to the first segment of the torso's stage excluded)."""
        tr = self.tracker
        body, V = tr.body, tr.V
        names = [s.name for s in body.segments]
        torso = self._torso_segments()
        segs = set()
        for v in check["views"]:
            for key in ("outside", "unexplained"):
                seg = v[f"{key}_segment"]
                if seg is not None and v[f"{key}_cm2"] > self.config.checks.lost_cm2:
                    i = names.index(seg)
                    segs.update(names[j] for j in [i, *body.ancestors(i)] if names[j] not in torso)
                    if not segs:  # the torso itself is off: its stage
                        segs.update(torso)
        return [i for i in tr.tracked if V.variables[i].segment in segs]

    def recover(self, state: FieldState, q: np.ndarray, check: dict):
        """Search a lost field again from a wide scan of its implicated limb chains.

        The implicated variables (:meth:`implicated`; all tracked ones if none) are scanned on
        the part-colour silhouettes (``checks.recover_scan_deg`` either side, at pass 0's
        scan spacing, the whole body drawn), then the joint passes run from the scanned pose.

        The repeated passes' records in ``state.history`` carry ``recovery = True``.

        Returns
        -------
        q : ndarray, shape (n,)
            The pose after the repeated passes.
        idx : list of int
            The variables scanned.
        """
        from ..optimise import search

        tr, cfg = self.tracker, self.config
        idx = self.implicated(check) or list(tr.tracked)
        view = tr.view(state.frame, cfg.first_scale, state.q_start)
        f = view.part_silhouette(None)
        ang = np.array([tr.V.variables[i].is_angle for i in idx])
        half = np.where(ang, math.radians(cfg.checks.recover_scan_deg), cfg.hierarchy.scan_m)
        step = np.where(ang, math.radians(cfg.hierarchy.scan_step_deg), cfg.hierarchy.scan_step_m)
        sc = search.grid_scan(f, q, np.asarray(idx), half, step, state.lo, state.hi, state.seed + 211, sweeps=2)
        state.evaluations += sc.evaluations
        state.hinv = None
        state.q_final = None
        first = len(state.history)
        q2 = joint_passes(tr, state, sc.q)
        for record in state.history[first:]:
            record["recovery"] = True  # the repeated passes, told from the field's own
        return q2, idx
