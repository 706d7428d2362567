"""One field of a tracking run: :class:`Tracker` and its :class:`FieldResult`.

The tracker holds what a run's fields share (the scenes per render scale, the field's decoded
targets, windows and background plates, the baked indirect light) and runs each field's
phases (Yeadon, Trewartha & Knight 2004; :mod:`mitrack.track.phases`):

1. the start estimate, extrapolated from the previous fields and bounded near the last one;
2. pass 0 at the coarse scale, the stage plan placed on the part-colour silhouettes and the
   colour score's pick among its candidates (:class:`mitrack.track.hierarchy.Hierarchy`);
3. the joint colour passes over all tracked variables, coarse then fine, with halved
   increments (:class:`mitrack.track.passes.PassRunner`), and after the coarse one its checks
   (:class:`mitrack.track.checks.CoarseChecks`);
4. the final score, the loss check of the result (:mod:`mitrack.track.loss`) and, with
   ``colours.update``, the part colours sampled at the result
   (:mod:`mitrack.track.colour_update`).

The run around it (checkpoints, ``track.csv``, ``--resume``) is :mod:`mitrack.track.run`;
measurements: docs/tracking.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..body.kinematics import Kinematics
from ..io.files import encode_srgb8, write_png
from ..render.indirect import bake_indirect
from ..render.renderer import Renderer, through_mask
from ..render.scene import Scene
from ..score.fieldview import FieldView
from ..score.objective import Objective
from ..score.plate import into_rendered_room
from ..score.prior import PosePrior
from .checks import CoarseChecks
from .colour_update import ColourUpdate
from .config import TrackConfig
from .hierarchy import Hierarchy
from .hypotheses import soft_hypotheses
from .loss import CHECK_SEED, LossCheck
from .passes import PassRunner
from .phases import final_score, ik_starts, joint_passes, start_estimate

__all__ = ["FieldResult", "Tracker", "check_scale", "check_scales"]


@dataclass
class FieldResult:
    """The outcome of one field (also the checkpoint record).

    ``q``: the pose, internal units (m, rad); ``score``: at the final scale; ``se``:
    variable name -> standard error (m or deg); ``seconds``, ``renders`` and forward
    ``evaluations`` spent; ``history``: the phases' records in order; ``check``: the silhouette
    check of the pose (:meth:`mitrack.track.loss.LossCheck.check`; empty without it);
    ``colours``: the part colours sampled at the pose, linear RGB per part (None for a part
    not seen; :meth:`mitrack.track.colour_update.ColourUpdate.sample`), None where not sampled.
    """

    frame: int
    q: list
    score: float
    se: dict
    seconds: float
    renders: int
    evaluations: int
    history: list = field(default_factory=list)
    check: dict = field(default_factory=dict)
    colours: list | None = None


class Tracker:
    """Tracks a dataset field by field.

    Parameters
    ----------
    dataset : mitrack.data.dataset.Dataset
    config : TrackConfig
    plan : mitrack.data.dataset.StagePlan, optional
        Overrides the dataset's stage plan.
    log : callable
        Takes the per-pass lines (``track.log``).

    Attributes
    ----------
    hierarchy : Hierarchy
        Pass 0.
    passes : PassRunner
        Runs a joint pass; its ``gradient`` and ``valley`` are the passes' parts.
    checks : CoarseChecks
        The checks after the coarse pass.
    base_steps : ndarray, shape (n,)
        Pass 0's increments (m, rad); ``max_change`` and ``search`` the start estimate's
        and the passes' bounds around the previous field (m, rad).
    """

    def __init__(self, dataset, config: TrackConfig | None = None, plan=None, log=print):
        config = config or TrackConfig()
        config.validate()
        self.dataset = dataset
        self.config = config
        self.body = dataset.load_body()
        r = config.render
        self.spec = dataset.load_scene().with_render(ad_integrator=r.ad_integrator, edge_spp=r.ad_edge_spp)
        self.plan = plan or dataset.stages
        self.V = self.body.variables
        self.tracked = self.V.indices(self.plan.variables, "stage plan")
        self.log = log
        self._scenes: dict = {}
        self._targets: dict = {}
        self.colours = ColourUpdate(self)  # paints every scene made (self.scene)
        self.lower, self.upper = self.V.lower, self.V.upper
        st = config.start
        ang = np.array([v.is_angle for v in self.V])
        self.max_change = np.where(ang, math.radians(st.max_angle_change_deg), st.max_position_change_m)
        self.search = np.where(ang, math.radians(st.search_angle_deg), st.search_position_m)
        self.base_steps = np.where(ang, math.radians(st.step_deg), st.step_m)
        self.kinds = np.array([v.kind for v in self.V])
        self.passes = PassRunner(config, self.V, self.tracked, self.base_steps, log)
        self.hierarchy = Hierarchy(config, self.body, self.plan, self.tracked, self.base_steps, self)
        self.checks = CoarseChecks(config, self.V, self.plan, self.passes, self, self.hierarchy)
        self.loss = LossCheck(self)
        self.kin = None  # mass centres for start estimates in flight
        if config.ballistic and dataset.flight is not None:
            if self.body.mass > 0:
                self.kin = Kinematics(self.body)
                log(f"track: frames {dataset.flight[0]}-{dataset.flight[1]} airborne: start estimates "
                    "extrapolate the mass centre under gravity")  # fmt: skip
            else:
                log(f"track: body {self.body.name!r} has no segment masses: linear start estimates in flight")
        if dataset.plates:
            log(f"track: background plates for {', '.join(dataset.plates)}: their targets are put into the "
                "rendered room (mitrack.score.plate)")  # fmt: skip
        #: frame -> start estimate by IK of the dataset's landmarks (start.start = "ik"; else empty)
        self.ik_starts = ik_starts(dataset, self.body, log) if st.start == "ik" else {}
        fd = self.passes.fd_kinds
        for where, how in (("coarse", config.coarse.gradient), ("final", config.fine.gradient)):
            names = list(config.fd.variables) if where == "final" else []
            if how == "fd" or fd or names:
                kinds = "every kind" if how == "fd" else ", ".join(sorted(fd) + names)
                log(f"track: {where} scale: finite-difference gradients (common random numbers) for {kinds}")

    # ------------------------------------------------------------------ plumbing
    def scene(self, scale: float) -> Scene:
        if scale not in self._scenes:
            check_scale(self.dataset, self.spec, self.config, scale)
            self._scenes[scale] = Scene(self.spec, self.body, scale=scale)
            self.colours.paint(self._scenes[scale])
        return self._scenes[scale]

    def body_scenes(self) -> list:
        """The scenes of the body made so far, one per render scale."""
        return [s for k, s in self._scenes.items() if not isinstance(k, tuple)]

    def targets(self, frame: int, scale: float) -> list:
        """Decoded linear targets of a field at a render scale (whole images); a camera with
        a background plate sees its target put into the rendered room
        (:func:`mitrack.score.plate.into_rendered_room`)."""
        key = (frame, scale)
        if key not in self._targets:
            self._targets = {k: v for k, v in self._targets.items() if k[0] == frame}  # one field cached
            sc = self.scene(scale)
            targets = [self.dataset.target(frame, c, size=cam.size) for c, cam in enumerate(sc.cameras)]
            if self.dataset.plates:
                real, rendered = self.real_plates(frame, scale), self.plate(scale)
                targets = [t if p is None else into_rendered_room(t, p, e) for t, p, e in zip(targets, real, rendered)]
            self._targets[key] = targets
        return self._targets[key]

    def real_plates(self, frame: int, scale: float) -> list:
        """The dataset's background plates of ``frame`` (interlaced: of its field) at ``scale``,
        linear RGB, per camera (None for a camera without one)."""
        key = ("real plate", scale, int(frame) % 2)
        if key not in self._scenes:
            cams = self.scene(scale).cameras
            self._scenes[key] = [self.dataset.plate(c, cam.size, frame) for c, cam in enumerate(cams)]
        return self._scenes[key]

    def bake(self, q: np.ndarray) -> None:
        """Bake the body's indirect light at pose ``q`` into every scale's scene
        (``render.indirect_samples`` > 0; :mod:`mitrack.render.indirect`)."""
        cfg, r = self.config, self.config.render
        if not r.indirect_samples:
            return
        scene = self.scene(r.scale)
        scene.set_pose(q)
        light = bake_indirect(scene, r.indirect_samples, seed=cfg.seed)
        for scale in {r.scale, cfg.coarse.scale or r.scale}:
            self.scene(scale).set_indirect(light)

    def plate(self, scale: float) -> list:
        """Renders of the empty studio (the background plates), per camera (64 spp, box
        filter). A plate at a coarser scale whose pixels are blocks of ``scale``'s (an
        integer ratio, sizes divisible) is the block mean of the finer plate: the same
        estimator of each pixel's mean, with the finer plate's samples."""
        key = ("plate", scale)
        if key not in self._scenes:
            fine = self.config.render.scale
            k = fine / scale
            sizes = [(c.scaled(scale).size, c.scaled(fine).size) for c in self.spec.cameras]
            if scale < fine and k == round(k) and all(f == (w * round(k), h * round(k)) for (w, h), f in sizes):
                k = round(k)
                self._scenes[key] = [p.reshape(p.shape[0] // k, k, p.shape[1] // k, k, 3).mean((1, 3), dtype=np.float64)
                                     .astype(np.float32) for p in self.plate(fine)]  # fmt: skip
            else:
                empty = Renderer(Scene(self.spec, None, scale=scale))
                self._scenes[key] = [empty.image(c, spp=64, seed=4242) for c in range(len(self.spec.cameras))]
        return self._scenes[key]

    def view(self, frame: int, scale: float, q_window: np.ndarray, final: bool = False) -> FieldView:
        """The field's targets, windows and crops at ``scale`` (cached for the field).

        ``q_window`` is the pose whose mask joins the windows: the field's start estimate,
        or with ``final`` the pose entering the final passes, whose windows are dilated by
        ``final_window_margin`` instead of ``window_margin``.
        """
        r = self.config.render
        final = final and r.final_window_margin > 0
        key = (frame, scale, "final" if final else "view")
        if key not in self._targets:
            # the cast shadows (body height) only in the final scale's windows: the coarse
            # passes need the basin, not the last millimetres, and render half the area
            margin = r.final_window_margin if final else r.window_margin
            self._targets[key] = FieldView(self.scene(scale), self.targets(frame, scale), self.plate(scale),
                                           q_window, margin, crop=r.crop, shadows=scale == r.scale)  # fmt: skip
        return self._targets[key]

    def forget_view(self, frame: int, scale: float, final: bool = False) -> None:
        """Drop the cached view of ``frame`` at ``scale`` made at the start estimate (with
        ``final``: the fine passes' one), if there is one (its windows are made again at the
        next :meth:`view`)."""
        self._targets.pop((frame, scale, "final" if final else "view"), None)

    def objective(self, frame: int, scale: float, segments, q_start, final: bool = False) -> Objective:
        """The colour score of poses in ``frame``'s view at ``scale`` (:meth:`view`; a fresh
        evaluation counter), with only ``segments`` drawn (None: all)."""
        cfg = self.config
        return self.view(frame, scale, q_start, final).objective(cfg.score_settings, cfg.render.spp, segments,
                                                                 cfg.render.integrator,
                                                                 cfg.render.window_pixels)  # fmt: skip

    def motion_prior(self, k: int, previous: list) -> PosePrior | None:
        """The motion prior of the run's ``k``-th field: the tracked variables' change from the
        previous field's pose, ``start.max_*_change`` as scale, ``start.prior_weight`` times
        the previous field's score as weight (None for the first field, a zero weight or a
        previous score that is not finite).

        The reference is the previous pose, not the start estimate: a combination the images
        do not see has no velocity worth extrapolating, and the extrapolation of one that
        wandered carries the wander on (docs/results.md, *The motion prior*)."""
        w = self.config.start.prior_weight
        if k == 0 or not previous or w == 0 or not np.isfinite(previous[-1].score):
            return None
        return PosePrior(previous[-1].q, self.tracked, self.max_change, w * previous[-1].score)

    # ------------------------------------------------------------------ one field
    def track_field(self, k: int, frame: int, previous: list) -> FieldResult:
        """Track field ``frame`` (the ``k``-th of the run), given the results of the earlier
        fields: start estimate, pass 0 (the hierarchy), the joint passes with the coarse
        pass's checks, the final score (:mod:`mitrack.track.phases`)."""
        t0 = time.perf_counter()
        renders0 = Renderer.total_renders
        if self.colours.enabled:
            self.colours.apply(previous)
        state, q = start_estimate(self, k, frame, previous)
        q = self.hierarchy.run(state, q)
        q = joint_passes(self, state, q)
        score = final_score(self, state, q)
        check = {}
        if self.loss.enabled:
            q, score, check = self.check_field(state, q, score)
        colours = None
        if self.colours.enabled:
            colours = self.colours.sample(frame, q, check, state.seed, state.history)
        return FieldResult(frame, [float(x) for x in q], score, state.se, time.perf_counter() - t0,
                           Renderer.total_renders - renders0, state.evaluations + 1, state.history, check,
                           colours)  # fmt: skip

    def check_field(self, state, q: np.ndarray, score: float):
        """The loss check of the field's result and, for a lost field, its recoveries: with
        ``checks.recover`` the limb-chain scan (:class:`mitrack.track.loss.LossCheck`), then
        for a field still lost the soft-direction hypotheses (:meth:`hypotheses`). Returns the
        pose kept, its score and its check (``recovered``: whether a recovery's pose was kept)."""
        seed = state.seed + CHECK_SEED
        check = self.loss.check(state.frame, q, seed)
        recovered = False
        if check["lost"] and self.config.checks.recover:
            q, score, check = self._limb_scan(state, q, score, check, seed)
            recovered = check["recovered"]
        if check["lost"] and self.config.checks.recover_directions:
            q, score, check = self.hypotheses(state, q, score, check, seed)
            check["recovered"] = recovered or check["recovered"]
        return q, score, check

    def _limb_scan(self, state, q: np.ndarray, score: float, check: dict, seed: int):
        """The limb-chain scan's recovery of a lost field and the pose kept (:meth:`check_field`)."""
        t0 = time.perf_counter()
        se = dict(state.se)  # the recovery's passes refine again: an undone pose keeps its own errors
        q2, idx = self.loss.recover(state, q, check)
        score2 = final_score(self, state, q2)
        check2 = self.loss.check(state.frame, q2, seed)
        kept = self.loss.better(check2, check, score2, score)
        state.history.append({"pass": 0, "stage": "recover", "phase": "recover", "kept": bool(kept),
                              "variables": [self.V.variables[i].name for i in idx], "score": float(score2),
                              "before": check["reason"], "after": check2["reason"] or "not lost",
                              "seconds": time.perf_counter() - t0})  # fmt: skip
        self.log(f"  recover: {check['reason']} -> {check2['reason'] or 'not lost'} ({'kept' if kept else 'undone'})")
        if kept:
            q, score, check = q2, score2, check2
        else:
            state.se = se
        check["recovered"] = bool(kept)
        return q, score, check

    def hypotheses(self, state, q: np.ndarray, score: float, check: dict, seed: int):
        """A lost field searched again from the soft-direction hypotheses
        (:func:`mitrack.track.hypotheses.soft_hypotheses`). Their lowest-scoring end, if it
        scores below the lost pose, is scored in a fine window made there and checked, and
        kept only where the check passes it: of two lost poses the check cannot tell which is
        nearer, and along a valley the images barely see a lower score is as often a step
        away from the truth as towards it (docs/tracking.md, *Failure flags*). Returns the
        pose kept, its score and its check."""
        q2, se2, record = soft_hypotheses(self, state, q)
        kept, before, after = False, check["reason"], "no end scored lower"
        if q2 is not None:
            scale, q_final = self.config.render.scale, state.q_final
            self.forget_view(state.frame, scale, final=True)
            state.q_final = q2  # the final score's window, made at the hypothesis
            score2, check2 = final_score(self, state, q2), self.loss.check(state.frame, q2, seed)
            kept, after = not check2["lost"], check2["reason"] or "not lost"
            record.update(final_score=float(score2), q=[float(x) for x in q2[self.tracked]])
            if kept:
                q, score, check, state.se = q2, score2, check2, se2
            else:  # the lost pose's own window again, for anything after that scores it
                self.forget_view(state.frame, scale, final=True)
                state.q_final = q_final
        record.update(kept=kept, before=before, after=after)
        state.history.append(record)
        self.log(f"  hypotheses: {len(record['starts'])} starts -> {after} ({'kept' if kept else 'undone'})")
        check["recovered"] = kept
        return q, score, check

    # ------------------------------------------------------------------ outputs
    def save_images(self, out: Path, res: FieldResult) -> None:
        """Write the model's and the target-through-mask images of a field, per camera
        (``images/<camera>/<frame>_{model,through_mask}.png`` under ``out``).

        The loss check has rendered the field's pose in every camera, whole frames at the final
        scale and 16 spp at least: those renders are written. A pose the check did not see (the
        check off) is rendered here alike."""
        scale = self.config.render.scale
        sc = self.scene(scale)
        tg = self.targets(res.frame, scale)
        renders = self.loss.renders_of(res.frame, res.q)
        if renders is None:
            r = Renderer(sc)
            sc.set_pose(np.array(res.q))
            renders = ([r.image(c, spp=max(16, self.config.render.spp), seed=1) for c in range(len(sc.cameras))],
                       [r.labels(c) for c in range(len(sc.cameras))])  # fmt: skip
        for c, cam in enumerate(sc.cameras):
            img, mask = renders[0][c], renders[1][c] >= 0
            write_png(out / "images" / cam.name / f"{res.frame:04d}_model.png", encode_srgb8(img))
            write_png(out / "images" / cam.name / f"{res.frame:04d}_through_mask.png",
                      encode_srgb8(through_mask(tg[c], mask)))  # fmt: skip


