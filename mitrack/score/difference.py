"""The colour-difference score between model and target images.

After Yeadon, Trewartha & Knight (2004): the mean colour difference between the model image
and the target image over the *mask* (the pixels the model covers), as an equal-weight mix
of raw RGB and intensity-normalised rgb differences. Everything is in linear RGB: targets
are decoded from their transfer curve (sRGB or BT.709) with colour-science first.

Per pixel, with M and T the model and target linear RGB (3,)::

    d_rgb  = mean_c |M_c - T_c|
    d_norm = mean_c |m_c - t_c|,   m = M / (M_r + M_g + M_b + eps)  (likewise t)
    d      = w_rgb * d_rgb + w_norm * d_norm

The *masked* score is the mean of d over the model's mask (the paper's), the *full* score its
mean over the image (which also penalises body pixels the model fails to cover), and the
*window* score its mean over a fixed region of interest around the body (the full score
without most of the background, whose render noise would otherwise swamp the pose signal;
see :func:`region_of_interest`). All are averaged over cameras.

The Dr.Jit version is differentiable through a projective integrator. In the masked score
the mask itself is held fixed (it is a step function of the pose); use the full score when
silhouette gradients from both sides of the outline are wanted. With ``sign_images``, the
sign of each |.| is taken from a less noisy render (render noise otherwise flips signs where
the true difference is small and biases the L1 gradient).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.colour import TRANSFERS, decode, encode  # noqa: F401  (re-exported: the score's inputs)

REGIONS = ("masked", "full", "window")


@dataclass(frozen=True)
class ScoreSettings:
    """Weights and variant of the score.

    Attributes
    ----------
    w_rgb, w_norm : float
        Weights of the raw-RGB and normalised-rgb terms (paper: equal).
    eps : float
        Added to the channel sum before normalising (linear image units); damps the noise
        of dark pixels.
    region : str
        ``masked`` (the paper's), ``full`` or ``window``.
    """

    w_rgb: float = 0.5
    w_norm: float = 0.5
    eps: float = 0.02
    region: str = "masked"

    def __post_init__(self):
        if self.region not in REGIONS:
            raise ValueError(f"ScoreSettings(): region must be one of {REGIONS}, got {self.region!r}")
        if self.w_rgb < 0 or self.w_norm < 0 or self.w_rgb + self.w_norm <= 0:
            raise ValueError(f"ScoreSettings(): weights must be >= 0 and not both 0, got {self.w_rgb}, {self.w_norm}")


def pixel_difference(model: np.ndarray, target: np.ndarray, s: ScoreSettings = ScoreSettings()):
    """Per-pixel colour difference d (H, W) of two linear RGB images (H, W, 3)."""
    M = np.asarray(model, np.float64)
    T = np.asarray(target, np.float64)
    if M.shape != T.shape:
        raise ValueError(f"score.pixel_difference(): shapes differ: {M.shape} vs {T.shape}")
    d = np.zeros(M.shape[:2])
    if s.w_rgb:
        d += s.w_rgb * np.abs(M - T).mean(-1)
    if s.w_norm:
        m = M / (M.sum(-1, keepdims=True) + s.eps)
        t = T / (T.sum(-1, keepdims=True) + s.eps)
        d += s.w_norm * np.abs(m - t).mean(-1)
    return d


def score_view(model, target, mask=None, s: ScoreSettings = ScoreSettings()) -> float:
    """Score of one view. ``mask`` (H, W) bool: the model mask (``masked``) or the region
    of interest (``window``); unused for ``full``.

    An empty mask scores ``inf`` (the model left the image: never a good pose).
    """
    return region_mean(pixel_difference(model, target, s), mask, s)


def region_mean(d: np.ndarray, mask=None, s: ScoreSettings = ScoreSettings()) -> float:
    """Mean of a per-pixel difference ``d`` (H, W) over the score's region (float64 sum):
    the whole image (``full``) or ``mask`` (H, W) bool; an empty mask gives ``inf``."""
    d = np.asarray(d)
    if s.region == "full":
        return float(d.mean(dtype=np.float64))
    if mask is None:
        raise ValueError(f"score.region_mean(): the {s.region} score needs a mask")
    n = int(np.count_nonzero(mask))
    return float(d[mask].sum(dtype=np.float64) / n) if n else float("inf")


def score(models, targets, masks=None, s: ScoreSettings = ScoreSettings()) -> float:
    """Mean score over cameras (lists of (H, W, 3) images and (H, W) masks)."""
    masks = masks if masks is not None else [None] * len(models)
    return float(np.mean([score_view(m, t, k, s) for m, t, k in zip(models, targets, masks)]))


# ---------------------------------------------------------------------------- Dr.Jit
def pixel_difference_dr(model, target, s: ScoreSettings, sign_model=None):
    """Dr.Jit per-pixel difference, ``TensorXf`` (H, W, 1); differentiable in ``model``.

    Parameters
    ----------
    model : mitsuba.TensorXf, (H, W, 3)
        Differentiable render.
    target : mitsuba.TensorXf, (H, W, 3)
    sign_model : mitsuba.TensorXf, (H, W, 3), optional
        A less noisy render whose differences give the signs of the absolute values.
    """
    import drjit as dr

    def absdiff(a, b, a_sign):
        if a_sign is None:
            return dr.abs(a - b)
        return dr.sign(dr.detach(a_sign) - b) * (a - b)

    d = 0.0
    if s.w_rgb:
        d = d + s.w_rgb * dr.mean(absdiff(model, target, sign_model), axis=2)
    if s.w_norm:

        def norm(x):
            tot = dr.sum(x, axis=2)
            return x / dr.reshape(type(x), tot + s.eps, (x.shape[0], x.shape[1], 1))

        sm = None if sign_model is None else norm(sign_model)
        d = d + s.w_norm * dr.mean(absdiff(norm(model), norm(target), sm), axis=2)
    return d


def colour_difference_dr(model, target, s: ScoreSettings):
    """Per-pixel difference d of pixel lists (``mi.Color3f``, shape (n,)) -> ``mi.Float``
    (n,): :func:`pixel_difference` for the pixels of a window (not differentiated).

    Not :func:`pixel_difference_dr` on an (n, 1, 3) tensor: its channel mean rounds
    differently in the last bit, and on the half-twist that alone moved the tracked
    results by as much as the variants compared in docs/history/ differ, so the measured
    figures (docs/results.md) belong to this arithmetic."""
    import drjit as dr

    def l1(a, b):
        return (dr.abs(a.x - b.x) + dr.abs(a.y - b.y) + dr.abs(a.z - b.z)) / 3.0

    d = 0.0
    if s.w_rgb:
        d = d + s.w_rgb * l1(model, target)
    if s.w_norm:
        d = d + s.w_norm * l1(model / (model.x + model.y + model.z + s.eps),
                              target / (target.x + target.y + target.z + s.eps))  # fmt: skip
    return d


def score_view_dr(model, target, mask=None, s: ScoreSettings = ScoreSettings(), sign_model=None,
                  count: int | None = None):  # fmt: skip
    """Differentiable score of one view (a width-1 Dr.Jit Float).

    ``mask`` is a numpy (H, W) bool array held fixed (see the module notes). ``count``
    (default: the mask's pixels) is the number of pixels the mean is taken over: a render
    of part of a view's window (:class:`mitrack.score.objective.Objective`'s AD boxes) gives its
    pixels' share of the whole window's score.
    """
    import drjit as dr
    import mitsuba as mi

    d = pixel_difference_dr(model, target, s, sign_model)
    if s.region == "full":
        return dr.mean(d, axis=None)
    if mask is None:
        raise ValueError(f"score.score_view_dr(): the {s.region} score needs a mask")
    n = max(int(np.count_nonzero(mask) if count is None else count), 1)
    w = mi.TensorXf(np.asarray(mask, np.float32) / n)
    return dr.sum(d * w, axis=None)


def foreground(
    target: np.ndarray,
    plate: np.ndarray,
    min_threshold: float = 0.1,
    shadows: bool = True,
    blur_px: float = 0.7,
    min_area: float = 8e-4,
) -> np.ndarray:
    """Pixels (H, W) bool where the target differs from the empty-studio ``plate``.

    Both images are blurred (Gaussian, ``blur_px`` pixels), and their difference relative
    to the plate's brightness (mean absolute RGB difference over plate mean + 0.01) is
    thresholded at median + 8 MAD, at least ``min_threshold``: a relative difference finds
    the body against the dark back wall as well as against the lit floor (an absolute one
    missed 65-75 % of the body in the half-twist's front view). Connected regions smaller
    than ``min_area`` (fraction of the image) are dropped: the rendering noise of a
    path-traced target or of video otherwise scatters isolated pixels over the whole frame
    (on the 32-spp half-twist, dilated by the window margin they covered 25-60 % of the
    frames). The body, its limbs (connected to it) and its cast shadows are far larger.
    With ``shadows = False`` pixels that are only darker than the plate with its
    chromaticity (a shadow) are left out.
    """
    import cv2

    t = np.asarray(target, np.float32)
    p = np.asarray(plate, np.float32)
    if blur_px > 0:
        t = cv2.GaussianBlur(t, (0, 0), blur_px)
        p = cv2.GaussianBlur(p, (0, 0), blur_px)
    d = np.abs(t - p).mean(-1) / (p.mean(-1) + 0.01)
    med = np.median(d)
    mad = np.median(np.abs(d - med)) + 1e-6
    fg = d > max(min_threshold, med + 8.0 * mad)
    if not shadows:
        st, sp = t.sum(-1), p.sum(-1)
        chroma = pixel_difference(t, p, ScoreSettings(w_rgb=0.0, w_norm=1.0))
        fg &= ~((st < 0.9 * sp) & (chroma < 0.06))
    if min_area > 0 and fg.any():
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= max(4.0, min_area * fg.size)
        keep[0] = False
        fg = keep[labels]
    return fg


def without_shadows(fg: np.ndarray, target: np.ndarray, plate: np.ndarray, mask: np.ndarray,
                    keep_px: int) -> np.ndarray:  # fmt: skip
    """Foreground pixels (H, W bool) less the cast shadows away from the model's ``mask``.

    A shadow pixel is only darker than the ``plate`` with its chromaticity
    (:func:`foreground` with ``shadows = False``). Within ``keep_px`` of ``mask`` such pixels
    are kept, since grey tights against a lit grey floor look the same; farther out they are
    dropped: at a take-off the shadow touches the feet and would count as leg pixels.
    """
    import cv2

    body = foreground(target, plate, shadows=False)
    k = 2 * int(keep_px) + 1
    near = cv2.dilate(np.asarray(mask, np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    return np.asarray(fg, bool) & (body | near)


def near_mask(fg: np.ndarray, mask: np.ndarray, margin_px: int) -> np.ndarray:
    """The connected regions of ``fg`` (H, W bool) that come within ``margin_px`` of ``mask``:
    the body's own pixels, not its shadow on a floor or wall away from the start pose."""
    import cv2

    k = 2 * int(margin_px) + 1
    near = cv2.dilate(np.asarray(mask, np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    n, labels = cv2.connectedComponents(np.asarray(fg, np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[fg & near])] = True
    keep[0] = False
    return keep[labels]


def region_of_interest(target: np.ndarray, plate: np.ndarray, margin_px: int,
                       model_mask: np.ndarray | None = None, min_threshold: float = 0.1,
                       shadows: bool = True, fg: np.ndarray | None = None):  # fmt: skip
    """Fixed scoring window of one view: where the body is or may move to.

    Pixels whose colour differs from the empty-studio ``plate`` (foreground) by more than a
    robust noise threshold, joined with the model's mask at the start pose, then dilated by
    ``margin_px``. With ``shadows = False`` (and a ``model_mask``) only the foreground
    regions within ``margin_px`` of the model count: the body, not its cast shadow on the
    floor a metre away. That halves the rendered area, but the shadow carries the body's
    height: on the half-twist, windows without it left pelvis height several millimetres
    worse than windows with it.

    Parameters
    ----------
    target, plate : ndarray, (H, W, 3)
        Linear target image and a render (or photograph) of the studio without the body.
    margin_px : int
        Dilation radius in pixels: the largest expected image motion of the body.
    model_mask : ndarray, (H, W) bool, optional
    fg : ndarray, (H, W) bool, optional
        ``foreground(target, plate, min_threshold)`` if the caller has it already.

    Returns
    -------
    ndarray, (H, W) bool
    """
    import cv2

    fg = foreground(target, plate, min_threshold) if fg is None else np.asarray(fg, bool)
    if model_mask is not None:
        fg = (fg if shadows else near_mask(fg, model_mask, margin_px)) | np.asarray(model_mask, bool)
    fg = fg.astype(np.uint8)
    if margin_px > 0:
        k = 2 * int(margin_px) + 1
        fg = cv2.dilate(fg, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return fg.astype(bool)
