"""The tracking objective: pose -> score against target images, with gradients.

One :class:`Objective` binds a scene, its renderer, the target images of one field
(linear RGB at render resolution) and the score settings. It evaluates

* :meth:`Objective.value`: the forward score of a pose (renders every camera; with the
  masked score, also the model masks), at a given spp and seed;
* :meth:`Objective.gradient_ad`: the Dr.Jit derivative of the score w.r.t. chosen pose
  variables, through the scene's projective integrator: for the window score from the
  windows' pixels and the body's outline, without films (:mod:`mitrack.score.windowgrad`),
  otherwise from films of the images (or of the AD boxes); optionally with the signs of
  the L1 terms taken from a higher-spp forward render (removes most of the noise bias);
* :meth:`Objective.gradient_vertices`: the same derivative w.r.t. every posed mesh vertex
  (lab frame), for variables that move vertices other than the pose (body shape,
  :mod:`mitrack.experimental.customise`);
* :meth:`Objective.gradient_fd`: central finite differences at a common seed (common
  random numbers), the stand-in where AD is unreliable.

With a :class:`mitrack.score.prior.PosePrior` in ``prior`` the forward score and the AD
gradient include it; :meth:`Objective.image_value` is the score without it.

Only segments in ``segments`` are drawn (the stage's variables plus their parents).
"""

from __future__ import annotations

import numpy as np

from ..render.renderer import Renderer
from ..render.scene import Scene
from .difference import ScoreSettings, colour_difference_dr, pixel_difference_dr, region_mean, score_view_dr