def check_scales(dataset, config: TrackConfig) -> None:
    """:func:`check_scale` for a run's coarse and final render scales (before its first field,
    so that a bad scale fails before anything is written or rendered)."""
    spec = dataset.load_scene()
    for scale in sorted({config.first_scale, config.render.scale}):
        check_scale(dataset, spec, config, scale)


def check_scale(dataset, spec, config: TrackConfig, scale: float) -> None:
    """A one-line InputError naming the setting where render scale ``scale`` leaves a camera of
    scene ``spec`` without square pixels: an image size that does not scale to whole pixels in
    both axes (120x90 at 0.25: 30 x 22.5) is resampled unevenly, which a Mitsuba camera cannot
    model."""
    from ..data.dataset import DATASET_FILE
    from ..io.toml import InputError

    key = "track.coarse.scale" if scale == config.first_scale != config.render.scale else "track.render.scale"
    for cam in spec.cameras:
        w, h = cam.size
        if cam.render_problem() is None and cam.scaled(scale).render_problem() is not None:
            where = dataset.root / DATASET_FILE  # holds the images' size
            raise InputError(f"{where}: {key} = {scale:g} scales camera {cam.name!r}'s {w}x{h} images to "
                             f"{w * scale:g} x {h * scale:g} px: choose a scale that gives whole pixels in "
                             "both axes")  # fmt: skip
