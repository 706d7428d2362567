"""Settings of a tracking run: :class:`TrackConfig`, the ``[track]`` tables of a config TOML.

The settings are frozen dataclasses grouped by the tracker's phases (:mod:`mitrack.track.tracker`):

=====================  ==========================================================================
``[track]``            the method, the flight model, the render seed, image output
``[track.start]``      the start estimate's bound, the motion prior, the search bounds, pass 0's increments
``[track.hierarchy]``  pass 0: the stages placed on the part-colour silhouettes
``[track.coarse]``     the coarse joint pass (and pass 0's render scale)
``[track.fine]``       the fine joint passes and their valley step
``[track.refine]``     the quadratic refinement after each fine pass's gradient steps
``[track.descent]``    the gradient passes' line searches and BFGS, coarse and fine
``[track.fd]``         finite-difference gradients
``[track.render]``     render scale, samples, integrators, windows, indirect light, score
``[track.checks]``     coarse retry, candidate pick, stage vetting, limb scan, the loss check
``[track.colours]``    the online update of the body's part colours from the tracked fields
=====================  ==========================================================================

All defaults live here, once: each field's metadata holds its one- or two-line ``doc`` and
its bounds (:func:`mitrack.track.settings.setting`), and one routine
(:func:`mitrack.track.settings.check_settings`) validates a config built in code or read
from a file. The shipped example :func:`example_config_path` (``mitrack/configs/track.toml``)
lists every key with its default and doc (:func:`example_toml` writes it); a key of the old
flat ``[track]`` table, or one that left its table, is an error naming its new place
(:data:`MOVED`). What the defaults were chosen on is measured in docs/tracking.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from ..io.toml import Table, load_toml
from ..render.scene import INTEGRATORS
from ..score.difference import ScoreSettings
from .settings import check_settings, commented_toml, group, read_table, setting, to_plain

__all__ = ["TrackConfig", "StartSettings", "HierarchySettings", "CoarseSettings", "FineSettings",
           "RefineSettings", "DescentSettings", "FiniteDifferenceSettings", "RenderSettings", "CheckSettings",
           "ColourSettings", "JointPass", "MOVED", "check_settings", "example_config_path", "example_toml"]  # fmt: skip

KINDS = ("translation", "orientation", "joint")
PROJECTIVE = tuple(k for k in INTEGRATORS if k.endswith("_projective"))


@dataclass(frozen=True)
class StartSettings:
    """``[track.start]``: the start estimate's bound, the motion prior, the search bounds, pass 0's
    increments."""

    max_angle_change_deg: float = setting(8.0, "Largest change of an angle of the start estimate from the previous "
                                          "field's value (deg; the paper's 8).", minimum=0)  # fmt: skip
    max_position_change_m: float = setting(0.1, "The same for positions (m).", minimum=0)
    search_angle_deg: float = setting(90.0, "How far the passes may move an angle from the previous field's value "
                                      "(deg).", minimum=0)  # fmt: skip
    search_position_m: float = setting(0.5, "The same for positions (m).", minimum=0)
    step_deg: float = setting(2.0, "Increment of angles in pass 0 (deg); joint pass p uses 0.5**p of it.", minimum=0)
    step_m: float = setting(0.01, "Increment of positions in pass 0 (m); joint pass p uses 0.5**p of it.", minimum=0)
    prior_weight: float = setting(0.003, "Weight of the motion prior in the joint passes (mitrack.score.prior): each "
                                  "tracked variable's change from the previous field, max_*_change of it costing "
                                  "this fraction of the previous field's score times log 2 (0: none).",
                                  minimum=0, maximum=1)  # fmt: skip
    start: str = setting("extrapolate", "extrapolate: the previous fields extrapolated; ik: where the dataset's "
                         "landmarks hold the field's frame, inverse kinematics of them (bounded by the search "
                         "bounds only), else the extrapolation.", choices=("extrapolate", "ik"))  # fmt: skip


@dataclass(frozen=True)
class HierarchySettings:
    """``[track.hierarchy]``: pass 0, the stage plan placed on the part-colour silhouettes."""

    silhouette: bool = setting(True, "Place each stage, then the whole body, on the part-colour silhouettes (grid "
                               "scan, then downhill stepping); false: pass 0 keeps the start estimate.")  # fmt: skip
    scan_deg: float = setting(90.0, "Half-width of the silhouette grid scan of angles (deg; 0: no scan of angles).",
                              minimum=0)  # fmt: skip
    scan_step_deg: float = setting(7.5, "Spacing of that grid (deg).", above=0)
    scan_m: float = setting(0.1, "Half-width of the grid scan of positions (m; 0: no scan of positions).", minimum=0)
    scan_step_m: float = setting(0.01, "Spacing of that grid (m).", above=0)


@dataclass(frozen=True)
class CoarseSettings:
    """``[track.coarse]``: the joint pass at the coarse scale (the scale of pass 0 too)."""

    scale: float = setting(0.25, "Render scale of pass 0 and the coarse joint pass, relative to the images (0: every "
                           "pass at render.scale).", minimum=0, maximum=4)  # fmt: skip
    iterations: int = setting(8, "Gradient steps of the coarse joint pass (0: no coarse pass).", minimum=0)
    extra_iterations: int = setting(4, "Steps it may take beyond its count while its last line search lowered the "
                                    "score by descent.extra_gain.", minimum=0)  # fmt: skip
    gradient: str = setting("ad", "Search directions: ad (one differentiable render per camera) or fd (central "
                            "finite differences of the forward score).", choices=("ad", "fd"))  # fmt: skip
    ad_spp: int = setting(16, "Samples per pixel of the coarse pass's AD renders (0: render.ad_spp).", minimum=0)


@dataclass(frozen=True)
class FineSettings:
    """``[track.fine]``: the joint passes at ``render.scale`` and their valley step."""

    passes: int = setting(1, "Joint passes at render.scale after the coarse one; increments halve from pass to "
                          "pass.", minimum=0)  # fmt: skip
    iterations: int = setting(10, "Gradient steps of each fine joint pass.", minimum=0)
    extra_iterations: int = setting(16, "Steps a fine pass may take beyond its count while its last line search "
                                    "lowered the score by descent.extra_gain (it ends on convergence, not on its "
                                    "count).", minimum=0)  # fmt: skip
    gradient: str = setting("ad", "Search directions: ad or fd (as coarse.gradient).", choices=("ad", "fd"))
    valley_directions: int = setting(2, "Softest directions of the outline-motion metric searched after the "
                                     "gradient steps (0: no valley step).", minimum=0)  # fmt: skip
    valley_search: str = setting("newton", "newton: the score's quadratic model in their span and the fd axes, then "
                                 "a line search along its Newton step; lines: a line search along each.",
                                 choices=("newton", "lines"))  # fmt: skip
    valley_step: float = setting(2.0, "Stencil spacing of newton's quadratic model (increments).", above=0)


@dataclass(frozen=True)
class RefineSettings:
    """``[track.refine]``: per-variable 3-point quadratic refinement after each fine pass."""

    rounds: int = setting(2, "Refinement rounds after each fine pass's gradient steps (the coarse pass has none).",
                          minimum=0)  # fmt: skip
    settle: float = setting(0.25, "A variable that moved less than this many increments in a round is not refined "
                            "in the later rounds (0: every variable in every round).", minimum=0)  # fmt: skip


@dataclass(frozen=True)
class DescentSettings:
    """``[track.descent]``: the line searches and BFGS of the gradient passes, coarse and fine."""

    metric: bool = setting(True, "Start each field's first BFGS estimate from the inverse outline-motion metric "
                           "instead of the squared increments.")  # fmt: skip
    min_step: float = setting(0.03, "Shortest line-search move (increments of the variable moving most); the "
                              "descent ends after accepting one.", minimum=0)  # fmt: skip
    extra_gain: float = setting(1e-3, "Score decrease, as a fraction of the score, that earns a pass an extra step "
                                "(coarse.extra_iterations, fine.extra_iterations).",
                                minimum=0)  # fmt: skip


@dataclass(frozen=True)
class FiniteDifferenceSettings:
    """``[track.fd]``: finite-difference gradients of the forward score (common random numbers)."""

    kinds: tuple = setting((), "Variable kinds (translation, orientation, joint) whose gradients come from finite "
                           "differences in the AD passes (region masked: every kind).", choices=KINDS)  # fmt: skip
    variables: tuple = setting(("pelvis_vertical",), "Variables (by name) with finite-difference gradients in the "
                               "fine passes beside AD (AD misses the cast shadows' motion).")  # fmt: skip
    scheme: str = setting("central", "central (2 evaluations per variable) or forward (1 + 1 per variable).",
                          choices=("central", "forward"))  # fmt: skip
    fallback_scheme: str = setting("central", "Scheme of the direction tried where a fine pass's AD line search "
                                   "fails.", choices=("central", "forward"))  # fmt: skip
    step: float = setting(0.25, "Finite-difference step, as a fraction of pass 0's increments.", above=0)


@dataclass(frozen=True)
class RenderSettings:
    """``[track.render]``: how the scores and gradients are rendered."""

    scale: float = setting(0.5, "Render scale of the fine passes and the final score, relative to the images.",
                           above=0, maximum=4)  # fmt: skip
    integrator: str = setting("studio", "Integrator of forward scores (studio: every lamp sampled exactly).",
                              choices=INTEGRATORS)  # fmt: skip
    spp: int = setting(8, "Samples per pixel of forward scores.", minimum=1)
    ad_integrator: str = setting("studio_projective", "Integrator of the AD gradients (a projective one: the "
                                 "silhouette edges sampled).", choices=PROJECTIVE)  # fmt: skip
    ad_spp: int = setting(4, "Samples per pixel of the fine passes' AD renders.", minimum=1)
    ad_edge_spp: int = setting(1, "Outline samples per pixel of the projective term (0: ad_spp).", minimum=0)
    crop: bool = setting(True, "Render only the windows' bounding boxes (the same scores, a fraction of the cost).")
    window_pixels: bool = setting(True, "Render only the windows' pixels, not their bounding boxes (AD then renders "
                                  "without films).")  # fmt: skip
    indirect_samples: int = setting(64, "Directions per vertex of the body's baked one-bounce indirect light (0: "
                                    "none).", minimum=0)  # fmt: skip
    region: str = setting("window", "Pixels scored: window (around the body, dilated), masked or full "
                          "(mitrack.score.difference).", choices=("masked", "full", "window"))  # fmt: skip
    window_margin: float = setting(0.15, "Dilation of the window (m at the body).", minimum=0)
    final_window_margin: float = setting(0.05, "Dilation of the fine passes' own window, made at the pose entering "
                                         "them (m; 0: the start estimate's window).", minimum=0)  # fmt: skip
    w_rgb: float = setting(1.0, "Weight of the raw RGB difference in the score.", minimum=0)
    w_norm: float = setting(0.0, "Weight of the normalised-rgb difference in the score.", minimum=0)


@dataclass(frozen=True)
class CheckSettings:
    """``[track.checks]``: the colour score's checks of pass 0 and of the coarse pass, and the
    silhouette check of a field's result (:mod:`mitrack.track.loss`)."""

    pick_fine: bool = setting(True, "Pick among pass 0's candidates and vet their stages by the score at "
                              "render.scale (false: at coarse.scale).")  # fmt: skip
    coarse_retry: float = setting(1.12, "Rerun the coarse pass from pass 0's other candidates where it ends above "
                                  "this many times the last three fields' median (0: never).", minimum=0)  # fmt: skip
    limb_scan_deg: float = setting(40.0, "After the coarse pass, each limb angle is scored on a grid this far either "
                                   "side of its start estimate (deg; 0: no scan).", minimum=0)  # fmt: skip
    limb_scan_step_deg: float = setting(10.0, "Spacing of that grid (deg; 0: no scan).", minimum=0)
    limb_scan_margin: float = setting(0.002, "Relative score decrease a scan's move must give, at two render "
                                      "seeds.", minimum=0)  # fmt: skip
    limb_scan_skip: float = setting(0.5, "Grid values nearer than this many grid steps to the limb's value are not "
                                    "scored.", minimum=0)  # fmt: skip
    lost_cm2: float = setting(70.0, "A field is lost where in a camera the target's body pixels that the model does "
                              "not explain, or the model's pixels outside the target's silhouette, cover more than "
                              "this (cm2 at the body's depth; 0: no check).", minimum=0)  # fmt: skip
    lost_opening_mm: float = setting(20.0, "Radius of the disc that opens those regions first: slivers narrower than "
                                     "its diameter do not count (mm at the body's depth).", minimum=0)  # fmt: skip
    recover: bool = setting(True, "Search a lost field again from a wide scan of the limb chains it names; the pose "
                            "whose check is better is kept.")  # fmt: skip
    recover_scan_deg: float = setting(90.0, "How far either side that scan goes (deg; at hierarchy.scan_step_deg "
                                      "spacing).", minimum=0)  # fmt: skip
    recover_directions: int = setting(3, "A field still lost is searched again from starts along this many of the "
                                      "outline's softest directions, both ways (0: none).", minimum=0)  # fmt: skip
    recover_reach_deg: float = setting(25.0, "How far those starts go: the change of the variable moving most (deg; "
                                       "positions in proportion to their increments).", above=0)  # fmt: skip


