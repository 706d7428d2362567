"""Settings of a tracking run: :class:`TrackConfig`, the ``[track]`` table of a config TOML.

All defaults live here, in one place; :mod:`mitrack.track.tracker` uses them. Every figure quoted in
the attribute notes was measured on the synthetic half-twist (docs/tracking.md).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from ..io.toml import InputError, Table, load_toml
from ..render.scene import INTEGRATORS
from ..score.difference import ScoreSettings


@dataclass(frozen=True)
class TrackConfig:
    """Settings of a tracking run (``[track]`` table of a config TOML; all optional).

    Attributes
    ----------
    optimizer : str
        ``gradient`` (Dr.Jit direction + line search, then quadratic refinement) or
        ``stepping`` (the paper's derivative-free downhill stepping).
    ballistic : bool
        In the dataset's flight frames (``flight`` in ``dataset.toml``), start estimates
        put the mass centre on the parabola through the two previous fields' mass centres
        (:func:`mitrack.track.flight.extrapolate_flight`) instead of extrapolating the pelvis
        linearly, which in flight is ``g dt^2`` too high (53 mm per field at 13.6 fields/s).
    scale, coarse_scale : float
        Render resolution relative to the images in the final passes and in the first pass
        (``coarse_scale = 0`` renders every pass at ``scale``).
    integrator : str
        Integrator of forward scores: ``studio`` (every lamp sampled exactly: the score's
        noise floor drops 3-4x against ``path`` at 4 spp) or any of the scene's.
    spp, ad_spp, sign_spp : int
        Samples per pixel of forward scores, of AD renders, and of the render that gives
        the L1 signs for AD (0: the AD render's own signs; with ``studio_projective`` the
        only noise is antialiasing, and on the half-twist the coarse AD gradient's cosine
        with the central finite difference was 0.99 at ``ad_spp`` 4-16 without it). AD at
        4 spp tracked the 11 fields as well as at 8, 13 % faster. Forward scores at 8 spp
        rather than 4 (half-twist, render seeds 0-2, same code otherwise): right arm
        0.35 / 0.23 against 0.43 / 0.45 deg RMS in seeds 0 / 1, left arm 0.39 / 0.35
        against 0.46 / 0.71, pelvis A-P 2.99 / 2.29 against 3.25 / 5.15 mm: where the
        score is flat (the arms beside the body, the pike valley) the end point follows
        one seed's noise, and twice the samples halve its variance. The number of renders
        does not change; each costs more.
    coarse_ad_spp : int
        Samples per pixel of the AD renders at ``coarse_scale`` (0: ``ad_spp``). Default 16:
        near the coarse pass's end, where the true gradient is small, the interior term's
        noise at 4 spp has a heavy tail. At the coarse result of the half-twist's field 6
        (render seed 0, 2026-12-18), 20 seeds of the AD gradient had a cosine of -0.12 to
        0.98 (median 0.89) with central differences at 32 spp, at 16 spp 0.87-0.98 (median
        0.96; 4 outline samples per pixel instead of 1 did not help), for 0.097 against
        0.089 s a gradient (3 views, 2 AVX-512 cores). The pass reuses one seed, and there
        the unlucky one pointed uphill: the coarse descent stopped 2 % above the truth's
        score (pelvis 12.7 mm low, arms 1 deg off) and the fine pass, capped at its
        iterations, inherited most of it. Over the 11 fields (render seeds 0-2, AD
        gradients quantised to 10 bits, see :func:`mitrack.score.objective.quantise_gradient`) 16
        against 4: pelvis A-P 1.78 / 3.70 / 2.33 against 3.69 / 4.23 / 2.66 mm RMS, height
        3.16 / 3.59 / 3.74 against 4.19 / 3.76 / 2.80, right arm 0.31 / 0.37 / 0.37 against
        0.57 / 0.46 / 0.31 deg, left arm 0.35 / 0.44 / 0.37 against 0.51 / 0.64 / 0.45,
        thighs 0.33-0.42 against 0.39-0.45, for 687 / 641 / 693 against 643 / 681 / 659
        renders per field.
    ad_edge_spp : int
        Outline samples per pixel of ``studio_projective``'s projective term (0: ``ad_spp``):
        per window pixel for the window score's gradients without films
        (:mod:`mitrack.score.windowgrad`; the count rounded up on a ladder of ``256 * 2**(k/2)``),
        per pixel of the film otherwise. Mitsuba draws them per pixel although the outline
        is a curve: with 1 instead of 4 a film gradient at 0.5 scale took 0.54-0.66 s
        instead of 1.4-1.6 s (3 views, 2 AVX2 cores) with the same cosine against central
        differences (0.99).
    ad_integrator : str
        Integrator of the Dr.Jit gradients: ``studio_projective`` (the ``studio``
        shading with projective sampling of the silhouette edges: its primal image is the
        forward score's, so AD is the derivative of the score being minimised) or any
        projective integrator of the scene's.
    coarse_gradient, fine_gradient : str
        Where the search directions of the joint passes come from at ``coarse_scale`` and
        at ``scale``: ``ad`` (one differentiable render per camera; variable kinds in
        ``fd_kinds`` fall back to finite differences) or ``fd`` (central finite
        differences of the forward score, 2 evaluations per variable). Default AD at
        both: on the half-twist its cosine with the central differences was 0.99 at 0.25
        scale and 0.98 at 0.5 (where the cast shadows' motion, not differentiated, is in
        the windows), at 0.3 s against 0.8 s per 10-variable gradient (coarse), 1 s
        against 1.7 s (fine), with 1 evaluation instead of 20; over the 11 fields AD in
        the fine pass gave pelvis A-P 2.6 against 5.2 mm RMS and 20 % fewer renders.
    passes : int
        1 + the number of joint passes at ``scale`` (the first pass is the hierarchy at
        ``coarse_scale``); increments halve from pass to pass.
    gradient_iterations : int
        Colour-score gradient steps per stage of the hierarchy (the paper's colour stages).
        Default 0: the part-colour silhouettes place each stage, and colour starts with
        the whole body (on the half-twist, the colour stages cost ~200 coarse evaluations
        per field and their result was superseded by the whole-body passes).
    coarse_iterations : int
        Gradient steps of the joint pass at ``coarse_scale`` (0: none).
    coarse_refine_rounds, coarse_fallback, fd_variables_coarse : int, bool, bool
        What the coarse joint pass adds to its gradient steps: rounds of quadratic
        refinement, the finite-difference direction where an AD line search fails, and
        finite differences for ``fd_variables``. Default none of them: the fine passes
        refine, AD is reliable at the coarse scale (cosine 0.99 with central differences),
        and the coarse windows hold no cast shadows, whose motion AD misses. Together they
        cost about 230 of 964 renders per field on the half-twist (a refinement round is
        30 evaluations of 3 views); without them (and with the limb scan's move checked
        against the pass repeated without it) renders fell to 744-767 per field over render
        seeds 0-2, pelvis height to 2.4-3.0 mm and lateral to 1.6-1.9 mm RMS. With the
        current defaults, ``fd_variables_coarse = true`` took 792-877 renders and gave
        pelvis height 6.08 / 2.62 / 2.97 mm, right arm 0.52 / 0.32 / 0.54 deg (against
        2.50 / 3.63 / 5.61 and 0.28 / 0.37 / 0.34).
    joint_iterations, refine_rounds : int
        Gradient steps and quadratic-refinement rounds of each joint pass at ``scale``.
        Over the 11 fields, 8 coarse and 4 fine steps against 12 and 3: somersault 0.36
        against 0.41 deg, right arm 0.39 against 0.44, pelvis A-P 2.8 against 3.1 mm, 539
        against 648 renders per field, in about the same time. 8 fine steps against 4
        (render seeds 0, 1, 2): pelvis A-P 2.5-2.7 against 4.9-5.3 mm RMS in seeds 0 and
        1, and seed 1's lost field 9 (twist and right arm 6 deg off) tracked, for about
        25 % more renders (with 6, seed 2 lost both arms of field 1 in the part
        silhouettes, which the stage vetting of pass 0 now catches). 10 fine steps
        against 8 (2026-12-18, AVX-512, with ``coarse_retry``; seeds 0 / 1 / 2): pelvis
        height 3.12 / 2.98 / 2.23 against 4.06 / 3.46 / 3.32 mm RMS, right arm 0.31 / 0.38
        / 0.37 against 0.31 / 0.38 / 0.36 deg, for 720 / 710 / 660 against 699 / 680 / 654
        renders per field: the fine pass had ended on its step count in most fields,
        short along the pike valley (fields 6 and 7 of seed 0 5.3 and 8.8 mm low, where
        the same pass started at the truth ends 1.6 and 2.2 mm low at a lower score).
        ``extra_gain`` 5e-4 instead (seeds 0 / 1): height 3.73 / 4.09 mm, left arm 0.48 /
        0.73 deg.
    extra_iterations, extra_gain : int, float
        A gradient pass may take up to ``extra_iterations`` steps beyond its count while
        its last line search lowered the score by at least ``extra_gain`` of its value
        (:func:`mitrack.optimise.descent.gradient_descent`). In the half-twist's frame 1 (render
        seed 0) the coarse pass left the twist 4 deg off and the fine pass was still
        lowering the score by 0.3-0.6 % a step when its 8 steps ran out: re-run from the
        same start, it ended 2.3 deg off after 8 steps, 1.6 after 12 and 0.6 after 16,
        where the converged fields gained under 0.02 % a step.
    reseeds : int
        Fresh gradient seeds a joint pass may ask for where no line search along its
        gradient improves (:func:`mitrack.optimise.descent.gradient_descent`), before the
        finite-difference fallback or the stop. Default 0: with ``coarse_ad_spp`` 16, 2
        reseeds gave (half-twist, render seeds 0-2) right arm 0.41 / 0.27 / 0.28 deg RMS
        against 0.31 / 0.37 / 0.37, height 2.73 / 3.09 / 2.26 mm against 3.16 / 3.59 /
        3.74, 719 / 637 / 668 renders per field against 687 / 641 / 693: no gain beyond
        the seeds' spread; with 4 coarse spp, 2 reseeds gave right arm 0.53 / 0.33 / 0.45
        against 0.57 / 0.46 / 0.31.
    coarse_retry : float
        Where the coarse joint pass ends with a score over this many times the median
        of the last three fields' (0: never), it runs again from pass 0's other
        candidates, the whole body's part silhouettes first, until an end is back within
        that bound, and the lowest end goes on
        (:meth:`mitrack.track.hierarchy.StageSearch._retry_coarse`). The ratio follows the
        frames' geometry (in 26 runs of the half-twist it was 0.88-1.16 in fields that
        tracked, 1.25 and 1.52 in two whose limbs the colour scan then saved, and 1.14
        and 1.21 in the two runs that lost field 9). With 1.12 (render seeds 0-2,
        2026-12-18): seed 1's field 9 (twist 15.6 deg off after the coarse pass, both
        arms lost in fields 9 and 10) tracked with one retry from the part silhouettes'
        pose, its coarse score 0.0132 against 0.0175; seed 0 retried fields 2 and 5, seed 2 none; 698 / 680 / 654 renders per field
        against 669 / 711 / 654 without (8 fine steps; with the 10 of ``joint_iterations``
        no field of the three seeds retried).
    refine_settle : float
        A variable that moved less than this many of a round's increments in a
        refinement round is not refined in the later rounds (0: every variable in every
        round). Re-running each field's final pass from the pose that entered it (33
        fields, render seeds 0-2), one round against two cost 344-379 against 450-485
        renders per pass with RMS errors within 0.1 mm and 0.05 deg except seed 0's
        height (4.77 against 4.69 mm) and seed 1's A-P (2.55 against 2.35); the default
        0.25 keeps the halved second round for the variables still moving: in full runs
        (seeds 0-2, with the baked light) it refined 3-5 of the 10 variables, and the
        refinement cost 100-106 renders per field against 180 for two full rounds.
    min_step : float
        Shortest line-search move of the gradient passes, in increments (of the variable
        moving most): no shorter trial is scored, and the descent ends (or tries its
        finite-difference fallback) after accepting one. At 1e-3 a quarter of the fine
        pass's accepted moves were below 0.02-0.09 increments (0.05-0.2 mm), and a failed
        line search cost all 8 of its evaluations, halving the step to 1/256; 0.03 saved
        10-16 renders per fine pass (33 fields) with the errors within 0.2 mm and 0.04 deg,
        except seed 0's height (4.69 against 4.04 mm RMS) and seed 2's lateral (2.02
        against 2.16).
    step_m, step_deg : float
        Increments of positions (m) and angles (deg) in the first pass.
    max_angle_change_deg, max_position_change_m : float
        Bound on the *start estimate's* change from the previous field (the paper's 8 deg).
    search_angle_deg, search_position_m : float
        How far the search may go from the previous field's value (arms move up to 70 deg
        between the half-twist's frames).
    silhouette : bool
        Place each stage of the hierarchy, then the whole body, on the *part-colour
        silhouettes* (:meth:`mitrack.score.fieldview.FieldView.part_silhouette`: chamfer
        distances between the model's and the target's torso-, skin- and leg-coloured
        pixels; projected ellipsoids, ~2 ms per pose): a grid scan of each variable, then
        downhill stepping. Their basin is as wide as a limb's reach; the colour score's is
        a limb's width.
    part_sweeps : int
        Sweeps of the part-silhouette phase: after the first (every stage, then the whole
        body), each further sweep repeats the limb stages and the whole body on the
        corrected torso. Measured on the half-twist: a second sweep rescued an arm that
        had been scanned while the torso-only stage had the twist 60 deg wrong (28 deg off,
        then 0.3), but over the 11 frames it changed the starts of the upright fields 1-3
        enough for the coarse pass to stall in the pike valley (pelvis A-P RMS 12 mm
        instead of 4), so the default is one sweep.
    limb_scan_margin : float
        A limb scan's move must lower the coarse score by this fraction (0.002: 0.2 %),
        and lower it at a second render seed too: an arm the score barely saw was moved
        46 deg off by a 0.07 % difference.
    pick_fine : bool
        The colour score that picks among pass 0's candidates and vets their limb stages
        is taken at ``scale``, not at the coarse scale, where it once preferred a twist
        21 deg off (:meth:`mitrack.track.hierarchy.StageSearch._pick_candidate`). Costs up to 7
        fine evaluations.
    limb_scan_deg, limb_scan_step_deg : float
        After the coarse joint pass, each limb-stage angle is scored by the colour on a
        grid this far either side of its start estimate, this far apart (the others held),
        and moves to the best grid value if that scores lower; then the coarse pass runs
        again, from the moved pose and from the unmoved one, and the fine score keeps the
        better (:meth:`mitrack.track.hierarchy.StageSearch._undo_scan`; 0: no scan). The part
        silhouettes can hold a limb in a false minimum that every candidate of pass 0
        shares (field 2 of the half-twist, seed 0: left thigh at 92 deg, truth 32, behind
        a 60-75 deg barrier of the coarse colour score); the grid spacing must be finer
        than the colour basin (11 deg off, the thigh scored worse than at 92 deg). Scanned
        before the torso is refined, an arm was lost instead.
    limb_scan_skip : float
        Grid values nearer than this many ``limb_scan_step_deg`` to the limb's current
        value are not scored (0.5: the incumbent only; 1.5: its neighbours too, which lie
        in the basin the coarse pass has just searched). With 1 the scan cost 83 instead
        of 94 renders per field (see ``fallback_scheme`` for that run).
    scan_deg, scan_step_deg, scan_m, scan_step_m : float
        Half-width and spacing of the grid scans for angles (deg) and positions (m); a
        half-width of 0 skips that kind (the grids stay inside the search bounds).
    region, w_rgb, w_norm : str, float, float
        Score variant and weights (see :mod:`mitrack.score.difference`). The default ``window`` scores
        a fixed region around the body (foreground against the empty studio, dilated).
        Raw RGB only by default: on the synthetic half-twist the normalised-rgb term moved
        the score's minimum 8-13 mm off the truth (dark, shadowed pixels); video with
        changing illumination wants the paper's equal weights.
    window_margin : float
        Dilation of the window, metres at the body (converted to pixels per camera).
    final_window_margin : float
        The passes at ``scale`` after the coarse ones score a window of their own, made at
        the pose they start from and dilated by this much (metres; 0: they keep the
        field's window, made at the start estimate and dilated by ``window_margin``). By
        then the body is within a few millimetres of its end point: the 0.15 m of motion
        the start estimate's window allows for (arms move up to 70 deg between frames)
        is rendered for nothing. On the half-twist at 0.5 scale, 0.05 m left 55-60 % of
        the windows' pixels (fields 1, 5, 9: 22-29k against 40-53k in three views).
    crop : bool
        Render only the windows' bounding boxes (same scores, a fraction of the cost).
    window_pixels : bool
        Forward scores render only the windows' pixels, not their bounding boxes
        (:meth:`mitrack.render.renderer.Renderer.list_samples`; the same estimator). At 0.5 scale
        the half-twist's windows (body and cast shadows, dilated) fill 17-49 % of their
        boxes. The AD gradients then render the windows' pixels and the body's outline
        without films (:mod:`mitrack.score.windowgrad`), so that no kernel is compiled again for
        a new window: with films, a run whose final windows had sizes new to the kernel cache
        spent a quarter of its time compiling (26.8 against 20.0 s per field for the same
        run repeated).
    indirect_samples : int
        Directions per vertex with which the body's one-bounce indirect light is baked
        (:mod:`mitrack.render.indirect`): at each field's start estimate, and again at the coarse
        passes' result before the fine ones. The ``studio`` score then adds it as a fixed
        per-vertex colour. 0: none (the ``studio`` score's own model: unoccluded ambient).
        Default 64: without it the fine score's minimum lies 1-2 mm off the truth (lateral
        +0.82, height -1.75 mm on average over the half-twist's fields), the light bounced
        off the floor that the path-traced targets have. Over the 11 fields (render seeds
        0-2, with ``min_step`` and ``refine_settle`` as now) pelvis lateral 0.99 / 1.13 /
        0.67 against 1.65 / 1.67 / 2.27 mm RMS, height 2.61 / 3.63 / 2.83 against 3.75 /
        3.60 / 3.93, right arm 0.35 / 0.34 / 0.27 against 0.43 / 0.27 / 0.33 deg. It
        costs two bakes per field (0.15 s each on 2 AVX2 cores; 0.65-1.2 s before they
        evaluated their channels in one kernel) and the light's interpolation at every
        hit: a fine forward evaluation 105 against 78 ms, a film AD gradient 1.0 against
        0.79 s (field 5, the start estimate's window).
    metric : bool
        Start each field's first gradient pass from the inverse of the image-motion metric
        (:func:`mitrack.score.fieldview.motion_metric`) instead of the diagonal of squared
        increments, so the first steps already follow the couplings of the variables.
    fd_kinds : tuple of str
        Variable kinds whose gradients come from finite differences of the forward
        score (common random numbers) in the passes that use AD; with the masked score
        every kind does (its AD misses the outline). Default: none. ``("translation",)``
        on the half-twist (3 seeds): pelvis height 2.7-4.1 against 4.2-6.9 mm RMS, lateral
        2.5-2.8 against 1.7-2.6 mm, 15-20 % slower (AD misses the cast shadows' motion).
    fd_variables : tuple of str
        Variables (by name) whose gradients come from finite differences as well, in
        addition to ``fd_kinds``. Default: pelvis height. Near convergence its AD
        component had the wrong sign (cosine with central differences 0.24-0.72 at the
        end points of three half-twist fields): in the fine windows the cast shadows move
        with height, and ``studio_projective`` does not differentiate their motion. On the
        half-twist (3 render seeds) it lowered the height's RMS error from 4.2-6.9 to
        3.1-3.9 mm.
    fd_scheme : str
        ``central`` (2 evaluations per variable) or ``forward`` (1 + 1 per variable). On
        the half-twist forward differences stalled the line searches of the fine pass
        (the L1 score's kinks), so central is the default.
    fallback_scheme : str
        The same for the finite-difference direction tried where an AD line search of the
        fine pass fails (``central``: 20 evaluations for the half-twist's 10 variables).
        ``forward`` with ``limb_scan_skip = 1`` (render seeds 0-2): 695-747 against
        735-808 renders per field, somersault 0.17-0.27 against 0.32-0.40 deg RMS, thighs
        0.35-0.42 against 0.47-0.54, but pelvis height 3.4-4.8 against 2.5-5.6 mm and the
        right arm 0.41 in seed 2; central stays the default.
    fd_step : float
        Finite-difference step as a fraction of the first pass's increments (0.25: 2.5 mm,
        0.5 deg). Over the 11-frame half-twist 0.25 against 0.5 lowered the RMS errors of
        somersault (0.70 against 1.30 deg), thighs (1.1 against 1.7 deg), pelvis height and
        A-P, and raised pelvis lateral (3.3 against 1.6 mm).
    valley_directions : int
        After the gradient steps of the final-scale passes, moves along this many softest
        directions of the outline-motion metric at the current pose (``valley_search``;
        the figures below are for ``lines``, line searches in both senses): the couplings
        that move the outline least (the pike valley: pelvis height, A-P, somersault and
        thighs together), which neither the BFGS steps nor the
        coordinate-wise refinement follow far. In the half-twist's field 3 (seed 0) the
        search had stopped 8.1 mm low at score 0.01480; two valley directions found 0.01469
        at 1.6 mm high. Over the 11 fields (seeds 0-2; with the vetting narrowed to the limb
        stages at the same time) pelvis height 5.17 / 3.76 / 3.97 against 6.05 / 5.83 /
        5.63 mm RMS, A-P 2.2-2.9 against 3.8-4.0, for 6 % more renders (20.9 against 19.4 s
        per field, seed 0). 0: none.
    valley_search : str
        How the final-scale passes use those directions (:func:`mitrack.track.valley.valley_search`):
        ``lines``, a line search along each; ``newton``, the score's quadratic model in their
        span together with the axes of the ``fd_variables`` (pelvis height, whose cast
        shadows the outline metric does not model) and a line search along the model's
        Newton step (:func:`mitrack.optimise.subspace.subspace_newton`). In the half-twist's field 6
        (render seed 2) the fine score's softest direction (32 spp finite differences) was
        pelvis height +2 mm with both arms +0.2 deg and A-P -0.5 mm: 40 times softer than
        the next, with the truth 15 mm along it (cosine 0.93). The metric's three softest
        directions held 40 % of it (squared cosine), with the height axis 97 % (the
        default's two directions and the axis: a 3-D model, 9 evaluations). Re-running
        each field's final pass from the pose that entered it (33 fields, seeds 0-2),
        ``newton`` against ``lines``: pelvis height 2.90 / 3.22 / 4.11 against 2.79 / 3.14 /
        4.44 mm RMS, A-P 2.76 / 3.38 / 3.55 against 2.62 / 3.31 / 4.00, right arm
        0.33 / 0.35 / 0.30 against 0.29 / 0.40 / 0.34 deg, the rest within 0.04, for 3.5 %
        fewer renders in the pass (465-479 against 486-493). A further line search along
        the model's least-curvature direction (6 evaluations, tried in a prototype): height
        2.88 / 3.02 / 4.45 mm, 487-503 renders; not used.
    valley_step : float
        Stencil spacing of ``newton``'s model, in increments (2: 5 mm, 1 deg in the final
        pass). The valley is curved: at 1 increment (32 spp) the model's Newton step moved
        the height 15 mm, at 2 or 4 increments 3-4 mm, and at 1 increment and 8 spp two
        render seeds gave 15 and 2 mm.
    seed : int
    save_images : bool
        Write model and target-through-mask images of every field and camera.
    """

    optimizer: str = "gradient"
    ballistic: bool = True
    scale: float = 0.5
    coarse_scale: float = 0.25
    integrator: str = "studio"
    spp: int = 8
    ad_spp: int = 4
    coarse_ad_spp: int = 16
    sign_spp: int = 0
    ad_integrator: str = "studio_projective"
    ad_edge_spp: int = 1
    coarse_gradient: str = "ad"
    fine_gradient: str = "ad"
    passes: int = 2
    gradient_iterations: int = 0
    coarse_iterations: int = 8
    coarse_refine_rounds: int = 0
    coarse_fallback: bool = False
    joint_iterations: int = 10
    refine_rounds: int = 2
    extra_iterations: int = 4
    extra_gain: float = 1e-3
    reseeds: int = 0
    coarse_retry: float = 1.12
    step_m: float = 0.01
    step_deg: float = 2.0
    max_angle_change_deg: float = 8.0
    max_position_change_m: float = 0.1
    search_angle_deg: float = 90.0
    search_position_m: float = 0.5
    silhouette: bool = True
    limb_scan_deg: float = 40.0
    limb_scan_step_deg: float = 10.0
    limb_scan_margin: float = 0.002
    limb_scan_skip: float = 0.5
    pick_fine: bool = True
    scan_deg: float = 90.0
    scan_step_deg: float = 7.5
    scan_m: float = 0.1
    scan_step_m: float = 0.01
    part_sweeps: int = 1
    crop: bool = True
    window_pixels: bool = True
    indirect_samples: int = 64
    region: str = "window"
    window_margin: float = 0.15
    final_window_margin: float = 0.05
    w_rgb: float = 1.0
    w_norm: float = 0.0
    metric: bool = True
    fd_kinds: tuple = ()
    fd_variables: tuple = ("pelvis_vertical",)
    fd_variables_coarse: bool = False
    fd_scheme: str = "central"
    fallback_scheme: str = "central"
    fd_step: float = 0.25
    valley_directions: int = 2
    valley_search: str = "newton"
    valley_step: float = 2.0
    min_step: float = 0.03
    refine_settle: float = 0.25
    seed: int = 0
    save_images: bool = True

    @property
    def score_settings(self) -> ScoreSettings:
        return ScoreSettings(w_rgb=self.w_rgb, w_norm=self.w_norm, region=self.region)

    @property
    def first_scale(self) -> float:
        """Render scale of pass 0 and the coarse joint pass (``scale`` with one pass)."""
        return self.coarse_scale if (self.coarse_scale and self.passes > 1) else self.scale

    @property
    def joint_passes(self) -> list:
        """The joint passes in order, ``(scale, iterations, refine_rounds)`` each: the
        coarse one (if any), then ``passes - 1`` at ``scale``; pass ``p`` (from 1) uses
        increments ``0.5**p`` times the first pass's."""
        coarse = self.coarse_iterations and self.first_scale != self.scale
        plan = [(self.first_scale, self.coarse_iterations, self.coarse_refine_rounds)] if coarse else []
        return plan + [(self.scale, self.joint_iterations, self.refine_rounds)] * (self.passes - 1)

    @classmethod
    def from_file(cls, path, base: "TrackConfig | None" = None) -> "TrackConfig":
        """Read ``[track]`` of a TOML file over ``base`` (unknown keys are errors)."""
        base = base or cls()
        top = Table(load_toml(path), path)
        top.check_keys(("track", "stage"))
        t = top.sub("track", required=False)
        names = [f.name for f in fields(cls)]
        t.check_keys(names)
        kw = {}
        for f in fields(cls):
            if not t.has(f.name):
                continue
            default = getattr(base, f.name)
            if isinstance(default, bool):
                kw[f.name] = t.bool(f.name)
            elif isinstance(default, int):
                kw[f.name] = t.int(f.name, minimum=0)
            elif isinstance(default, float):
                kw[f.name] = t.num(f.name, minimum=0.0)
            elif f.name == "fd_variables":  # names, checked against the body by the Tracker
                v = t.get(f.name)
                if not isinstance(v, list) or not all(isinstance(k, str) for k in v):
                    raise t.error(f.name, f"expected a list of variable names, got {v!r}")
                kw[f.name] = tuple(v)
            elif isinstance(default, tuple):
                v = t.get(f.name)
                if not isinstance(v, list) or not all(k in ("translation", "orientation", "joint") for k in v):
                    raise t.error(f.name, f"expected a list of variable kinds, got {v!r}")
                kw[f.name] = tuple(v)
            else:
                kw[f.name] = t.str(f.name)
        cfg = replace(base, **kw)
        cfg.validate(f"{path}: track")
        return cfg

    def validate(self, where: str = "TrackConfig") -> None:
        if self.optimizer not in ("gradient", "stepping"):
            raise InputError(f"{where}.optimizer: {self.optimizer!r} is not gradient or stepping")
        if (self.scan_deg > 0 and not self.scan_step_deg > 0) or (self.scan_m > 0 and not self.scan_step_m > 0):
            raise InputError(f"{where}.scan_step_deg / scan_step_m: must be > 0 where scan_deg / scan_m is, "
                             f"got {self.scan_step_deg}, {self.scan_step_m}")  # fmt: skip
        if not self.fd_step > 0:
            raise InputError(f"{where}.fd_step: must be > 0, got {self.fd_step}")
        for name in ("coarse_gradient", "fine_gradient"):
            if getattr(self, name) not in ("ad", "fd"):
                raise InputError(f"{where}.{name}: {getattr(self, name)!r} is not ad or fd")
        projective = [k for k in INTEGRATORS if k.endswith("_projective")]
        if self.ad_integrator not in projective:
            raise InputError(f"{where}.ad_integrator: {self.ad_integrator!r} is not one of the projective "
                             f"integrators {projective}")  # fmt: skip
        for name in ("fd_scheme", "fallback_scheme"):
            if getattr(self, name) not in ("central", "forward"):
                raise InputError(f"{where}.{name}: {getattr(self, name)!r} is not central or forward")
        if self.valley_search not in ("newton", "lines"):
            raise InputError(f"{where}.valley_search: {self.valley_search!r} is not newton or lines")
        if not self.valley_step > 0:
            raise InputError(f"{where}.valley_step: must be > 0, got {self.valley_step}")
        for name in ("min_step", "refine_settle", "window_margin", "final_window_margin"):
            if not getattr(self, name) >= 0:
                raise InputError(f"{where}.{name}: must be >= 0, got {getattr(self, name)}")
        if self.region not in ("masked", "full", "window"):
            raise InputError(f"{where}.region: {self.region!r} is not masked, full or window")
        if not 0 < self.scale <= 4 or not 0 <= self.coarse_scale <= 4:
            raise InputError(f"{where}.scale: must lie in (0, 4], got {self.scale}")
        if min(self.spp, self.ad_spp, self.passes) < 1:
            raise InputError(f"{where}: spp, ad_spp and passes must be >= 1")
        if self.extra_iterations < 0:
            raise InputError(f"{where}.extra_iterations: must be >= 0, got {self.extra_iterations}")
        if self.coarse_ad_spp < 0:
            raise InputError(f"{where}.coarse_ad_spp: must be >= 0, got {self.coarse_ad_spp}")
        if not self.coarse_retry >= 0:
            raise InputError(f"{where}.coarse_retry: must be >= 0, got {self.coarse_retry}")
        if self.reseeds < 0:
            raise InputError(f"{where}.reseeds: must be >= 0, got {self.reseeds}")
        if not self.extra_gain >= 0:
            raise InputError(f"{where}.extra_gain: must be >= 0, got {self.extra_gain}")
        if self.ad_edge_spp < 0:
            raise InputError(f"{where}.ad_edge_spp: must be >= 0, got {self.ad_edge_spp}")
