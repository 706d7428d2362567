"""Part-label maps of the ellipsoid model by projecting outlines, without ray tracing.

The outline of an ellipsoid seen by a pinhole camera is an exact conic: with the ellipsoid
``X = c + A u`` (``|u| = 1``, ``A = R diag(semi_axes)``), its dual quadric is
``Q* = [[A A^T - c c^T, -c], [-c^T, -1]]`` and the image of that is the dual conic
``C* = P Q* P^T`` (Hartley & Zisserman 2003, sec. 8.3). Normalised so that
``C*[2, 2] = -1``, ``C* = [[S - x0 x0^T, -x0], [-x0^T, -1]]``: the outline is the ellipse
centred on ``x0`` whose "covariance" ``S`` gives its axes.

:class:`EllipsoidRaster` fills those ellipses far to near (painter's order by the depth of
each ellipsoid's centre) with OpenCV. At the coarse tracking scale that costs a small
fraction of a mesh update and a ray per pixel (the Mitsuba accel rebuild alone costs
several times more per pose), which is what makes wide grid scans of the
part-colour silhouettes affordable. It is an approximation where ellipsoids interpenetrate
(joints), exact elsewhere up to the 1/16-px vertex rounding of OpenCV; a test compares it
with the ray-traced labels of :class:`mitrack.render.renderer.Renderer`.
"""

from __future__ import annotations

import numpy as np


class EllipsoidRaster:
    """Projects the body's ellipsoids into cameras.

    Parameters
    ----------
    scene : mitrack.render.scene.Scene
        Its body (ellipsoids only; see :meth:`supports`), kinematics and cameras.
    crops : list of (x, y, width, height), optional
        Image windows per camera (as in :class:`mitrack.render.renderer.Renderer`).
    """

    def __init__(self, scene, crops=None):
        body = scene.body
        if not self.supports(body):
            raise ValueError(f"EllipsoidRaster(): body {body.name!r} has lofted parts; use ray-traced labels")
        self.scene = scene
        self.kin = scene.kin
        self.semi_axes = np.array([e.semi_axes for e in body.ellipsoids], float)
        self.segment = np.array([e.segment for e in body.ellipsoids], int)
        self.P = [cam.projection_matrix for cam in scene.cameras]
        self.crops = [None] * len(scene.cameras) if crops is None else list(crops)
        self._last = None

    def _transforms(self, q):
        """World axes and centres of the ellipsoids, cached for the last pose (all cameras)."""
        q = np.asarray(q, float)
        if self._last is None or not np.array_equal(self._last[0], q):
            self._last = (q.copy(), *self.kin.ellipsoid_transforms(q))
        return self._last[1], self._last[2]

    @staticmethod
    def supports(body) -> bool:
        """True for a body made of ellipsoids only (its mesh parts are its ellipsoids)."""
        return not getattr(body, "lofts", None) and len(body.ellipsoids) > 0

    def size(self, cam: int) -> tuple[int, int]:
        crop = self.crops[cam]
        return (crop[2], crop[3]) if crop is not None else tuple(self.scene.cameras[cam].size)

    def ellipses(self, q: np.ndarray, cam: int):
        """Image outlines of every ellipsoid in camera ``cam`` at pose ``q``.

        Returns
        -------
        centre : ndarray, shape (E, 2)
            Pixels (origin at the top-left pixel centre), in the crop.
        axes : ndarray, shape (E, 2)
            Semi-axes in pixels.
        angle : ndarray, shape (E,)
            Rotation of the first axis from the image x axis, degrees.
        depth : ndarray, shape (E,)
            Camera depth of each ellipsoid's centre (m); ``nan`` where the camera is
            inside or behind an ellipsoid (no ellipse).
        """
        Rs, cs = self._transforms(q)
        A = Rs * self.semi_axes[:, None, :]
        E = len(cs)
        Qd = np.zeros((E, 4, 4))
        Qd[:, :3, :3] = A @ A.transpose(0, 2, 1) - cs[:, :, None] * cs[:, None, :]
        Qd[:, :3, 3] = Qd[:, 3, :3] = -cs
        Qd[:, 3, 3] = -1.0
        P = self.P[cam]
        Cd = P @ Qd @ P.T  # (E, 3, 3)
        w = -Cd[:, 2, 2]
        ok = w > 0
        Cn = Cd / np.where(ok, w, 1.0)[:, None, None]
        x0 = -Cn[:, :2, 2]
        S = Cn[:, :2, :2] + x0[:, :, None] * x0[:, None, :]
        evals, evecs = np.linalg.eigh(S)
        ok &= evals.min(1) > 0
        axes = np.sqrt(np.clip(evals, 0, None))
        angle = np.degrees(np.arctan2(evecs[:, 1, 0], evecs[:, 0, 0]))
        crop = self.crops[cam]
        if crop is not None:
            x0 = x0 - np.array([crop[0], crop[1]], float)
        depth = (cs @ P[:, :3].T + P[:, 3])[:, 2]
        return x0, axes, angle, np.where(ok, depth, np.nan)

    def labels(self, q: np.ndarray, cam: int, segments=None) -> np.ndarray:
        """Ellipsoid index at each pixel (H, W) int32, -1 elsewhere; only ``segments`` drawn."""
        import cv2

        w, h = self.size(cam)
        img = np.zeros((h, w), np.uint8)
        centre, axes, angle, depth = self.ellipses(q, cam)
        drawn = np.isfinite(depth)
        if segments is not None:
            drawn &= np.isin(self.segment, np.asarray(list(segments), int))
        shift = 4
        f = float(1 << shift)
        # OpenCV's fixed-point arguments for all ellipses at once (np.rint rounds half to
        # even, as round() did per ellipse: the same maps, a third of the time)
        a, cx, cy = axes[:, 0], centre[:, 0], centre[:, 1]
        inside = (-a - 2 < cx) & (cx < w + a + 2) & (-a - 2 < cy) & (cy < h + a + 2)
        c_fix = np.rint(np.nan_to_num(centre) * f).astype(np.int64).tolist()  # nan: not drawn
        ab_fix = np.rint(np.nan_to_num(np.maximum(axes - AXIS_TRIM, 0.0)) * f).astype(np.int64).tolist()
        angles = angle.tolist()
        for k in np.flatnonzero(drawn)[np.argsort(-depth[drawn])].tolist():  # far to near
            if inside[k]:
                cv2.ellipse(img, tuple(c_fix[k]), tuple(ab_fix[k]), angles[k], 0.0, 360.0, k + 1, -1, cv2.LINE_8, shift)
        return img.astype(np.int32) - 1


#: px taken off each semi-axis: OpenCV's filled ellipse covers every pixel its outline
#: touches, which grew the masks by about half a pixel all round against ray casting
AXIS_TRIM = 0.5