class Objective:
    """Score of poses against one set of target images.

    Parameters
    ----------
    scene : Scene
    targets : list of ndarray, each (H, W, 3)
        Linear target images at the scene's render resolution, one per camera.
    settings : ScoreSettings
    spp : int
        Samples per pixel of forward renders.
    segments : sequence of int, optional
        Segments to draw (None: all).
    cameras : sequence of int, optional
        Cameras to use (None: all).
    windows : list of ndarray, each (H, W) bool, optional
        Fixed regions of interest per camera, required by the ``window`` score.
    integrator : str, optional
        Integrator of forward scores (default: the scene's; ``studio`` is nearly noise-free).
    window_pixels : bool
        With the ``window`` score, render only the windows' pixels for forward scores
        (the same estimator as the images; at the half-twist's 0.5 scale the windows fill
        17-49 % of their bounding boxes). False renders the boxes.
    ad_boxes : list of tuple or None, optional
        With the ``window`` score, the part ``(x, y, width, height)`` of each camera's
        images (this objective's pixel coordinates; None: all of it) that the
        differentiable renders cover. Pixels outside it must have no derivative: the
        window's cast shadow on the floor away from the body, whose motion
        ``studio_projective`` does not differentiate (:class:`mitrack.score.fieldview.FieldView`).
        Each box's pixels keep their share of the window's mean, so the gradient is the
        whole window's.
    ad_renderer : Renderer, optional
        Renderer of the ``ad_boxes`` (made here if not given; a view shares one).

    Attributes
    ----------
    prior : mitrack.score.prior.PosePrior or None
        Added to :meth:`value` and :meth:`gradient_ad` (and so to :meth:`gradient_fd`);
        None when made (the tracker sets it for the joint passes).
    """

    def __init__(self, scene: Scene, targets, settings: ScoreSettings = ScoreSettings(),
                 spp: int = 16, segments=None, cameras=None, renderer: Renderer | None = None,
                 windows=None, integrator: str | None = None, window_pixels: bool = True,
                 ad_boxes=None, ad_renderer: Renderer | None = None):  # fmt: skip
        self.scene = scene
        self.prior = None
        self.renderer = renderer or Renderer(scene)
        self.targets = [np.asarray(t, np.float32) for t in targets]
        self.settings = settings
        self.spp = int(spp)
        self.segments = None if segments is None else tuple(segments)
        self.cameras = list(range(len(scene.cameras))) if cameras is None else list(cameras)
        for c in self.cameras:
            w, h = self.renderer.size(c)
            if self.targets[c].shape != (h, w, 3):
                raise ValueError(
                    f"Objective(): target {c} has shape {self.targets[c].shape}, "
                    f"camera {scene.cameras[c].name!r} renders ({h}, {w}, 3)"
                )
        if settings.region == "window" and windows is None:
            raise ValueError("Objective(): the window score needs windows (regions of interest)")
        self.windows = windows
        self.integrator = integrator
        self._targets_dr = None
        self._windows_dr = None
        self.window_pixels = bool(window_pixels)
        self.ad_boxes, self.ad_renderer = None, self.renderer
        if ad_boxes is not None and any(b is not None for b in ad_boxes):
            if settings.region != "window":
                raise ValueError(f"Objective(): ad_boxes need the window score, not {settings.region!r}")
            self.ad_boxes = [None if b is None else tuple(int(v) for v in b) for b in ad_boxes]
            self.ad_renderer = ad_renderer or self.renderer.within(self.ad_boxes)
            for c in self.cameras:
                box = self.ad_boxes[c]
                want = self.renderer.size(c) if box is None else tuple(box[2:])
                if self.ad_renderer.size(c) != want:
                    raise ValueError(f"Objective(): ad_renderer's images of camera {c} are "
                                     f"{self.ad_renderer.size(c)} px, its AD box {want}")  # fmt: skip
        self._ad_targets_dr = None
        self.evaluations = 0  # forward pose evaluations (each renders every camera)
        self._last = None  # (key, value) of the last forward score

    @property
    def renders(self) -> int:
        extra = self.ad_renderer.renders if self.ad_renderer is not self.renderer else 0
        return self.renderer.renders + extra

    def value(self, q: np.ndarray, seed: int = 0, spp: int | None = None) -> float:
        """Forward score of pose ``q``: :meth:`image_value`, plus the prior if there is one."""
        v = self.image_value(q, seed, spp)
        return v if self.prior is None else v + self.prior.value(q)

    def image_value(self, q: np.ndarray, seed: int = 0, spp: int | None = None) -> float:
        """Forward image score of pose ``q`` (mean over cameras).

        Renders are deterministic for a seed, so the last pose's score is remembered: asking
        again for the same ``(q, seed, spp)`` renders nothing and counts no evaluation.
        """
        key = (np.asarray(q, float).tobytes(), int(seed), spp)
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        self.scene.set_pose(q, self.segments)
        self.evaluations += 1
        spp = int(spp or self.spp)
        if self.settings.region == "window" and self.window_pixels:
            vals = self._window_values(spp, seed)
        else:
            vals = self._image_values(spp, seed)
        self._last = (key, float(np.mean(vals)))
        return self._last[1]

    def _image_values(self, spp: int, seed: int) -> list:
        """Per-camera scores from whole (cropped) images; differences in Dr.Jit, float64 mean."""
        import drjit as dr

        targets = self._targets_tensors()
        diffs = []  # per-pixel differences (H, W): no colour image is copied to numpy
        for c in self.cameras:
            img = self.renderer.image_tensor(c, spp=spp, seed=seed, integrator=self.integrator)
            diffs.append(pixel_difference_dr(img, targets[c], self.settings))
        dr.eval(*diffs)
        return [region_mean(np.array(d, np.float32).reshape(d.shape[:2]), self._mask(c), self.settings)
                for c, d in zip(self.cameras, diffs)]  # fmt: skip

    def _window_values(self, spp: int, seed: int) -> list:
        """Per-camera window scores, rendering the windows' pixels only, every camera in
        one kernel (:meth:`mitrack.render.renderer.Renderer.list_samples`)."""
        import drjit as dr

        from ..render.renderer import pixel_means

        pixels, target = self._window_list()
        if not sum(pixels.counts):
            return [float("inf")] * len(self.cameras)
        samples = self.renderer.list_samples(pixels, spp, seed, self.integrator)
        dr.eval(samples)
        diff = np.array(colour_difference_dr(pixel_means(samples, spp), target, self.settings), np.float32)
        return [float(diff[s].mean(dtype=np.float64)) if n else float("inf")
                for s, n in zip(pixels.slices(), pixels.counts)]  # fmt: skip

    def _window_list(self):
        """Every camera's window pixels in one :class:`mitrack.render.renderer.PixelList` and the
        target at them (``mi.Color3f``), made once."""
        import mitsuba as mi

        if self._windows_dr is None:
            px = [np.nonzero(self.windows[c])[::-1] for c in self.cameras]  # (columns, rows)
            tg = np.concatenate([self.targets[c][ys, xs].astype(np.float32) for c, (xs, ys) in zip(self.cameras, px)])
            pixels = self.renderer.pixel_list(self.cameras, *zip(*px))
            self._windows_dr = (pixels, mi.Color3f(np.ascontiguousarray(tg.T)))
        return self._windows_dr

    def forget(self) -> None:
        """Drop the remembered last score (call after changing the scene's geometry)."""
        self._last = None

    def _mask(self, c: int):
        if self.settings.region == "masked":
            return self.renderer.mask(c)
        if self.settings.region == "window":
            return self.windows[c]
        return None

    def gradient_fd(self, q: np.ndarray, indices, steps, seed: int = 0,
                    spp: int | None = None) -> np.ndarray:  # fmt: skip
        """Central finite-difference gradient w.r.t. ``q[indices]`` at a common seed."""
        g = np.zeros(len(indices))
        for k, (i, h) in enumerate(zip(indices, np.broadcast_to(steps, len(indices)))):
            qp, qm = q.copy(), q.copy()
            qp[i] += h
            qm[i] -= h
            g[k] = (self.value(qp, seed, spp) - self.value(qm, seed, spp)) / (2 * h)
        return g

    def gradient_ad(self, q: np.ndarray, indices, seed: int = 0, spp: int | None = None,
                    sign_spp: int | None = None) -> tuple[float, np.ndarray]:  # fmt: skip
        """Dr.Jit derivative of the score w.r.t. ``q[indices]``.

        Parameters
        ----------
        sign_spp : int, optional
            Take the signs of the L1 terms from a forward render at this spp.

        Returns
        -------
        value : float
            The (differentiable render's) score, with the prior if there is one.
        grad : ndarray, shape (len(indices),)
            The image term rounded by :func:`quantise_gradient` (reproducible from run to
            run), plus the prior's.
        """
        import drjit as dr
        import mitsuba as mi

        spp = int(spp or self.spp)
        masks, signs = {}, {}
        if self.settings.region != "full" or sign_spp:
            if self.settings.region == "masked" or sign_spp:  # window masks need no pose
                self.scene.set_pose(q, self.segments)
            for c in self.cameras:
                masks[c] = self._mask(c)
                if sign_spp:
                    hi = self.ad_renderer.image(c, spp=sign_spp, seed=seed + 104729,
                                             integrator=self.scene.spec.render.ad_integrator)  # fmt: skip
                    signs[c] = mi.TensorXf(hi)
        qd = mi.Float64(np.asarray(q, float))
        dr.enable_grad(qd)
        self.scene.set_pose_dr(qd, self.segments)
        if self.filmless(sign_spp):
            total = self._window_score_dr(spp, seed)
        else:
            total = self._score_dr(spp, seed, masks, signs)
        dr.backward(total)
        grad = quantise_gradient(np.array(dr.grad(qd), dtype=float)[np.asarray(indices)])
        value = float(np.array(total).ravel()[0])
        self.evaluations += 1
        # leave the scene in a plain (non-AD) state
        self.scene.set_pose(q, self.segments)
        if self.prior is not None:
            value += self.prior.value(q)
            grad = grad + self.prior.gradient(q, indices)
        return value, grad

    def _targets_tensors(self) -> list:
        """The targets as ``mi.TensorXf`` (H, W, 3), made once."""
        import mitsuba as mi

        if self._targets_dr is None:
            self._targets_dr = [None if t is None else mi.TensorXf(t) for t in self.targets]
        return self._targets_dr

    def filmless(self, sign_spp: int | None = None) -> bool:
        """Whether :meth:`gradient_ad` (with this ``sign_spp``) renders without films: by
        :func:`mitrack.score.windowgrad.window_loss_dr` (the window score from pixel lists, an
        integrator that differentiates its samples directly). That needs the ``window`` region,
        ``window_pixels``, no ``sign_spp`` and a projective AD integrator without radiative
        backpropagation (e.g. ``studio_projective``); otherwise films of the (AD) boxes."""
        if not (self.settings.region == "window" and self.window_pixels and not sign_spp):
            return False
        integ = self.scene.integrator(self.scene.spec.render.ad_integrator)
        return hasattr(integ, "proj_detail") and not getattr(integ, "radiative_backprop", True)

    def _window_score_dr(self, spp: int, seed: int):
        """The differentiable mean window score over cameras, without films
        (:func:`mitrack.score.windowgrad.window_loss_dr`; outline samples: ``edge_spp`` per
        window pixel, or ``spp``)."""
        from .windowgrad import edge_samples, window_loss_dr

        integ = self.scene.integrator(self.scene.spec.render.ad_integrator)
        edge = int(self.scene.spec.render.edge_spp) or int(spp)
        pixels, target = self._window_list()
        if not sum(pixels.counts):
            return 0.0
        weights = [1.0 / (n * len(self.cameras)) if n else 0.0 for n in pixels.counts]
        edges = [edge_samples(n * edge) if n else 0 for n in pixels.counts]
        self.renderer.count(sum(1 for n in pixels.counts if n))  # a differentiable render per camera, as with films
        return window_loss_dr(self.renderer, pixels, target, weights, self.settings, integ, spp, seed, edges)

    def _ad_targets(self) -> list:
        """The targets inside the AD boxes as ``mi.TensorXf`` (H, W, 3), made once."""
        import mitsuba as mi

        if self.ad_boxes is None:
            return self._targets_tensors()
        if self._ad_targets_dr is None:
            self._ad_targets_dr = [None if t is None else mi.TensorXf(np.ascontiguousarray(self._in_ad_box(c, t)))
                                   for c, t in enumerate(self.targets)]  # fmt: skip
        return self._ad_targets_dr

    def _in_ad_box(self, c: int, a: np.ndarray) -> np.ndarray:
        """The part of camera ``c``'s array ``a`` (H, W, ...) inside its AD box."""
        box = None if self.ad_boxes is None else self.ad_boxes[c]
        if box is None:
            return a
        x, y, w, h = box
        return a[y : y + h, x : x + w]

    def _score_dr(self, spp: int, seed: int, masks: dict, signs: dict | None = None):
        """The differentiable mean score over cameras of the scene as posed (Dr.Jit Float),
        rendered in the AD boxes (each pixel weighted as in the whole window's mean)."""
        targets = self._ad_targets()
        total = 0.0
        for c in self.cameras:
            img = self.ad_renderer.image_dr(c, spp=spp, seed=seed)
            mask, count = masks.get(c), None
            if mask is not None:
                mask, count = self._in_ad_box(c, mask), int(np.count_nonzero(mask))
            total = total + score_view_dr(img, targets[c], mask, self.settings, (signs or {}).get(c), count)
        return total / len(self.cameras)

    def gradient_vertices(self, q: np.ndarray, seed: int = 0, spp: int | None = None) -> tuple[float, np.ndarray]:
        """Dr.Jit derivative of the score w.r.t. the posed mesh vertices.

        Returns
        -------
        value : float
            The differentiable render's score.
        grad : ndarray, shape (n_vertices, 3)
            d score / d vertex position, lab frame (per metre); not quantised. Hidden
            segments' vertices (collapsed onto their origins) get whatever their zero-area
            triangles receive, normally 0.
        """
        import drjit as dr
        import mitsuba as mi

        sc = self.scene
        sc.set_pose(q, self.segments)
        masks = {c: self._mask(c) for c in self.cameras}
        wd = mi.Float(sc.world_vertices(q, self.segments).astype(np.float32).ravel())
        dr.enable_grad(wd)
        sc.params[sc.vertex_key] = wd
        sc.params.update()
        sc.pose = None  # the mesh now holds AD vertices: the restore below must re-pose
        total = self._score_dr(int(spp or self.spp), seed, masks)
        dr.backward(total)
        grad = np.array(dr.grad(wd), dtype=float).reshape(-1, 3)
        self.evaluations += 1
        sc.set_pose(q, self.segments)  # leave the scene in a plain (non-AD) state
        return float(np.array(total).ravel()[0]), grad


