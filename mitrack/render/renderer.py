"""Model images, masks and target-through-mask images.

All images are numpy arrays of shape (H, W, 3), float32, *linear* RGB in image units: the
rendered radiance times the camera's exposure gain and white balance. Row 0 is the top of
the image, pixel (u, v) = (column, row) as in OpenCV. Masks are (H, W) bool; label maps are
(H, W) int32 holding the index of the ellipsoid (or loft) seen at the pixel centre, -1 for
the background.

``mi.render`` only records work; the numpy conversion forces it, so timings around these
functions are honest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import Scene


@dataclass
class Views:
    """Renders of one pose in every camera.

    Attributes
    ----------
    images : list of ndarray, each (H, W, 3) float32
    labels : list of ndarray, each (H, W) int32
    """

    images: list
    labels: list

    @property
    def masks(self) -> list:
        return [lab >= 0 for lab in self.labels]


class Renderer:
    """Renders a :class:`~mitrack.render.scene.Scene` from its cameras.

    Parameters
    ----------
    scene : Scene
    """

    #: Colour renders (one camera each) made by all renderers of this process.
    total_renders = 0

    def __init__(self, scene: Scene, crops=None):
        self.scene = scene
        self._rays: dict = {}
        self.crops = None
        self.renders = 0  # colour renders (one camera each) made by this renderer
        self._base_sampler = None
        self._gains: dict = {}
        if crops is not None:
            self.set_crops(crops)

    # ------------------------------------------------------------------ crops
    def set_crops(self, crops) -> None:
        """Render only windows of the images: ``crops[c] = (x, y, width, height)`` in pixels
        of the render resolution, or None for the whole image of camera ``c``.

        Images, masks and label maps then have the window's size. A new window costs one
        sensor set-up (a fraction of a second) and a new window *size* compiles kernels (see
        :meth:`sensor`); rendering cost falls with the pixel count.
        """
        self.crops = None if crops is None else [None if c is None else tuple(int(v) for v in c) for c in crops]
        self._rays = {}

    def count(self, n: int = 1) -> None:
        """Count ``n`` colour renders (one camera each) made for this renderer elsewhere
        (the filmless gradients of :mod:`mitrack.score.windowgrad`)."""
        self.renders += int(n)
        Renderer.total_renders += int(n)

    def within(self, boxes) -> "Renderer":
        """A renderer of parts of this one's images: ``boxes[c] = (x, y, width, height)`` in
        this renderer's pixels of camera ``c``, or None for all of them."""
        crops = []
        for c, box in enumerate(boxes):
            x0, y0 = self.offset(c)
            crops.append(self.crops[c] if box is None else
                         (x0 + int(box[0]), y0 + int(box[1]), int(box[2]), int(box[3])))  # fmt: skip
        return Renderer(self.scene, crops=crops)

    def offset(self, cam: int) -> tuple[int, int]:
        """Pixel ``(x, y)`` of the whole image at which this renderer's images of ``cam`` start."""
        crop = None if self.crops is None else self.crops[cam]
        return (0, 0) if crop is None else (int(crop[0]), int(crop[1]))

    def size(self, cam: int) -> tuple[int, int]:
        """(width, height) of the images this renderer makes for camera ``cam``."""
        if self.crops is not None and self.crops[cam] is not None:
            return self.crops[cam][2], self.crops[cam][3]
        return self.scene.cameras[cam].size

    def sensor(self, cam: int):
        """The Mitsuba sensor of camera ``cam`` (with its crop window, if any).

        One sensor per camera and window size is kept by the scene and moved to the window
        through its (opaque) parameters: moving a window compiles nothing, and windows of
        the same size in any camera share their kernels.
        """
        import mitsuba as mi

        crop = None if self.crops is None else self.crops[cam]
        if crop is None:
            return self.scene.sensors[cam]
        cam_ = self.scene.cameras[cam]
        key = (cam, crop[2], crop[3])
        cache = self.scene.crop_sensors
        if key not in cache:
            sensor = mi.load_dict(cam_.mitsuba_sensor(spp=self.scene.spec.render.spp, crop=crop))
            params = mi.traverse(sensor)
            params.update(dict(_opaque_keys(params)))  # makes the window's parameters opaque
            cache[key] = [sensor, params, crop]
        sensor, params, at = cache[key]
        if at != crop:
            window = cam_.crop_parameters(crop)
            for k in ("principal_point_offset_x", "principal_point_offset_y"):
                params[k] = window[k]
            params.update()
            cache[key][2] = crop
        return sensor

    # ------------------------------------------------------------------ colour
    def image(self, cam: int, spp: int | None = None, seed: int | None = None,
              integrator: str | None = None) -> np.ndarray:  # fmt: skip
        """Linear RGB model image of camera ``cam`` (H, W, 3) float32."""
        img = self.image_tensor(cam, spp, seed, integrator)
        return np.array(img, dtype=np.float32)

    def image_tensor(self, cam: int, spp: int | None = None, seed: int | None = None,
                     integrator: str | None = None):  # fmt: skip
        """As :meth:`image`, but the lazy ``mi.TensorXf`` (H, W, 3), gains applied: a
        caller that reduces it in Dr.Jit (:meth:`mitrack.score.objective.Objective.value`)
        renders several cameras in one evaluation and copies no colour image to numpy."""
        import mitsuba as mi

        s = self.scene
        spp = int(spp or s.spec.render.spp)
        seed = int(s.spec.render.seed if seed is None else seed)
        img = mi.render(s.mi_scene, sensor=self.sensor(cam), spp=spp, seed=seed,
                        integrator=s.integrator(integrator))  # fmt: skip
        self.renders += 1
        Renderer.total_renders += 1
        return img * self._gain(cam)

    def _gain(self, cam: int):
        """Camera ``cam``'s exposure gain and white balance, ``mi.TensorXf`` (1, 1, 3), made once."""
        import mitsuba as mi

        if cam not in self._gains:
            self._gains[cam] = mi.TensorXf(np.broadcast_to(np.asarray(self.scene.gains[cam], np.float32), 3)
                                           .reshape(1, 1, 3).copy())  # fmt: skip
        return self._gains[cam]

    def image_dr(self, cam: int, spp: int, seed: int, integrator: str | None = None):
        """Differentiable render (``mi.TensorXf`` (H, W, 3)) with gains applied.

        The scene must have been posed with :meth:`Scene.set_pose_dr` so that gradients
        reach the pose. Uses the scene's AD integrator unless ``integrator`` is given.
        """
        import mitsuba as mi

        s = self.scene
        img = mi.render(s.mi_scene, params=s.params, sensor=self.sensor(cam), spp=int(spp),
                        seed=int(seed), seed_grad=int(seed) + 7919,
                        integrator=s.integrator(integrator or s.spec.render.ad_integrator))  # fmt: skip
        self.renders += 1
        Renderer.total_renders += 1
        return img * self._gain(cam)

    # ------------------------------------------------------------------ pixel lists
    def pixel_list(self, cams, xs, ys) -> "PixelList":
        """Listed pixels of several cameras, to render in one kernel (:meth:`list_samples`).

        Parameters
        ----------
        cams : sequence of int
            Cameras, in list order.
        xs, ys : sequence of ndarray of int
            Per camera, the pixel columns and rows in this renderer's images of it (crop
            coordinates); empty arrays are allowed.
        """
        import mitsuba as mi

        cams = tuple(int(c) for c in cams)
        if not (len(cams) == len(xs) == len(ys)):
            raise ValueError(f"Renderer.pixel_list(): {len(cams)} cameras, {len(xs)} column and {len(ys)} row lists")
        cols, rows, counts = [], [], []
        for c, x, y in zip(cams, xs, ys):
            x, y = np.asarray(x, np.int64).ravel(), np.asarray(y, np.int64).ravel()
            if x.shape != y.shape:
                raise ValueError(f"Renderer.pixel_list(): camera {c} has {x.size} columns and {y.size} rows")
            x0, y0 = self.offset(c)
            cols.append(x + x0)
            rows.append(y + y0)
            counts.append(int(x.size))
        which = np.repeat(np.arange(len(cams), dtype=np.uint32), counts)
        return PixelList(cams, tuple(counts), mi.UInt32(np.concatenate(cols).astype(np.uint32)),
                         mi.UInt32(np.concatenate(rows).astype(np.uint32)), mi.UInt32(which))  # fmt: skip

    def list_samples(self, pixels: "PixelList", spp: int, seed: int, integrator: str | None = None):
        """Radiance samples of a :class:`PixelList` (lazy ``mi.Color3f``): the estimator
        of :meth:`image` (box filter: ``spp`` uniform positions in each pixel, each
        camera's rays, the integrator's ``sample``), without films, every camera traced in
        one call (tracing the integrator once per camera costs a few milliseconds each).

        Returns
        -------
        mi.Color3f, shape (n * spp,)
            Gains applied, pixel-major: samples ``k * spp ... k * spp + spp - 1`` belong to
            listed pixel ``k`` (:func:`pixel_means`). Counts one render per camera.
        """
        import mitsuba as mi

        s = self.scene
        sampler, ray, weight = self.list_rays(pixels, spp, seed)
        L, _, _ = s.integrator(integrator).sample(s.mi_scene, sampler, ray, None, mi.Bool(True))
        self.count(sum(1 for n in pixels.counts if n))
        return L * weight

    def list_rays(self, pixels: "PixelList", spp: int, seed: int):
        """Camera rays through a :class:`PixelList`'s pixels, ``spp`` uniform positions in
        each (box filter), pixel-major as in :meth:`list_samples`; ``(sampler, ray,
        weight)``, ``weight`` with each camera's gain, the sampler seeded for the integrator
        to go on with.

        The whole images' sensors are used, with the images' sizes as data: one kernel
        serves every window (a crop's sensor, or its size as a constant, compiled the
        kernel again for each new window, a fraction of a second per camera).
        """
        import drjit as dr
        import mitsuba as mi

        n = dr.width(pixels.xs)
        spp = int(spp)
        sampler = self.sampler(seed, n * spp, spp)
        k = dr.arange(mi.UInt32, n * spp) // dr.opaque(mi.UInt32, spp)
        pix = mi.Point2f(mi.Float(dr.gather(mi.UInt32, pixels.xs, k)), mi.Float(dr.gather(mi.UInt32, pixels.ys, k)))
        pix = pix + sampler.next_2d()
        which = dr.gather(mi.UInt32, pixels.camera, k) if len(pixels.cameras) > 1 else None
        ray = weight = None
        for j, c in enumerate(pixels.cameras):
            sensor = self.scene.sensors[c]
            W, H = self.scene.cameras[c].size
            pos = pix * mi.Point2f(dr.opaque(mi.Float, 1.0 / W), dr.opaque(mi.Float, 1.0 / H))
            r, w = sensor.sample_ray(sensor.shutter_open(), 0.0, pos, mi.Point2f(0.5))
            w = w * self.gain_dr(c)
            if ray is None:
                ray, weight = r, w
            else:
                ray, weight = dr.select(which == j, r, ray), dr.select(which == j, w, weight)
        return sampler, ray, weight

    def pixel_samples(self, cam: int, xs, ys, spp: int, seed: int, integrator: str | None = None):
        """:meth:`list_samples` of camera ``cam``'s pixels ``xs``, ``ys`` (ndarray or
        ``mi.UInt32`` of columns and rows in this renderer's images), shape (n * spp,)."""
        return self.list_samples(self.pixel_list([cam], [np.asarray(xs)], [np.asarray(ys)]), spp, seed, integrator)

    def gain_dr(self, cam: int):
        """Camera ``cam``'s exposure gain and white balance as an opaque ``mi.Color3f``."""
        import drjit as dr
        import mitsuba as mi

        gain = np.broadcast_to(np.asarray(self.scene.gains[cam], float), 3).tolist()
        return mi.Color3f(*(dr.opaque(mi.Float, g) for g in gain))

    def sampler(self, seed: int, n: int, spp: int):
        """An ``independent`` sampler seeded with ``seed`` for ``n`` samples, ``spp`` per pixel."""
        import mitsuba as mi

        if self._base_sampler is None:
            self._base_sampler = mi.load_dict({"type": "independent"})
        s = self._base_sampler.clone()
        s.set_sample_count(int(spp))
        s.set_samples_per_wavefront(int(spp))
        s.seed(int(seed), int(n))
        return s

    # ------------------------------------------------------------------ masks
    def _pixel_rays(self, cam: int):
        import drjit as dr
        import mitsuba as mi

        if cam not in self._rays:
            # as in pixel_samples: the whole image's sensor, sizes and offsets as data
            w, h = self.size(cam)
            W, H = self.scene.cameras[cam].size
            x0, y0 = self.offset(cam)
            idx = dr.arange(mi.UInt32, w * h)
            row = idx // dr.opaque(mi.UInt32, w)
            x = mi.Float(idx - row * dr.opaque(mi.UInt32, w) + dr.opaque(mi.UInt32, x0)) + 0.5
            y = mi.Float(row + dr.opaque(mi.UInt32, y0)) + 0.5
            pos = mi.Point2f(x * dr.opaque(mi.Float, 1.0 / W), y * dr.opaque(mi.Float, 1.0 / H))
            ray, _ = self.scene.sensors[cam].sample_ray(0.0, 0.5, pos, mi.Point2f(0.5, 0.5))
            dr.eval(ray)
            self._rays[cam] = ray
        return self._rays[cam]

    def labels(self, cam: int) -> np.ndarray:
        """Index of the body part at each pixel centre of camera ``cam``, -1 elsewhere.

        A ray is cast through every pixel centre; exact and cheap (no shading).
        """
        import drjit as dr
        import mitsuba as mi

        s = self.scene
        w, h = self.size(cam)
        if s.mesh is None:
            return np.full((h, w), -1, np.int32)
        si = s.mi_scene.ray_intersect(self._pixel_rays(cam))
        hit = si.is_valid() & (si.shape == mi.ShapePtr(s.body_shape))
        prim = dr.select(hit, mi.Int32(si.prim_index), -1)
        prim = np.array(prim, dtype=np.int64).reshape(h, w)
        out = np.full((h, w), -1, np.int32)
        ok = prim >= 0
        out[ok] = s.mesh.face_part[prim[ok]]
        return out

    def mask(self, cam: int) -> np.ndarray:
        """Pixels the body covers in camera ``cam``, (H, W) bool."""
        return self.labels(cam) >= 0

    # ------------------------------------------------------------------ sets
    def views(self, spp: int | None = None, seed: int | None = None,
              cameras=None, integrator: str | None = None) -> Views:  # fmt: skip
        """Model image and label map of every camera (or of ``cameras``)."""
        cams = range(len(self.scene.cameras)) if cameras is None else cameras
        return Views(
            [self.image(c, spp, seed, integrator) for c in cams],
            [self.labels(c) for c in cams],
        )


