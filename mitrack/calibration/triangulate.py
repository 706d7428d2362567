"""Linear triangulation of points seen by two or more calibrated cameras.

World frame in metres, Z up; pixels in the OpenCV convention (origin at the top-left pixel
centre, v down). Cameras are :class:`mitrack.calibration.camera.Camera` objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .camera import Camera


@dataclass(frozen=True)
class Triangulation:
    """Triangulated points.

    Attributes
    ----------
    points : ndarray, shape (N, 3)
        World coordinates (metres); NaN where a point could not be triangulated.
    residual_px : ndarray, shape (N,)
        RMS over the views of the Euclidean reprojection error (pixels).
    n_views : ndarray of int, shape (N,)
        Number of views that saw each point.
    reasons : tuple of str, length N
        Why a point failed ('' where it did not).
    """

    points: np.ndarray
    residual_px: np.ndarray
    n_views: np.ndarray
    reasons: tuple


def triangulate(cameras: list[Camera], image) -> Triangulation:
    """Linear (DLT) triangulation of points seen in two or more views.

    Image points are undistorted to normalised coordinates (``cv2.undistortPoints``), each
    view contributes two rows ``x P3 - P1``, ``y P3 - P2`` of ``[R | t]`` applied to a
    normalised world frame (centroid of the camera centres, unit mean distance); rows are
    scaled to unit norm and the homogeneous solution is the last right singular vector.

    Parameters
    ----------
    cameras : list of Camera, length V
    image : array_like, shape (V, N, 2)
        Pixels of N points in each view; NaN where a view did not see a point.

    Returns
    -------
    Triangulation
    """
    uv = np.asarray(image, dtype=np.float64)
    V = len(cameras)
    if uv.ndim != 3 or uv.shape[0] != V or uv.shape[2] != 2:
        raise ValueError(f"calibration.triangulate(): expected image ({V}, N, 2), got {uv.shape}")
    N = uv.shape[1]
    seen = np.isfinite(uv).all(axis=2)  # (V, N)
    centres = np.array([c.center for c in cameras])
    c0 = centres.mean(axis=0)
    s = max(np.linalg.norm(centres - c0, axis=1).mean(), 1e-9)
    T = np.eye(4)
    T[:3, :3] *= s
    T[:3, 3] = c0  # normalised -> world
    A = np.zeros((N, 2 * V, 4))
    for i, cam in enumerate(cameras):
        if not seen[i].any():
            continue
        pts = uv[i, seen[i]].reshape(-1, 1, 2)
        xn = cv2.undistortPoints(pts, np.asarray(cam.matrix, float), np.asarray(cam.distortions, float)).reshape(-1, 2)
        Rt = np.hstack([cam.R, np.asarray(cam.translation, float).reshape(3, 1)]) @ T
        A[seen[i], 2 * i] = xn[:, :1] * Rt[2] - Rt[0]
        A[seen[i], 2 * i + 1] = xn[:, 1:2] * Rt[2] - Rt[1]
    norms = np.linalg.norm(A, axis=2, keepdims=True)
    A = np.divide(A, norms, out=np.zeros_like(A), where=norms > 0)
    Xh = np.linalg.svd(A)[2][:, -1, :] @ T.T  # (N, 4) world homogeneous
    n_views = seen.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        X = Xh[:, :3] / Xh[:, 3:4]
    reasons = [""] * N
    sq = np.zeros(N)
    for i, cam in enumerate(cameras):
        ok = seen[i] & np.isfinite(X).all(axis=1)
        if ok.any():
            sq[ok] += ((cam.project(X[ok]) - uv[i, ok]) ** 2).sum(axis=1)
            behind = np.flatnonzero(ok)[cam.depth(X[ok]) <= 0]
            for j in behind:
                reasons[j] = reasons[j] or f"behind camera {cam.name!r}"
    for j in range(N):
        if n_views[j] < 2:
            reasons[j] = f"seen in {int(n_views[j])} view(s); needs 2"
        elif not np.isfinite(X[j]).all() or abs(Xh[j, 3]) < 1e-12 * np.abs(Xh[j]).max():
            reasons[j] = "rays are parallel (point at infinity)"
    bad = np.array([bool(r) for r in reasons])
    X[bad] = np.nan
    residual = np.where(bad, np.nan, np.sqrt(sq / np.maximum(n_views, 1)))
    return Triangulation(X, residual, n_views, tuple(reasons))


def triangulate_named(views) -> tuple[list, Triangulation]:
    """Triangulate named points, frame by frame, from per-camera observation lists.

    Parameters
    ----------
    views : list of (Camera, list of (int, str, (float, float)))
        Per camera: ``(frame, point name, (u, v) pixels)`` observations
        (:func:`mitrack.calibration.points.read_points_csv` with ``frames=True``).

    Returns
    -------
    keys : list of (int, str)
        ``(frame, name)`` of each triangulated point: by frame, then by first appearance.
    Triangulation
        One point per key (NaN where fewer than two views saw it, with the reason).
    """
    first: dict = {}
    for _, obs in views:
        for frame, name, _ in obs:
            first.setdefault((frame, name), len(first))
    keys = sorted(first, key=lambda k: (k[0], first[k]))
    column = {k: j for j, k in enumerate(keys)}
    uv = np.full((len(views), len(keys), 2), np.nan)
    for i, (_, obs) in enumerate(views):
        for frame, name, xy in obs:
            uv[i, column[(frame, name)]] = xy
    return keys, triangulate([cam for cam, _ in views], uv)
