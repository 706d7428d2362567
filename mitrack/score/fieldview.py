"""One field's target images at one render scale, cropped to where the body is.

A :class:`FieldView` holds, per camera: the decoded target image, the empty-studio plate,
the foreground near the body (target against plate; regions away from the start pose,
such as the cast shadow on the floor, left out), the fixed scoring window (foreground
joined with the model's mask at the start pose, dilated by the largest expected motion),
the target's part-colour classes, and a crop box around the window. Its renderer renders
only the crop boxes, so a score costs a fraction of a full-frame render, and every array it
hands out has the crop's size. On the part classes it gives pass 0's score (the part
silhouettes) and an observation of where the body is (:meth:`FieldView.silhouette_shift`).
"""

from __future__ import annotations

import numpy as np

from ..render.raster import EllipsoidRaster
from ..render.renderer import Renderer
from ..render.scene import Scene
from .difference import ScoreSettings, foreground, near_mask, region_of_interest, without_shadows
from .objective import Objective

#: Crop widths and heights (px): multiples of 8 about 25 % apart. Every new window size
#: compiles the render kernels (a fraction of a second forward, more for a projective
#: gradient; see Renderer.sensor), so sizes come from this ladder: a run's windows then use
#: a handful of sizes per scale, at the cost of a few more pixels than each bounding box.
CROP_SIZES = tuple(sorted({8 * int(np.ceil(16 * 1.25**k / 8)) for k in range(24)}))


def ladder_size(n: int, limit: int) -> int:
    """The smallest :data:`CROP_SIZES` entry >= ``n`` px, or ``limit`` (the image) if smaller."""
    for size in CROP_SIZES:
        if size >= n:
            return min(size, limit)
    return limit


