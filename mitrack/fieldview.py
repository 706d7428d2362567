"""One field's target images at one render scale, cropped to where the body is.

A :class:`FieldView` holds, per camera: the decoded target image, the empty-studio plate,
the foreground (target against plate, cast shadows left out), the fixed scoring window
(foreground joined with the model's mask at the start pose, dilated by the largest expected
motion), and a crop box around the window. Its renderer renders only the crop boxes, so a
score costs a fraction of a full-frame render (at 384x288 a crop renders in about 10 ms
instead of 35 ms), and every array it hands out has the crop's size.
"""

from __future__ import annotations

import numpy as np

from .objective import Objective
from .render import Renderer
from .scene import Scene
from .score import ScoreSettings, foreground, region_of_interest

CROP_ALIGN = 8  # px: crop sizes are rounded up to a multiple of this


def crop_box(window: np.ndarray, pad: int = 2, align: int = CROP_ALIGN) -> tuple[int, int, int, int]:
    """Bounding box ``(x, y, width, height)`` of a mask, padded and size-aligned, in image."""
    h, w = window.shape
    ys, xs = np.nonzero(window)
    if len(xs) == 0:
        return 0, 0, w, h
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + 1 + pad, w)
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + 1 + pad, h)
    cw = min(w, -(-(x1 - x0) // align) * align)
    ch = min(h, -(-(y1 - y0) // align) * align)
    x0, y0 = min(x0, w - cw), min(y0, h - ch)
    return int(x0), int(y0), int(cw), int(ch)


class FieldView:
    """Targets of one field at one scale, with windows and crops.

    Parameters
    ----------
    scene : Scene
        The tracking scene at this scale.
    targets : list of ndarray, each (H, W, 3)
        Linear target images at the scene's render resolution.
    plates : list of ndarray, each (H, W, 3)
        Renders of the studio without the body at the same resolution.
    q_start : ndarray, shape (n_variables,)
        Start pose of the field (its mask joins the windows).
    margin_m : float
        Window dilation in metres at the body (converted to pixels per camera).
    crop : bool
        Render crop boxes only.
    """

    def __init__(self, scene: Scene, targets, plates, q_start, margin_m: float = 0.15, crop: bool = True):
        self.scene = scene
        full = Renderer(scene)
        scene.set_pose(q_start)
        verts = scene.world_vertices(q_start)
        self.crops, self.targets, self.windows, self.fg = [], [], [], []
        for c, cam in enumerate(scene.cameras):
            depth = max(float(np.median(cam.depth(verts))), 0.5)
            margin = int(np.ceil(margin_m * cam.fx / depth))
            window = region_of_interest(targets[c], plates[c], margin, full.mask(c))
            box = crop_box(window) if crop else (0, 0, cam.size[0], cam.size[1])
            x, y, w, h = box
            sl = (slice(y, y + h), slice(x, x + w))
            self.crops.append(box)
            self.targets.append(np.ascontiguousarray(targets[c][sl]))
            self.windows.append(np.ascontiguousarray(window[sl]))
            self.fg.append(np.ascontiguousarray(foreground(targets[c], plates[c], shadows=False)[sl]))
        self.renderer = Renderer(scene, crops=self.crops)
        self._dist = None

    @property
    def pixels(self) -> int:
        """Pixels rendered per evaluation (all cameras)."""
        return int(sum(w * h for _, _, w, h in self.crops))

    def objective(self, settings: ScoreSettings, spp: int, segments=None, integrator: str | None = None) -> Objective:
        """The colour score of poses against this view (a fresh evaluation counter)."""
        windows = self.windows if settings.region == "window" else None
        return Objective(self.scene, self.targets, settings, spp=spp, segments=segments,
                         renderer=self.renderer, windows=windows, integrator=integrator)  # fmt: skip

    def silhouette(self):
        """``f(q, seed)``: symmetric chamfer distance (px) between the whole model's mask
        and the target's foreground, mean over cameras.

        The whole body is drawn (limbs at their current values): the torso alone fits
        inside the body's silhouette in many places, the whole body in one. Masks only (a
        ray per pixel), so an evaluation costs a few milliseconds.
        """
        import cv2

        if self._dist is None:
            self._dist = [cv2.distanceTransform((~fg).astype(np.uint8), cv2.DIST_L2, 3) for fg in self.fg]
        sc, r = self.scene, self.renderer

        def f(q, seed=0):
            sc.set_pose(q)
            vals = []
            for c in range(len(sc.cameras)):
                m = r.mask(c)
                if not m.any():
                    return 1e3
                dm = cv2.distanceTransform((~m).astype(np.uint8), cv2.DIST_L2, 3)
                fg = self.fg[c]
                vals.append(0.5 * float(self._dist[c][m].mean()) + 0.5 * float(dm[fg].mean() if fg.any() else 0.0))
            return float(np.mean(vals))

        return f