@dataclass(frozen=True)
class PixelList:
    """Pixels of several cameras' images, listed for one kernel (:meth:`Renderer.pixel_list`).

    Attributes
    ----------
    cameras : tuple of int
        The cameras, in list order.
    counts : tuple of int
        Pixels of each camera; camera ``cameras[j]``'s come after those of ``cameras[:j]``.
    xs, ys : mi.UInt32, shape (n,)
        Columns and rows in the camera's *whole* image (crop offsets added).
    camera : mi.UInt32, shape (n,)
        Position in ``cameras`` of each pixel's camera.
    """

    cameras: tuple
    counts: tuple
    xs: object
    ys: object
    camera: object

    def slices(self) -> list:
        """Per camera, the ``slice`` of the list holding its pixels."""
        ends = np.cumsum(self.counts)
        return [slice(int(e - n), int(e)) for e, n in zip(ends, self.counts)]


def pixel_means(samples, spp: int):
    """Per-pixel means (``mi.Color3f``, shape (n,)) of :meth:`Renderer.list_samples`;
    evaluate the samples first (one kernel), or each channel renders them again."""
    import drjit as dr
    import mitsuba as mi

    return mi.Color3f(*[dr.block_reduce(dr.ReduceOp.Add, samples[i], int(spp)) / int(spp) for i in range(3)])


def _opaque_keys(params):
    """The window's parameters of a sensor, re-set to their values (marks them changed)."""
    for k in ("x_fov", "principal_point_offset_x", "principal_point_offset_y"):
        yield k, params[k]


def through_mask(target: np.ndarray, mask: np.ndarray, background=0.0) -> np.ndarray:
    """The target image where the model covers it, ``background`` elsewhere (H, W, 3)."""
    out = np.empty_like(np.asarray(target, np.float32))
    out[...] = background
    out[mask] = target[mask]
    return out
