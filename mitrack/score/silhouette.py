"""The silhouette check: does the model explain the target's body, in absolute terms?

The colour score of a field is relative: it rises with a loss, but also with the body's pose,
its shading and the noise of the images, so a pose that drifts off over several fields never
stands out against its neighbours. The silhouette check looks instead for *regions* that one
image has and the other lacks, in every camera:

- **outside**: pixels the model covers where the target shows the empty studio (the model's
  label map against the target's foreground, :func:`mitrack.score.difference.foreground`),
  counted only where the model's own render stands out from the plate there: where the body's
  colour and shading match the wall behind it (grey tights on their shaded side against a dark
  wall), the target's foreground has holes that are no evidence of a model out of place;
- **unexplained**: the target's body pixels (foreground, not shadow-like) that the model does
  not explain (neither its mask nor the light it throws, from the foreground of the model's own
  render against the same plate; cast shadows are left out on both sides). Pixels darker than
  half the plate's brightness are not counted as body: in a deep cast shadow the little light
  left is indirect, of another colour than the plate's, and noisy, so the shadow test by
  chromaticity misses it.

Both are opened morphologically with a disc of radius ``radius_m`` at the body's depth, so that
the slivers along the outline where the ellipsoid model and a real body differ, and the edges
of soft shadows, vanish, while a limb out of place (several centimetres wide) stays; the areas
left are converted to square metres at the body's depth. A pose with a joint centre some
centimetres off leaves tens of square centimetres in at least one view; the right pose leaves
none (measured on the movement suite: docs/tracking.md, *Failure flags*).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .difference import foreground

__all__ = ["ViewMismatch", "mismatch_regions", "view_mismatch"]

#: Target pixels darker than this fraction of the plate's brightness are deep shadow, not body.
DEEP_SHADOW = 0.5


@dataclass(frozen=True)
class ViewMismatch:
    """One camera's silhouette mismatch.

    Attributes
    ----------
    camera : str
    outside_m2, unexplained_m2 : float
        Areas of the opened regions, square metres at the body's depth.
    outside_segment, unexplained_segment : int or None
        The body segment that covers most of the outside region, and the one nearest the
        unexplained region (None where the region is empty).
    metres_per_px : float
        The pixel size at the body's depth (m).
    """

    camera: str
    outside_m2: float
    unexplained_m2: float
    outside_segment: int | None
    unexplained_segment: int | None
    metres_per_px: float

    @property
    def worst_m2(self) -> float:
        return max(self.outside_m2, self.unexplained_m2)


def _disc(radius_px: int) -> np.ndarray:
    import cv2

    k = 2 * max(1, int(radius_px)) + 1
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def mismatch_regions(target: np.ndarray, plate: np.ndarray, model_image: np.ndarray, labels: np.ndarray,
                     radius_px: int) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The outside and unexplained regions of one camera.

    Parameters
    ----------
    target, plate, model_image : ndarray, shape (H, W, 3)
        Linear RGB: the target image, the empty studio's render and the model's render (the
        body with its cast shadows), the same resolution.
    labels : ndarray, shape (H, W), int
        The model's part label per pixel (-1: no body), :meth:`mitrack.render.renderer.Renderer.labels`.
    radius_px : int
        Radius of the opening disc (pixels, at least 1).

    Returns
    -------
    outside, unexplained : ndarray, shape (H, W), bool
    """
    import cv2

    mask = labels >= 0
    target_fg = foreground(target, plate)
    t, p = np.asarray(target, np.float32), np.asarray(plate, np.float32)
    deep = t.sum(-1) < DEEP_SHADOW * p.sum(-1)
    target_body = target_fg & foreground(target, plate, shadows=False) & ~deep
    # the model's body and the light it throws, not its cast shadows: a target limb over the
    # model's shadow on the floor is not explained by it
    explained = foreground(model_image, plate, shadows=False) | mask
    se = _disc(radius_px)
    # where the model itself would not be told from the plate, the target's lack of foreground
    # says nothing: only model pixels that stand out count
    seen = foreground(model_image, plate)
    outside = cv2.morphologyEx((mask & seen & ~target_fg).astype(np.uint8), cv2.MORPH_OPEN, se) > 0
    unexplained = cv2.morphologyEx((target_body & ~explained).astype(np.uint8), cv2.MORPH_OPEN, se) > 0
    return outside, unexplained


def _segment_of(region: np.ndarray, labels: np.ndarray, part_segment: np.ndarray, nearest: bool,
                parts=None) -> int | None:  # fmt: skip
    """The segment covering most of ``region`` (``nearest``: the segment whose pixels are
    nearest its pixels, among the parts where ``parts`` is true)."""
    import cv2

    if nearest and parts is not None:
        labels = np.where((labels >= 0) & np.asarray(parts, bool)[np.maximum(labels, 0)], labels, -1)
    if not region.any() or not (labels >= 0).any():
        return None
    if nearest:
        # the label of the nearest body pixel, for every pixel of the region
        _, idx = cv2.distanceTransformWithLabels((labels < 0).astype(np.uint8), cv2.DIST_L2, 5,
                                                 labelType=cv2.DIST_LABEL_PIXEL)  # fmt: skip
        ys, xs = np.nonzero(labels >= 0)
        lab_of_idx = np.full(idx.max() + 1, -1, np.int64)
        lab_of_idx[idx[ys, xs]] = labels[ys, xs]
        parts = lab_of_idx[idx[region]]
        parts = parts[parts >= 0]
    else:
        parts = labels[region & (labels >= 0)]
    if parts.size == 0:
        return None
    segs = part_segment[parts]
    return int(np.bincount(segs).argmax())


def view_mismatch(camera: str, target, plate, model_image, labels, part_segment: np.ndarray,
                  metres_per_px: float, radius_m: float, nearest_parts=None) -> ViewMismatch:  # fmt: skip
    """One camera's :class:`ViewMismatch` (see :func:`mismatch_regions`).

    ``part_segment`` maps a part label to its body segment, shape (n_parts,);
    ``metres_per_px`` is the pixel size at the body's depth (m) and ``radius_m`` the opening
    disc's radius there (m). The unexplained region is put on the segment of the nearest
    part among ``nearest_parts`` (bool, shape (n_parts,); None: all): a limb's target pixels
    off the model lie beside the model's torso as often as beside its own limb, and the limb
    is what a recovery must move.
    """
    radius_px = max(1, int(round(radius_m / metres_per_px)))
    outside, unexplained = mismatch_regions(target, plate, model_image, labels, radius_px)
    px = metres_per_px**2
    return ViewMismatch(camera, float(outside.sum() * px), float(unexplained.sum() * px),
                        _segment_of(outside, labels, part_segment, nearest=False),
                        _segment_of(unexplained, labels, part_segment, nearest=True, parts=nearest_parts),
                        float(metres_per_px))  # fmt: skip