#: Relative resolution of AD gradients (see :func:`quantise_gradient`).
GRADIENT_QUANTUM_BITS = 7


def quantise_gradient(g: np.ndarray, bits: int = GRADIENT_QUANTUM_BITS) -> np.ndarray:
    """Round a gradient to multiples of ``2**(e - bits)``, ``2**e <= max |g| < 2**(e+1)``.

    Dr.Jit's backward pass sums the contributions of many rays with atomic additions from
    several threads, so the same render gives gradients that differ from run to run, and a
    search that takes them as directions would not be reproducible (nor would ``--resume``
    reproduce an uninterrupted run). Rounded to a power-of-two quantum of 0.4-0.8 % of the
    largest component (7 bits), two runs give the same directions unless a component lies
    within the jitter of a rounding boundary. The jitter is of the order of 1e-7 of the
    largest component; with a finer quantum (10 bits) components rounded either way often
    enough for two runs of the half-twist to part, with 7 bits rarely enough that they do
    not (measured: docs/history/). A direction needs no more precision: the noise of the
    gradient itself moves it by several percent.
    """
    g = np.asarray(g, float)
    top = np.max(np.abs(g), initial=0.0)
    if not (top > 0 and np.isfinite(top)):
        return g
    quantum = 2.0 ** (np.floor(np.log2(top)) - bits)
    return np.round(g / quantum) * quantum
