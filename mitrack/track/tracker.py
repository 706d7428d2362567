"""One field of a tracking run: :class:`Tracker` (start estimates, stage plan, bounds,
the passes) and its :class:`FieldResult`.

For each field (Yeadon, Trewartha & Knight 2004):

1. Start from the dataset's initial pose (field 1), the previous result (field 2), then the
   linear extrapolation of the previous two, in airborne frames with the mass centre moved
   onto the parabola under gravity (:func:`mitrack.track.flight.extrapolate_flight`); every
   variable is bounded to within ``max_angle_change_deg`` / ``max_position_change_m`` of the
   previous field's value.
2. Pass 0, at the coarse scale, follows the stage plan (the paper's hierarchy): each stage
   places its variables on the part-colour silhouettes with only the segments of this and
   earlier stages (plus their ancestors) drawn, by a grid scan and downhill stepping; then
   the whole body does the same, the limb stages are repeated on the corrected torso
   (``part_sweeps``), and the colour score picks the best of the candidates.
3. Joint colour passes over all tracked variables, coarse then fine, with halved
   increments: the multi-variable phase (Dr.Jit gradient directions plus a monotone line
   search, BFGS from the outline-motion metric, or the paper's downhill stepping), then
   per-variable 3-point quadratic refinement at a fixed seed. Details and measurements:
   docs/tracking.md.

Pass 0's silhouette placement and the colour checks of its limbs are
:mod:`mitrack.track.hierarchy`; the run around it (checkpoints, ``track.csv``, ``--resume``) is
:mod:`mitrack.track.run`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..optimise import descent as opt
from ..optimise import search
from ..score.fieldview import FieldView, motion_metric
from .flight import extrapolate_flight
from .hierarchy import StageSearch
from ..render.indirect import bake_indirect
from ..io.files import encode_srgb8, write_png
from ..body.kinematics import Kinematics
from ..score.objective import Objective
from ..optimise.refine import quadratic_refine
from ..render.renderer import Renderer, through_mask
from ..render.scene import Scene
from .config import TrackConfig
from .valley import valley_search

__all__ = ["FieldResult", "Tracker"]

@dataclass
class FieldResult:
    """The outcome of one field (also the checkpoint record)."""

    frame: int
    q: list
    score: float
    se: dict
    seconds: float
    renders: int
    evaluations: int
    history: list = field(default_factory=list)


class Tracker(StageSearch):
    """Tracks a dataset field by field.

    Parameters
    ----------
    dataset : mitrack.data.dataset.Dataset
    config : TrackConfig
    plan : mitrack.data.dataset.StagePlan, optional
        Overrides the dataset's stage plan.
    """

    def __init__(self, dataset, config: TrackConfig | None = None, plan=None, log=print):
        config = config or TrackConfig()
        config.validate()
        self.dataset = dataset
        self.config = config
        self.body = dataset.load_body()
        self.spec = dataset.load_scene().with_render(ad_integrator=config.ad_integrator,
                                                     edge_spp=config.ad_edge_spp)  # fmt: skip
        self.plan = plan or dataset.stages
        self.V = self.body.variables
        self.tracked = self.V.indices(self.plan.variables, "stage plan")
        self.log = log
        self._scenes: dict = {}
        self._targets: dict = {}
        self._hinv = None
        lower, upper = self.V.lower, self.V.upper
        self.lower, self.upper = lower, upper
        ang = np.array([v.is_angle for v in self.V])
        self.max_change = np.where(ang, math.radians(config.max_angle_change_deg), config.max_position_change_m)
        self.search = np.where(ang, math.radians(config.search_angle_deg), config.search_position_m)
        self.base_steps = np.where(ang, math.radians(config.step_deg), config.step_m)
        self.kinds = np.array([v.kind for v in self.V])
        fd = set(config.fd_kinds) | ({"translation", "orientation", "joint"} if config.region == "masked" else set())
        self.fd_kinds = fd
        self.fd_mask = np.zeros(len(self.V.variables), bool)  # variables with FD gradients by name
        self.fd_mask[self.V.indices(list(config.fd_variables), "track.fd_variables")] = True
        self.kin = None  # mass centres for start estimates in flight
        if config.ballistic and dataset.flight is not None:
            if self.body.mass > 0:
                self.kin = Kinematics(self.body)
                log(f"track: frames {dataset.flight[0]}-{dataset.flight[1]} airborne: start estimates "
                    "extrapolate the mass centre under gravity")  # fmt: skip
            else:
                log(f"track: body {self.body.name!r} has no segment masses: linear start estimates in flight")
        for where, how in (("coarse", config.coarse_gradient), ("final", config.fine_gradient)):
            names = list(config.fd_variables) if (where == "final" or config.fd_variables_coarse) else []
            if how == "fd" or fd or names:
                kinds = "every kind" if how == "fd" else ", ".join(sorted(fd) + names)
                log(f"track: {where} scale: finite-difference gradients (common random numbers) for {kinds}")

    # ------------------------------------------------------------------ plumbing
    def scene(self, scale: float) -> Scene:
        if scale not in self._scenes:
            self._scenes[scale] = Scene(self.spec, self.body, scale=scale)
        return self._scenes[scale]

    def targets(self, frame: int, scale: float) -> list:
        """Decoded linear targets of a field at a render scale (whole images)."""
        key = (frame, scale)
        if key not in self._targets:
            self._targets = {k: v for k, v in self._targets.items() if k[0] == frame}  # one field cached
            sc = self.scene(scale)
            self._targets[key] = [self.dataset.target(frame, c, size=cam.size) for c, cam in enumerate(sc.cameras)]
        return self._targets[key]

    def bake(self, q: np.ndarray) -> None:
        """Bake the body's indirect light at pose ``q`` into every scale's scene
        (``indirect_samples`` > 0; :mod:`mitrack.render.indirect`)."""
        cfg = self.config
        if not cfg.indirect_samples:
            return
        scene = self.scene(cfg.scale)
        scene.set_pose(q)
        light = bake_indirect(scene, cfg.indirect_samples, seed=cfg.seed)
        for scale in {cfg.scale, cfg.coarse_scale or cfg.scale}:
            self.scene(scale).set_indirect(light)

    def plate(self, scale: float) -> list:
        """Renders of the empty studio (the background plates), per camera (64 spp, box
        filter). A plate at a coarser scale whose pixels are blocks of ``scale``'s (an
        integer ratio, sizes divisible) is the block mean of the finer plate: the same
        estimator of each pixel's mean, with the finer plate's samples."""
        key = ("plate", scale)
        if key not in self._scenes:
            fine = self.config.scale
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
        cfg = self.config
        final = final and cfg.final_window_margin > 0
        key = (frame, scale, "final" if final else "view")
        if key not in self._targets:
            # the cast shadows (body height) only in the final scale's windows: the coarse
            # passes need the basin, not the last millimetres, and render half the area
            margin = cfg.final_window_margin if final else cfg.window_margin
            self._targets[key] = FieldView(self.scene(scale), self.targets(frame, scale), self.plate(scale),
                                           q_window, margin, crop=cfg.crop, shadows=scale == cfg.scale)  # fmt: skip
        return self._targets[key]

    def objective(self, frame: int, scale: float, segments, q_start, final: bool = False) -> Objective:
        cfg = self.config
        return self.view(frame, scale, q_start, final).objective(cfg.score_settings, cfg.spp, segments,
                                                                 cfg.integrator, cfg.window_pixels)  # fmt: skip

    def _grad(self, obj: Objective, f, ad: bool, fine: bool = True, scheme: str | None = None):
        """Gradient function for :func:`mitrack.optimise.descent.gradient_descent`: Dr.Jit AD (kinds
        in ``fd_kinds`` excepted, and ``fd_variables`` where ``fine`` or
        ``fd_variables_coarse``) if ``ad``, else finite differences (``scheme``, default
        ``fd_scheme``). AD renders take ``ad_spp`` samples per pixel where ``fine``, else
        ``coarse_ad_spp`` (0: ``ad_spp``)."""
        cfg = self.config
        fd_mask = self.fd_mask if (fine or cfg.fd_variables_coarse) else np.zeros_like(self.fd_mask)
        ad_spp = cfg.ad_spp if (fine or not cfg.coarse_ad_spp) else cfg.coarse_ad_spp

        def grad(q, idx, seed):
            kinds = self.kinds[idx]
            ad_mask = np.array([ad and k not in self.fd_kinds for k in kinds]) & ~fd_mask[idx]
            g = np.zeros(len(idx))
            value = float("nan")
            if ad_mask.any():
                value, g_ad = obj.gradient_ad(q, idx[ad_mask], seed=seed, spp=ad_spp,
                                              sign_spp=cfg.sign_spp or None)  # fmt: skip
                g[ad_mask] = g_ad
            if (~ad_mask).any():
                sub = idx[~ad_mask]
                g[~ad_mask] = opt.fd_gradient(f, q, sub, cfg.fd_step * self.base_steps[sub], seed,
                                              scheme=scheme or cfg.fd_scheme)  # fmt: skip
            return value, g

        return grad

    # ------------------------------------------------------------------ one field
    def track_field(self, k: int, frame: int, previous: list) -> FieldResult:
        """Track field ``frame`` (the ``k``-th), given the results of earlier fields."""
        cfg = self.config
        t0 = time.perf_counter()
        renders0 = Renderer.total_renders
        if k == 0:
            q = self.dataset.initial_q(self.body)
            ref = q
        elif k == 1:
            q = ref = np.array(previous[-1].q)
        else:
            ref = np.array(previous[-1].q)
            prev2 = np.array(previous[-2].q)
            ds = self.dataset
            if self.kin is not None and all(ds.in_flight(f) for f in (frame, previous[-1].frame, previous[-2].frame)):
                moving = [i for i in self.tracked if self.kinds[i] == "translation"]
                q = extrapolate_flight(self.kin, prev2, ref, (frame - previous[-1].frame) / ds.fps, moving)
            else:
                q = opt.extrapolate(prev2, ref)
        history = []
        lo, hi = opt.bound_around(ref, self.max_change, self.lower, self.upper)
        q_raw = q.copy()
        q = np.clip(q, lo, hi)  # the start estimate stays near the previous field...
        lo, hi = opt.bound_around(ref, self.search, self.lower, self.upper)
        first = cfg.first_scale
        if cfg.silhouette and k >= 2 and not np.allclose(q, q_raw):
            # ...unless the unbounded extrapolation fits the target's silhouette better (arms
            # move up to 63 deg between the half-twist's frames: far beyond the 8 deg bound)
            q_raw = np.clip(q_raw, lo, hi)
            sil = self.view(frame, first, q).part_silhouette()
            if sil(q_raw) < sil(q):
                q = q_raw
                self._targets.pop((frame, first, "view"))  # its windows join the start's mask
        q_start = q.copy()
        self.bake(q_start)
        history.append({"pass": 0, "stage": "start", "phase": "start", "q": [float(x) for x in q_start[self.tracked]]})
        self._hinv = None  # BFGS curvature carried from pass to pass within the field
        se = {}
        evaluations = 0
        # ---- pass 0: the paper's hierarchy (torso, then limbs outward) at the coarse scale,
        # each stage drawing only its own and earlier stages' segments: part-colour
        # silhouettes (grid scan, then stepping) give the wide basin, optionally followed by
        # the colour score (``gradient_iterations`` > 0, the paper's colour stages)
        for s, stage in enumerate(self.plan.stages):
            for rep in range(stage.passes):
                idx = self.V.indices(stage.variables)
                seed = cfg.seed + 1009 * frame + 11 * s + rep
                obj = self.objective(frame, first, self.stage_segments(s), q_start)
                if cfg.silhouette and rep == 0:
                    q = self._align_parts(frame, first, q_start, q, idx, s, lo, hi, seed,
                                          obj if cfg.gradient_iterations else None, history, stage.name)  # fmt: skip
                if cfg.gradient_iterations:
                    q, n = self._optimise(obj, q, idx, 0.5**rep, lo, hi, seed, cfg.gradient_iterations, 1,
                                          history, se, {"pass": 0, "stage": stage.name, "scale": first})
                    evaluations += n
        cands = [q_start]
        if cfg.silhouette:
            # ---- the whole body's part silhouettes, all tracked variables together: the
            # torso's twist and position are pinned by the limbs now that they are in place
            obj = self.objective(frame, first, None, q_start)
            seed = cfg.seed + 1009 * frame + 97
            q_parts = self._align_parts(frame, first, q_start, q, self.tracked, None, lo, hi, seed, None,
                                        history, "all")  # fmt: skip
            for sweep in range(1, cfg.part_sweeps):
                # the limb stages again, now on the whole body's torso: a limb scanned while
                # the torso stage had the twist wrong (it cannot see it) compensated for it
                for s, stage in enumerate(self.plan.stages[1:], start=1):
                    idx = self.V.indices(stage.variables)
                    q_parts = self._align_parts(frame, first, q_start, q_parts, idx, s, lo, hi,
                                                seed + 13 * sweep + s, None, history, stage.name)  # fmt: skip
                q_parts = self._align_parts(frame, first, q_start, q_parts, self.tracked, None, lo, hi,
                                            seed + 13 * sweep, None, history, "all")  # fmt: skip
            # the colour score picks among the start estimate, the hierarchy's result and the
            # whole body's (monotone; the part chamfer's own minimum can be centimetres off)
            cands = [q_start, q, q_parts]
            q, kept, swapped, n = self._pick_candidate(frame, obj, cands, q_start, seed)
            history[-1]["kept"] = kept
            if swapped:
                history[-1]["swapped"] = swapped
            evaluations += obj.evaluations + n
        # ---- joint passes: all tracked variables together with the whole body drawn (the
        # limbs are estimated by now and carry much of the pose signal): one at the coarse
        # scale, then ``passes - 1`` at ``scale``; increments halve from pass to pass
        plan = cfg.joint_passes
        q_final = None  # the pose entering the final passes, whose window is made there
        for p, (scale, iterations, rounds) in enumerate(plan, start=1):
            if p > 1 and scale == cfg.scale and plan[p - 2][0] != scale:
                self.bake(q)  # the body's indirect light at the coarse passes' result
            if scale == cfg.scale and p > 1 and q_final is None:
                q_final = q.copy()
            obj = self.objective(frame, scale, None, q_start) if q_final is None else \
                self.objective(frame, scale, None, q_final, final=True)  # fmt: skip
            seed = cfg.seed + 1009 * frame + 101 * p
            record = {"pass": p, "stage": "all", "scale": scale}
            q_entry = q
            q, n = self._optimise(obj, q, self.tracked, 0.5**p, lo, hi, seed, iterations, rounds, history, se, record)
            evaluations += n
            if p == 1 and scale != cfg.scale:
                # a coarse score far above the last fields': the pass again from pass 0's
                # other candidates, keeping the lowest end
                effort = (0.5**p, iterations, rounds)
                q, value = self._retry_coarse(obj, q, history[-1]["score"], q_entry, cands, previous, effort,
                                              lo, hi, seed, history, se, record)  # fmt: skip
                # the limbs vetted again and scanned on the colour score once the torso is
                # refined; a moved limb gets the coarse pass again, its torso having fitted
                # the old one, and must beat the same pass repeated without the move
                q, value, swapped = self._vet_stages(obj, q, value, cands, seed)
                q_vetted = q
                q, moved = self._scan_limbs(obj, q, value, q_start, lo, hi, seed)
                if swapped:
                    history[-1]["revetted"] = swapped
                if moved:
                    history[-1]["limb_scan"] = moved
                if moved or swapped:
                    q, _ = self._optimise(obj, q, self.tracked, 0.5**p, lo, hi, seed, iterations, rounds,
                                          history, se, dict(record, stage="rescan"))  # fmt: skip
                if moved:
                    q, m = self._undo_scan(frame, obj, q, q_vetted, q_start, lo, hi, seed, (0.5**p, iterations, rounds),
                                           history, se, dict(record, stage="unscanned"))  # fmt: skip
                    evaluations += m
                evaluations += obj.evaluations - n  # the scan's and the repeated pass's
        final = self.objective(frame, cfg.scale, None, q_start if q_final is None else q_final, q_final is not None)
        score = final.value(q, seed=cfg.seed + 1009 * frame + 7)
        return FieldResult(frame, [float(x) for x in q], score, se, time.perf_counter() - t0,
                           Renderer.total_renders - renders0, evaluations + 1, history)  # fmt: skip

    def _optimise(self, obj, q, idx, shrink, lo, hi, seed, iterations, rounds, history, se, record):
        """Multi-variable phase then quadratic refinement of ``q[idx]`` (or stepping)."""
        cfg = self.config
        t0 = time.perf_counter()
        steps = self.base_steps[idx] * shrink
        f = obj.value
        if cfg.optimizer == "gradient":
            hinv = self._hinv if self._hinv is not None and self._hinv[0] == tuple(idx) else None
            if hinv is None and cfg.metric:
                hinv = (tuple(idx), self._metric_inverse(obj, q, idx, steps))
            fine = record["scale"] == cfg.scale
            how = cfg.fine_gradient if fine else cfg.coarse_gradient
            # AD directions that fail their line search are retried along finite differences
            use = how == "ad" and (fine or cfg.coarse_fallback)
            fallback = self._grad(obj, f, False, scheme=cfg.fallback_scheme) if use else None
            res = opt.gradient_descent(f, self._grad(obj, f, how == "ad", fine), q, idx, steps, lo, hi, seed,
                                       iterations=iterations, fallback=fallback, min_step=cfg.min_step,
                                       inverse_hessian=None if hinv is None else hinv[1],
                                       extra_iterations=cfg.extra_iterations, extra_gain=cfg.extra_gain,
                                       reseeds=cfg.reseeds)  # fmt: skip
            # the next (finer) pass over the same variables starts from this curvature estimate
            self._hinv = None if res.inverse_hessian is None else (tuple(idx), res.inverse_hessian)
            if cfg.valley_directions and record["scale"] == cfg.scale:
                res = self._valley_search(obj, res, idx, steps, lo, hi, seed)
            fin = (quadratic_refine(f, res.q, idx, steps, lo, hi, seed, f0=res.score, rounds=rounds,
                                    settle=cfg.refine_settle) if rounds else res)  # fmt: skip
        else:
            res = fin = search.downhill_stepping(f, q, idx, steps, lo, hi, seed)
        if getattr(fin, "se", None) is not None:
            for i, e in zip(idx, fin.se):
                v = self.V.variables[i]
                se[v.name] = float(e * (180 / math.pi if v.is_angle else 1.0))
        steps_taken = [h for h in res.history if h.get("phase") == "gradient"]
        valley = [h["step"] for h in res.history if h.get("phase") == "valley"]
        if valley:  # moves along the valley directions (increments; 0: none improved)
            record = dict(record, valley_steps=[round(v, 3) for v in valley])
        if steps_taken:  # how the multi-variable phase ended: its last line search's outcome
            record = dict(record, line_searches=len(steps_taken),
                          fallbacks=sum(h.get("fallback", False) for h in steps_taken),
                          stop=steps_taken[-1].get("reason", "iterations"))
        history.append(dict(record, score=float(fin.score), multi_score=float(res.score),
                            evaluations=obj.evaluations, seconds=time.perf_counter() - t0,
                            q_multi=[float(x) for x in res.q[idx]], q=[float(x) for x in fin.q[idx]]))  # fmt: skip
        fallback = f", {record['fallbacks']} step(s) along finite differences" if record.get("fallbacks") else ""
        self.log(f"  field pass {record['pass'] + 1} {record['stage']:6s} score {fin.score:.5f}{fallback}")
        return fin.q, obj.evaluations

    def _valley_search(self, obj: Objective, res, idx, steps, lo, hi, seed):
        """:func:`mitrack.track.valley.valley_search` with this run's settings; the variables with
        finite-difference gradients (``fd_variables``, ``fd_kinds``) give its extra axes."""
        cfg = self.config
        fd = self.fd_mask[idx] | np.isin(self.kinds[idx], sorted(self.fd_kinds))
        return valley_search(obj, res, idx, steps, lo, hi, seed, directions=cfg.valley_directions,
                             method=cfg.valley_search, h=cfg.valley_step, axes=fd)  # fmt: skip

    def _metric_inverse(self, obj: Objective, q, idx, steps) -> np.ndarray:
        """Inverse of the image-motion metric (:func:`mitrack.score.fieldview.motion_metric`), the first
        BFGS estimate of a field (a small ridge keeps it invertible)."""
        H = motion_metric(obj.scene, q, idx, steps)
        ridge = 1e-6 * np.trace(H) / len(idx) + 1e-12
        return np.linalg.inv(H + ridge * np.eye(len(idx)))

    # ------------------------------------------------------------------ outputs
    def save_images(self, out: Path, res: FieldResult) -> None:
        sc = self.scene(self.config.scale)
        r = Renderer(sc)
        sc.set_pose(np.array(res.q))
        tg = self.targets(res.frame, self.config.scale)
        for c, cam in enumerate(sc.cameras):
            img = r.image(c, spp=max(16, self.config.spp), seed=1)
            mask = r.mask(c)
            write_png(out / "images" / cam.name / f"{res.frame:04d}_model.png", encode_srgb8(img))
            write_png(out / "images" / cam.name / f"{res.frame:04d}_through_mask.png",
                      encode_srgb8(through_mask(tg[c], mask)))  # fmt: skip