@dataclass(frozen=True)
class ColourSettings:
    """``[track.colours]``: the body's part colours updated from the tracked fields
    (:mod:`mitrack.track.colour_update`; off by default)."""

    update: bool = setting(False, "After every field not lost, sample the parts' colours at its tracked pose; the next "
                           "field's colours are the median of the last colours.fields samples.")  # fmt: skip
    fields: int = setting(5, "How many of the last fields' samples that median takes.", minimum=1)


class JointPass(NamedTuple):
    """One joint pass of a field: its number ``p`` (from 1), render scale, gradient steps and
    refinement rounds; its increments are ``shrink = 0.5**p`` times pass 0's."""

    number: int
    scale: float
    iterations: int
    rounds: int

    @property
    def shrink(self) -> float:
        return 0.5**self.number


@dataclass(frozen=True)
class TrackConfig:
    """Settings of a tracking run (the ``[track]`` tables of a config TOML; all optional).

    Build in code by keyword (``TrackConfig(optimizer="stepping")``,
    ``TrackConfig(fine=FineSettings(iterations=3))``) and override with
    :func:`dataclasses.replace`; read a file with :meth:`from_file`. Each field's doc is in
    its metadata (``fields(TrackConfig)[i].metadata["doc"]``) and in the shipped example.
    """

    optimizer: str = setting("gradient", "gradient (derivative directions, line searches, quadratic refinement) or "
                             "stepping (the paper's derivative-free downhill stepping).",
                             choices=("gradient", "stepping"))  # fmt: skip
    ballistic: bool = setting(True, "In the dataset's flight frames, start estimates put the mass centre on the "
                              "parabola under gravity (false: linear extrapolation).")  # fmt: skip
    seed: int = setting(0, "Render seed; every evaluation's seed is derived from it, the field and the pass.",
                        minimum=0)  # fmt: skip
    save_images: bool = setting(True, "Write model and target-through-mask images of every field and camera.")
    start: StartSettings = group(StartSettings, "Start estimate, bounds and increments.")
    hierarchy: HierarchySettings = group(HierarchySettings, "Pass 0 on the part-colour silhouettes.")
    coarse: CoarseSettings = group(CoarseSettings, "The coarse joint pass.")
    fine: FineSettings = group(FineSettings, "The fine joint passes.")
    refine: RefineSettings = group(RefineSettings, "Quadratic refinement.")
    descent: DescentSettings = group(DescentSettings, "Line searches and BFGS.")
    fd: FiniteDifferenceSettings = group(FiniteDifferenceSettings, "Finite-difference gradients.")
    render: RenderSettings = group(RenderSettings, "Rendering and the score.")
    checks: CheckSettings = group(CheckSettings, "Checks of pass 0 and of the coarse pass; the loss check of a field.")
    colours: ColourSettings = group(ColourSettings, "The online update of the body's part colours.")

    @property
    def score_settings(self) -> ScoreSettings:
        """The score's variant and weights (``render.region``, ``w_rgb``, ``w_norm``)."""
        r = self.render
        return ScoreSettings(w_rgb=r.w_rgb, w_norm=r.w_norm, region=r.region)

    @property
    def first_scale(self) -> float:
        """Render scale of pass 0 and the coarse joint pass (``render.scale`` without fine passes)."""
        return self.coarse.scale if (self.coarse.scale and self.fine.passes > 0) else self.render.scale

    @property
    def joint_passes(self) -> list:
        """The joint passes in order (:class:`JointPass` each): the coarse one (if any), then
        ``fine.passes`` at ``render.scale``, numbered from 1."""
        scale = self.render.scale
        coarse = self.coarse.iterations and self.first_scale != scale
        plan = [(self.first_scale, self.coarse.iterations, 0)] if coarse else []
        plan += [(scale, self.fine.iterations, self.refine.rounds)] * self.fine.passes
        return [JointPass(p, *x) for p, x in enumerate(plan, start=1)]

    def validate(self, where: str = "TrackConfig") -> None:
        """Check every setting against its field's type and bounds (:func:`check_settings`)."""
        check_settings(self, where)

    def check_body(self, body, where: str = "track") -> None:
        """Check the settings that name pose variables against ``body`` (``fd.variables``);
        an unknown name is an :class:`InputError` at ``{where}.fd.variables``."""
        body.variables.indices(list(self.fd.variables), f"{where}.fd.variables")

    def to_dict(self) -> dict:
        """The settings as nested plain dicts and lists (JSON-serialisable)."""
        return to_plain(self)

    @classmethod
    def from_file(cls, path, base: "TrackConfig | None" = None) -> "TrackConfig":
        """Read the ``[track]`` tables of a TOML file over ``base`` (default: the defaults).

        Unknown keys are errors; a key of the old flat ``[track]`` table names its new place.
        """
        top = Table(load_toml(path), path)
        top.check_keys(("track", "stage"))
        cfg = read_table(cls, top.get("track", {}), base or cls(), str(path), "track", MOVED)
        cfg.validate(f"{path}: track")
        return cfg


