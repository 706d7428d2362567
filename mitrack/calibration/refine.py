"""The paper's restricted camera model and the full one, fitted to control points.

The *restricted* model has 7 parameters: camera centre (3, metres, world frame), a small
rotation ``delta`` (3, Rodrigues, radians) applied before the back-computed orientation
``R0``, and one focal length (pixels); square pixels, principal point at the image centre,
no distortion. It is fitted by constrained simulated annealing
(``scipy.optimize.dual_annealing``) within bounds around the DLT back-computation, then
polished by ``least_squares`` (Yeadon, Trewartha & Knight 2004). The *full* model adds the
principal point and radial distortion ``k1, k2`` (11 parameters), refined without bounds.
Pixels follow the OpenCV convention (origin at the top-left pixel centre, v down).
"""

from __future__ import annotations

import cv2
import numpy as np

from .camera import Camera, check_point_pairs

#: Default half-widths of the annealing bounds around the DLT back-computation: centre as a
#: fraction of the camera-to-control distance, orientation in radians, focal length as a
#: fraction of the back-computed focal length.
DEFAULT_BOUNDS = {"centre": 0.1, "orientation": np.radians(5.0), "focal": 0.1}


def _project_model(x, world, R0, size, full):
    """Pixels (N, 2) of the restricted (7) or full (11) parameter vector ``x``."""
    C, delta, f = x[0:3], x[3:6], x[6]
    R = cv2.Rodrigues(np.asarray(delta, float))[0] @ R0
    if full:
        cx, cy, k1, k2 = x[7:11]
    else:
        cx, cy, k1, k2 = (size[0] - 1) / 2, (size[1] - 1) / 2, 0.0, 0.0
    Xc = (world - C) @ R.T
    xy = Xc[:, :2] / Xc[:, 2:3]
    r2 = (xy**2).sum(axis=1, keepdims=True)
    xy = xy * (1 + k1 * r2 + k2 * r2 * r2)
    return f * xy + [cx, cy]


def _residuals(x, world, image, R0, size, full):
    return (_project_model(x, world, R0, size, full) - image).ravel()


def _to_camera(x, R0, size, name, full) -> Camera:
    R = cv2.Rodrigues(np.asarray(x[3:6], float))[0] @ R0
    cx, cy = (x[7], x[8]) if full else ((size[0] - 1) / 2, (size[1] - 1) / 2)
    K = np.array([[x[6], 0, cx], [0, x[6], cy], [0, 0, 1.0]])
    dist = np.array([x[9], x[10], 0, 0]) if full else np.zeros(4)
    return Camera(
        name, (int(size[0]), int(size[1])), K, dist, cv2.Rodrigues(R)[0].ravel(), -R @ np.asarray(x[:3], float)
    )


def fit_restricted(world, image, size, start: Camera, *, bounds=None, anneal_maxiter=300, seed=0, name=None):
    """Fit the 7 restricted parameters by simulated annealing and a local polish.

    Parameters
    ----------
    world : array_like, shape (N, 3)
        Control points, world metres.
    image : array_like, shape (N, 2)
        Their pixels.
    size : (int, int)
        Image width and height; the principal point is fixed at ``((w-1)/2, (h-1)/2)``.
    start : Camera
        Back-computed camera; its centre, R and ``(fx + fy) / 2`` centre the bounds.
    bounds : dict, optional
        Half-widths as in :data:`DEFAULT_BOUNDS` (keys ``centre``, ``orientation``, ``focal``).
    anneal_maxiter : int
        ``dual_annealing`` iterations; 0 skips the annealing (polish only).
    seed : int
        Seed of the annealing.

    Returns
    -------
    camera : Camera
        Square pixels, principal point at the image centre, no distortion.
    at_bounds : tuple of str
        Names of the parameters within 1e-6 of a bound after the polish.
    """
    from scipy.optimize import dual_annealing, least_squares

    X, x = check_point_pairs("fit_restricted", world, image)
    b = {**DEFAULT_BOUNDS, **(bounds or {})}
    R0, C0 = start.R, start.center
    f0 = 0.5 * (start.fx + start.fy)
    dist = float(np.linalg.norm(X.mean(axis=0) - C0))
    half = np.r_[[b["centre"] * dist] * 3, [b["orientation"]] * 3, b["focal"] * f0]
    x0 = np.r_[C0, 0.0, 0.0, 0.0, f0]
    lo, hi = x0 - half, x0 + half
    args = (X, x, R0, size, False)
    # ---- global stage: constrained simulated annealing on the sum of squares (px^2)
    if anneal_maxiter > 0:

        def cost(p):
            r = _residuals(p, *args)
            return float(r @ r)

        res = dual_annealing(
            cost, list(zip(lo, hi, strict=True)), maxiter=int(anneal_maxiter), rng=np.random.default_rng(seed), x0=x0
        )
        x0 = np.clip(res.x, lo, hi)
    # ---- local polish: Gauss-Newton within the same bounds
    ls = least_squares(
        _residuals, x0, bounds=(lo, hi), args=args, x_scale="jac", ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=2000
    )
    labels = ("centre x", "centre y", "centre z", "rotation x", "rotation y", "rotation z", "focal length")
    near = (ls.x - lo < 1e-6 * half) | (hi - ls.x < 1e-6 * half)
    cam = _to_camera(ls.x, R0, size, name or start.name, False)
    return cam, tuple(label for label, hit in zip(labels, near, strict=True) if hit)


def fit_full(world, image, size, start: Camera, name=None) -> Camera:
    """Refine ``start`` with principal point and radial distortion k1, k2 free.

    Square pixels are kept (Mitsuba needs fx == fy). Unbounded ``least_squares`` from
    ``start``; shapes as in :func:`fit_restricted`.
    """
    from scipy.optimize import least_squares

    X, x = check_point_pairs("fit_full", world, image)
    K = np.asarray(start.matrix, float)
    d = np.asarray(start.distortions, float)
    x0 = np.r_[start.center, 0.0, 0.0, 0.0, 0.5 * (K[0, 0] + K[1, 1]), K[0, 2], K[1, 2], d[0], d[1]]
    ls = least_squares(
        _residuals,
        x0,
        args=(X, x, start.R, size, True),
        x_scale="jac",
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
        max_nfev=4000,
    )
    return _to_camera(ls.x, start.R, size, name or start.name, True)
