"""Lens distortion removed once: maps from a calibrated camera to a pinhole camera Mitsuba renders.

Mitsuba's perspective sensor is an ideal pinhole with square pixels and no skew
(:meth:`~mitrack.calibration.camera.Camera.render_problem`), so footage from a real lens is
resampled at import onto such a camera (:class:`Undistorter`): same image size, same pose,
the principal point and one focal length chosen so that **every pixel of the source image
stays in view** (the source image's border, undistorted, just fits inside the new image).
New pixels that no source pixel covers (the corners of a barrel-distorted image) are black.

Conventions: pixel coordinates as everywhere in mitrack (origin at the centre of the top-left
pixel, u right, v down), so the image spans ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.
OpenCV's distortion models: ``k1 k2 p1 p2 [k3 [k4 k5 k6]]`` (``cv2.undistortPoints``,
``cv2.initUndistortRectifyMap``, which use ``fx, fy, cx, cy`` as ``cv2.projectPoints`` does)
and, for a ``fisheye`` camera, ``k1..k4`` (``cv2.fisheye``). A camera without distortion
whose pixels are not square or skewed (DLT coefficients give such cameras) is resampled by
the exact homography ``K_source K_new^-1``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .camera import Camera

#: Points per image side sampled on the source border to find the undistorted extent.
BORDER_SAMPLES = 200


def _distortion(cam: Camera) -> np.ndarray:
    return np.asarray(cam.distortions, np.float64).ravel()


def normalised_points(cam: Camera, uv: np.ndarray) -> np.ndarray:
    """Distorted pixels -> ideal normalised image coordinates ``(x/z, y/z)``, shape (N, 2).

    Parameters
    ----------
    cam : Camera
        The calibrated (distorted) camera.
    uv : array_like, shape (N, 2)
        Pixels of its images.
    """
    pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
    K = np.asarray(cam.matrix, np.float64)
    if not cam.fisheye and not np.any(_distortion(cam)):  # exact, skew included
        xyw = np.c_[pts.reshape(-1, 2), np.ones(len(pts))] @ np.linalg.inv(K).T
        return xyw[:, :2] / xyw[:, 2:]
    if cam.fisheye:
        out = cv2.fisheye.undistortPoints(pts, K, _distortion(cam)[:4])
    else:
        # iterate to convergence: the default 5 iterations leave pixel errors at strong distortion
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4
            out = cv2.undistortPointsIter(pts, K, _distortion(cam), None, None, crit)
        else:  # OpenCV 5 takes the criteria in undistortPoints
            out = cv2.undistortPoints(pts, K, _distortion(cam), criteria=crit)
    return out.reshape(-1, 2)


def _border(size: tuple[int, int]) -> np.ndarray:
    """Points on the outer edge of a ``(W, H)`` image (pixel edges at -0.5 and W - 0.5), (4n, 2)."""
    w, h = size
    s = np.linspace(0.0, 1.0, BORDER_SAMPLES)
    us, vs = -0.5 + s * w, -0.5 + s * h
    return np.concatenate([np.c_[us, np.full_like(us, -0.5)], np.c_[us, np.full_like(us, h - 0.5)],
                           np.c_[np.full_like(vs, -0.5), vs], np.c_[np.full_like(vs, w - 0.5), vs]])  # fmt: skip


def pinhole_camera(cam: Camera) -> Camera:
    """The distortion-free camera that keeps every pixel of ``cam``'s images in view.

    Same name, size and pose; ``K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]`` with square pixels
    and no skew. The source border is undistorted to normalised coordinates
    ``[x0, x1] x [y0, y1]`` (its bounding box); ``f = min(W / (x1 - x0), H / (y1 - y0))``
    is the largest focal length (pixels) that fits that box into the ``W x H`` image, and the
    principal point centres it: ``cx = W / 2 - 0.5 - f (x0 + x1) / 2`` (likewise ``cy``).
    A camera without distortion, square pixels and no skew is returned unchanged.
    """
    K = np.asarray(cam.matrix, np.float64)
    if not cam.fisheye and not np.any(_distortion(cam)) and cam.render_problem() is None:
        return cam
    w, h = cam.size
    xy = normalised_points(cam, _border(cam.size))
    (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    f = min(w / (x1 - x0), h / (y1 - y0))
    K = np.array([[f, 0.0, w / 2 - 0.5 - f * (x0 + x1) / 2], [0.0, f, h / 2 - 0.5 - f * (y0 + y1) / 2],
                  [0.0, 0.0, 1.0]])  # fmt: skip
    return replace(cam, matrix=K, distortions=np.zeros(4), fisheye=False)


@dataclass(frozen=True)
class Undistorter:
    """Resampling of one camera's images onto :func:`pinhole_camera`.

    Attributes
    ----------
    source : Camera
        The calibrated camera of the footage (its lens distortion included).
    camera : Camera
        The pinhole camera the undistorted images belong to (written to the dataset's scene).
    map_x, map_y : ndarray, shape (H, W), float32, or None
        For each pixel of the new image, the source pixel it samples
        (``cv2.initUndistortRectifyMap``); None when the source needs no resampling.
    """

    source: Camera
    camera: Camera
    map_x: np.ndarray | None
    map_y: np.ndarray | None

    @classmethod
    def for_camera(cls, cam: Camera) -> "Undistorter":
        """The maps of ``cam`` (see :func:`pinhole_camera`)."""
        new = pinhole_camera(cam)
        if new is cam:
            return cls(cam, cam, None, None)
        K, Knew = np.asarray(cam.matrix, np.float64), np.asarray(new.matrix, np.float64)
        size = tuple(int(s) for s in cam.size)
        if not cam.fisheye and not np.any(_distortion(cam)):  # a pinhole with other K: a homography
            v, u = np.mgrid[0 : size[1], 0 : size[0]].astype(np.float64)
            src = np.stack([u, v, np.ones_like(u)], axis=-1) @ (K @ np.linalg.inv(Knew)).T
            mx, my = (src[..., i] / src[..., 2] for i in (0, 1))
            return cls(cam, new, mx.astype(np.float32), my.astype(np.float32))
        if cam.fisheye:
            mx, my = cv2.fisheye.initUndistortRectifyMap(K, _distortion(cam)[:4], np.eye(3), Knew, size,
                                                         cv2.CV_32FC1)  # fmt: skip
        else:
            mx, my = cv2.initUndistortRectifyMap(K, _distortion(cam), None, Knew, size, cv2.CV_32FC1)
        return cls(cam, new, mx, my)

    def apply(self, image: np.ndarray) -> np.ndarray:
        """The undistorted image (bilinear; black where no source pixel lies), same shape and dtype.

        Parameters
        ----------
        image : ndarray, shape (H, W, 3)
            An image of the source camera, ``(W, H)`` its size.
        """
        if self.map_x is None:
            return image
        return cv2.remap(image, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                         borderValue=0)  # fmt: skip

    def source_pixels(self, uv: np.ndarray) -> np.ndarray:
        """Where pixels ``uv`` (N, 2) of the new image sample the source image: the maps,
        interpolated bilinearly (as :meth:`apply` samples), shape (N, 2)."""
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        if self.map_x is None:
            return uv.copy()
        grid = uv.astype(np.float32).reshape(-1, 1, 2)
        sx = cv2.remap(self.map_x, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR)
        sy = cv2.remap(self.map_y, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR)
        return np.c_[sx.ravel(), sy.ravel()].astype(np.float64)