#: Keys of the old flat ``[track]`` table: where each went, or that it was removed.
_NEW_PLACES = {
    "start": ("max_angle_change_deg", "max_position_change_m", "search_angle_deg", "search_position_m", "step_deg",
              "step_m"),
    "hierarchy": ("silhouette", "scan_deg", "scan_step_deg", "scan_m", "scan_step_m"),
    "coarse": ("coarse_scale:scale", "coarse_iterations:iterations", "coarse_gradient:gradient",
               "coarse_ad_spp:ad_spp"),
    "fine": ("passes", "joint_iterations:iterations", "fine_gradient:gradient", "valley_directions", "valley_search",
             "valley_step"),
    "refine": ("refine_rounds:rounds", "refine_settle:settle"),
    "descent": ("metric", "min_step", "extra_gain"),
    "fd": ("fd_kinds:kinds", "fd_variables:variables", "fd_scheme:scheme", "fallback_scheme", "fd_step:step"),
    "render": ("scale", "integrator", "spp", "ad_integrator", "ad_spp", "ad_edge_spp", "crop", "window_pixels",
               "indirect_samples", "region", "window_margin", "final_window_margin", "w_rgb", "w_norm"),
    "checks": ("pick_fine", "coarse_retry", "limb_scan_deg", "limb_scan_step_deg", "limb_scan_margin",
               "limb_scan_skip"),
}  # fmt: skip
MOVED = {old: f"moved to [track.{table}] {new}" for table, keys in _NEW_PLACES.items()
         for old, _, new in (k.partition(":") if ":" in k else (k, "", k) for k in keys)}  # fmt: skip
MOVED["passes"] += " (now the number of fine passes: the old value minus 1)"
MOVED["extra_iterations"] = MOVED["descent.extra_iterations"] = (
    "moved to [track.coarse] extra_iterations and [track.fine] extra_iterations (one per pass kind)"
)
MOVED.update({k: "removed (an experiment that was off by default)" for k in (
    "reseeds", "part_sweeps", "gradient_iterations", "coarse_fallback", "coarse_refine_rounds",
    "fd_variables_coarse", "sign_spp")})  # fmt: skip


# ---------------------------------------------------------------------------- the shipped example
def example_config_path() -> Path:
    """The shipped example config (``mitrack/configs/track.toml``, package data): every key
    of ``[track]`` at its default, one comment each."""
    from importlib.resources import files

    return Path(str(files("mitrack") / "configs" / "track.toml"))


def example_toml(config: TrackConfig | None = None) -> str:
    """The text of a commented config file holding every setting of ``config`` (default:
    the defaults), each key after its doc (the shipped example's text)."""
    header = ["# Tracking settings (mitrack track --config FILE): every key at its default.",
              "# A config file need only hold the keys it changes; unknown keys are errors.", ""]  # fmt: skip
    return commented_toml(config or TrackConfig(), "track", header)