def crop_box(window: np.ndarray, pad: int = 2) -> tuple[int, int, int, int]:
    """Bounding box ``(x, y, width, height)`` of a mask, padded, its size on the
    :data:`CROP_SIZES` ladder, inside the image."""
    h, w = window.shape
    ys, xs = np.nonzero(window)
    if len(xs) == 0:
        return 0, 0, w, h
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + 1 + pad, w)
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + 1 + pad, h)
    cw, ch = ladder_size(x1 - x0, w), ladder_size(y1 - y0, h)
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
    shadows : bool
        The windows include the body's cast shadows away from the body (see
        :func:`mitrack.score.difference.region_of_interest`).
    """

    def __init__(self, scene: Scene, targets, plates, q_start, margin_m: float = 0.15, crop: bool = True,
                 shadows: bool = True):  # fmt: skip
        self.scene = scene
        full = Renderer(scene)
        scene.set_pose(q_start)
        verts = scene.world_vertices(q_start)
        self.crops, self.targets, self.windows, self.ad_boxes = [], [], [], []
        self._fg_args, self._fg = [], None  # the part classes' foreground, made when first asked (fg)
        model_masks = [full.mask(c) for c in range(len(scene.cameras))]
        for c, cam in enumerate(scene.cameras):
            depth = max(float(np.median(cam.depth(verts))), 0.5)
            margin = int(np.ceil(margin_m * cam.fx / depth))
            fg = foreground(targets[c], plates[c])
            window = region_of_interest(targets[c], plates[c], margin, model_masks[c], shadows=shadows, fg=fg)
            box = crop_box(window) if crop else (0, 0, cam.size[0], cam.size[1])
            x, y, w, h = box
            sl = (slice(y, y + h), slice(x, x + w))
            self.crops.append(box)
            self.targets.append(np.ascontiguousarray(targets[c][sl]))
            self.windows.append(np.ascontiguousarray(window[sl]))
            self.ad_boxes.append(self.ad_box(window[sl], targets[c][sl], plates[c][sl], model_masks[c][sl],
                                              margin, fg[sl]) if shadows else None)  # fmt: skip
            close = int(np.ceil(SHADOW_KEEP_M * cam.fx / depth))
            self._fg_args.append((fg, targets[c], plates[c], model_masks[c], close, margin, sl))
        self.renderer = Renderer(scene, crops=self.crops)
        self.ad_renderer = self.renderer.within(self.ad_boxes) if any(b is not None for b in self.ad_boxes) else None
        self._parts = None
        self._q_start = np.array(q_start, float)

    @property
    def fg(self) -> list:
        """Per camera (crop coordinates), the target's body pixels for the part classes, (H,
        W) bool: the foreground near the start pose's mask, without the cast shadows away
        from it (pixels only darker than the plate, with its colour: at take-off the shadow
        touches the feet, and is grey like the tights); close to the mask they may be the
        body. Made on first use: only the scale of the part silhouettes needs it."""
        if self._fg is None:
            self._fg = [np.ascontiguousarray(near_mask(without_shadows(fg, t, p, m, close), m, margin)[sl])
                        for fg, t, p, m, close, margin, sl in self._fg_args]  # fmt: skip
            self._fg_args = None
        return self._fg

    @staticmethod
    def ad_box(window, target, plate, model_mask, margin: int, fg):
        """The part of a window with shadows that can have a derivative, as a box in the
        crop, or None for all of it.

        Parameters
        ----------
        window : ndarray, shape (H, W), bool
            A camera's score window (with the cast shadows), in crop coordinates.
        target, plate : ndarray, shape (H, W, 3)
            The linear target image and the empty studio's render, the same crop.
        model_mask : ndarray, shape (H, W), bool
            The start pose's mask, the same crop.
        margin : int
            Dilation of the body's region, pixels.
        fg : ndarray, shape (H, W), bool
            The target's foreground (:func:`mitrack.score.difference.foreground`), the same crop.

        Returns
        -------
        (int, int, int, int) or None
            ``(x, y, w, h)`` in the crop (pixels, :func:`crop_box`), None when that box is
            the whole crop. :class:`FieldView` keeps one per camera in ``ad_boxes``.

        ``studio_projective`` differentiates the body's shading and outline, not the motion
        of cast shadows (:mod:`mitrack.render.integrator`), so the floor's pixels away from the
        body add nothing to an AD gradient: the box holds the window without them (the
        body's foreground and the start pose's mask, dilated by the margin). In the half-
        twist's side view a window with the shadows spans the whole width of the image.
        """
        body = region_of_interest(target, plate, margin, model_mask, shadows=False, fg=fg) & window
        box = crop_box(body)
        h, w = window.shape
        return None if box == (0, 0, w, h) else box

    @property
    def pixels(self) -> int:
        """Pixels rendered per evaluation (all cameras)."""
        return int(sum(w * h for _, _, w, h in self.crops))

    def objective(self, settings: ScoreSettings, spp: int, segments=None, integrator: str | None = None,
                  window_pixels: bool = True) -> Objective:  # fmt: skip
        """The colour score of poses against this view (a fresh evaluation counter)."""
        windows = self.windows if settings.region == "window" else None
        ad = settings.region == "window" and self.ad_renderer is not None  # boxes for the window score only
        return Objective(self.scene, self.targets, settings, spp=spp, segments=segments, renderer=self.renderer,
                         windows=windows, integrator=integrator, window_pixels=window_pixels,
                         ad_boxes=self.ad_boxes if ad else None,
                         ad_renderer=self.ad_renderer if ad else None)  # fmt: skip

    # ------------------------------------------------------------------ part colours
    def part_classes(self):
        """Colour classes of the body and the target's pixels of each class.

        The model's parts are grouped by the chromaticity of their reflectance (parts
        within ``CLASS_MERGE`` of each other share a class: on the reference body torso,
        skin and hair, legs and feet). Each class's reference chromaticity is measured on a
        render of the model at the field's start pose (lamp colour and shading included);
        every foreground pixel of the target is given the class of the nearest reference,
        or none if it is farther than ``CLASS_REJECT`` or too dark to have a colour.

        Returns
        -------
        part_class : ndarray of int, shape (n_parts,)
            Class of every part (ellipsoid or loft) of the mesh.
        segment_classes : list of set
            Classes of each segment's parts.
        target : list of ndarray (H, W) int8, one per camera
            Class of each target pixel, -1 for background or unknown.
        """
        import drjit as dr

        from ..render.renderer import pixel_means

        if self._parts is not None:
            return self._parts
        mesh = self.scene.mesh
        first = mesh.part_first_vertex()
        n_parts = len(first)
        albedo = mesh.colours[first]
        chroma = albedo / albedo.sum(1, keepdims=True).clip(1e-6)
        part_class = -np.ones(n_parts, int)
        refs = []
        for k in range(n_parts):  # greedy grouping by reflectance chromaticity
            for c, r in enumerate(refs):
                if np.abs(chroma[k] - r).max() < CLASS_MERGE:
                    part_class[k] = c
                    break
            else:
                part_class[k] = len(refs)
                refs.append(chroma[k])
        seg_of_part = mesh.segment[first]
        segment_classes = [set(part_class[seg_of_part == i].tolist()) for i in range(len(self.scene.body.segments))]
        # reference chromaticities of the *rendered* model (lamp colour, shading)
        sc, r = self.scene, self.renderer
        sc.set_pose(self._q_start)
        sums = np.zeros((len(refs), 3))
        for c in range(len(sc.cameras)):
            lab = r.labels(c)
            ok = lab >= 0
            if not ok.any():
                continue
            ys, xs = np.nonzero(ok)  # the model's pixels only, by pixel lists (no film to compile per crop)
            samples = r.pixel_samples(c, xs, ys, 16, 77)
            dr.eval(samples)
            img = np.array(pixel_means(samples, 16), np.float64).reshape(3, -1).T
            cls = part_class[lab[ok]]
            px = img / img.sum(-1, keepdims=True).clip(1e-6)
            for j in range(len(refs)):
                sums[j] += px[cls == j].sum(0) if (cls == j).any() else 0
        counts = sums.sum(1, keepdims=True)
        refs = np.where(counts > 0, sums / counts.clip(1e-9), np.array(refs))
        target = []
        for t, fg in zip(self.targets, self.fg):
            s = t.sum(-1)
            px = t / s[..., None].clip(1e-6)
            d = np.abs(px[..., None, :] - refs[None, None]).max(-1)  # (H, W, classes)
            cls = d.argmin(-1).astype(np.int8)
            good = fg & (d.min(-1) < CLASS_REJECT) & (s > DARK)
            target.append(np.where(good, cls, -1).astype(np.int8))
        self._parts = (part_class, segment_classes, target)
        return self._parts

    def part_silhouette(self, segments=None):
        """``f(q, seed)``: chamfer distance (px) between the model's and the target's pixels
        of each colour class, mean over classes and cameras.

        A wide-basin, part-aware alignment score: the torso must lie on the target's torso
        colour, the arms on skin, the legs on leg colour. For a class whose segments are
        all drawn the distance is symmetric (model to target and back); for a class only
        partly drawn (the head's skin while the arms are not yet in the model) it is one-
        sided, model to target, so that the undrawn parts' pixels cost nothing. Label maps
        only: projected ellipsoid outlines (:mod:`mitrack.render.raster`) for an ellipsoid body,
        much cheaper than ray tracing, else a ray per pixel.

        Parameters
        ----------
        segments : sequence of int, optional
            Segments drawn (None: all).
        """
        import cv2

        part_class, seg_classes, target = self.part_classes()
        n_cls = int(part_class.max()) + 1
        drawn = set(range(len(seg_classes))) if segments is None else set(segments)
        full = [all(j in drawn for j, cl in enumerate(seg_classes) if c in cl) for c in range(n_cls)]
        dist_t = [[cv2.distanceTransform((tc != c).astype(np.uint8), cv2.DIST_L2, 3) if (tc == c).any() else None
                   for c in range(n_cls)] for tc in target]  # fmt: skip
        sc, r = self.scene, self.renderer
        seg_list = None if segments is None else list(segments)
        raster = EllipsoidRaster(sc, self.crops) if EllipsoidRaster.supports(sc.body) else None

        def f(q, seed=0):
            if raster is None:
                sc.set_pose(q, seg_list)
            vals = []
            for v in range(len(sc.cameras)):
                lab = r.labels(v) if raster is None else raster.labels(q, v, seg_list)
                if not (lab >= 0).any():
                    return 1e3
                mc = np.where(lab >= 0, part_class[np.maximum(lab, 0)], -1)
                for c in range(n_cls):
                    m, t = mc == c, target[v] == c
                    if m.any() and dist_t[v][c] is not None:
                        vals.append(float(dist_t[v][c][m].mean()))
                    if full[c] and t.any():
                        # a class the model hides in this view (legs behind the torso): its
                        # target pixels are matched to the model's nearest pixel of any class
                        src = m if m.any() else mc >= 0
                        dm = cv2.distanceTransform((~src).astype(np.uint8), cv2.DIST_L2, 3)
                        vals.append(float(dm[t].mean()))
            return float(np.mean(vals)) if vals else 1e3

        return f

    def silhouette_shift(self, q: np.ndarray, translations, iterations: int = 2) -> np.ndarray | None:
        """Pose ``q`` (m, rad) with its ``translations`` moved so that the model's pixels of the
        root segment's colour classes lie on the target's, in every camera at once.

        An observation of where the body is, however far it moved since ``q`` was estimated:
        each camera's offset between the centroids of the target's and the model's pixels of
        those classes (px), least squares over the cameras through the projection linearised
        at the 3D centroid of the model's parts of those classes; ``iterations`` Gauss-Newton
        steps, each with the model's labels drawn again. The root's classes (the trunk's
        colour on the reference body) keep the arms' and legs' swing out of it.

        Parameters
        ----------
        q : ndarray, shape (n,)
        translations : sequence of int
            Indices of the translation variables that may move (lab axes, m).

        Returns
        -------
        ndarray, shape (n,), or None
            None where fewer than two cameras see those classes in both images
            (``MIN_CLASS_PX`` pixels each), or no translation may move.
        """
        part_class, seg_classes, target = self.part_classes()
        classes = np.array(sorted(seg_classes[0]), int)
        sc, r = self.scene, self.renderer
        idx = np.asarray(list(translations), int)
        if idx.size == 0:
            return None
        axes = np.array([sc.body.variables.variables[int(i)].axis for i in idx], float).T  # (3, m): lab metres per unit
        raster = EllipsoidRaster(sc, self.crops) if EllipsoidRaster.supports(sc.body) else None
        in_cls = np.isin(part_class[sc.mesh.part], classes)  # vertices of those classes' parts
        q, moved = np.array(q, float), False
        for _ in range(iterations):  # a step that fewer than two cameras see ends them
            if raster is None:
                sc.set_pose(q)
            x0 = sc.world_vertices(q)[in_cls].mean(0)
            rows, rhs = [], []
            for v, cam in enumerate(sc.cameras):
                lab = r.labels(v) if raster is None else raster.labels(q, v)
                m = (lab >= 0) & np.isin(part_class[np.maximum(lab, 0)], classes)
                t = np.isin(target[v], classes)
                if m.sum() < MIN_CLASS_PX or t.sum() < MIN_CLASS_PX:
                    continue
                offset = np.array(np.nonzero(t)[::-1]).mean(1) - np.array(np.nonzero(m)[::-1]).mean(1)  # (x, y)
                h = 0.01  # m: the projection is smooth on this scale
                jac = np.stack([(cam.project((x0 + h * e)[None])[0] - cam.project((x0 - h * e)[None])[0]) / (2 * h)
                                for e in np.eye(3)], axis=1)  # fmt: skip
                rows.append(jac @ axes)
                rhs.append(offset)
            if len(rows) < 2:
                break
            step = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
            if not np.all(np.isfinite(step)):
                break
            q[idx] += step
            moved = True
        return q if moved else None


MIN_CLASS_PX = 20  # pixels of a colour class a camera must see in both images to join silhouette_shift
SHADOW_KEEP_M = 0.05  # within this of the start pose's mask, shadow-like pixels count as body (m)
CLASS_MERGE = 0.1  # chromaticity (r, g, b sum to 1): parts closer than this share a class
CLASS_REJECT = 0.12  # target pixels farther than this from every class have none
DARK = 0.01  # linear RGB sum below which a pixel's chromaticity is noise
