"""Camera calibration from a 3D control object: the DLT and the paper's procedure.

The paper's procedure (Yeadon, Trewartha & Knight 2004), step by step:

1. the 11-parameter DLT (Abdel-Aziz & Karara 1971) from at least 6 non-coplanar control
   points, solved with Hartley normalisation (:func:`estimate_dlt`);
2. centre, orientation and principal distance back-computed from the DLT
   (:func:`decompose_projection`);
3. the 7 *restricted* parameters (centre 3, orientation 3, focal length 1; square pixels,
   principal point at the image centre, no distortion) fitted by constrained simulated
   annealing (``scipy.optimize.dual_annealing``) within bounds around the back-computed
   values, then polished by ``least_squares`` (:mod:`mitrack.calibration.refine`,
   :func:`calibrate_camera` with ``model="restricted"``);
4. optionally the ``full`` model: principal point and radial distortion ``k1, k2`` added.

Triangulation is in :mod:`mitrack.calibration.triangulate` (re-exported here).

Frames and units
----------------
World (lab) frame in metres, Z up. Pixels in the OpenCV convention: origin at the centre of
the top-left pixel, u right, v down. Cameras are :class:`mitrack.calibration.camera.Camera` objects
(``x_cam = R @ x_world + t``). DLT coefficients ``L1..L11`` are the projection matrix
``P = K [R | t]`` in these pixels, scaled so that ``P[2, 3] = 1``.

A degenerate estimate (too few points, coplanar points, a mirrored camera) is returned as a
falsy :class:`FailedEstimation` carrying a ``reason``; wrong argument shapes raise
``ValueError``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from .camera import Camera, check_point_pairs
from .refine import DEFAULT_BOUNDS, fit_full, fit_restricted  # noqa: F401  (DEFAULT_BOUNDS also importable from here)
from .triangulate import Triangulation, triangulate  # noqa: F401  (also importable from here)

#: Smallest ratio of the thinnest to the widest extent of the control points (SVD of the
#: centred coordinates) that is not treated as coplanar.
COPLANAR_TOLERANCE = 1e-3
MODELS = ("dlt", "restricted", "full")


class FailedEstimation:
    """A degenerate estimate: falsy, with the ``reason`` in words."""

    def __init__(self, reason: str):
        self.reason = reason

    def __bool__(self) -> bool:
        return False

    def __repr__(self) -> str:
        return f"FailedEstimation({self.reason!r})"


@dataclass(frozen=True)
class DLTEstimate:
    """An 11-parameter DLT solution.

    Attributes
    ----------
    coefficients : ndarray, shape (11,)
        ``L1..L11`` (pixels per metre etc.; see module docstring).
    P : ndarray, shape (3, 4)
        The same as a projection matrix, ``P[2, 3] = 1``.
    residuals_px : ndarray, shape (N,)
        Euclidean reprojection error of each control point (pixels).
    """

    coefficients: np.ndarray
    P: np.ndarray
    residuals_px: np.ndarray

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_px**2)))


@dataclass(frozen=True)
class Calibration:
    """A calibrated camera and how well it fits its control points.

    Attributes
    ----------
    camera : Camera
        The camera; ``extra`` holds ``dlt`` (11 floats) and ``reprojection_rms_px``.
    model : str
        ``dlt``, ``restricted`` or ``full``.
    dlt : DLTEstimate
        The linear solution the model was started from.
    residuals_px : ndarray, shape (N,)
        Euclidean reprojection error of each control point (pixels) under ``camera``.
    names : tuple of str
        Control point names, in the order of ``residuals_px``.
    at_bounds : tuple of str
        Restricted parameters that ended on an annealing bound (a warning sign).
    """

    camera: Camera
    model: str
    dlt: DLTEstimate
    residuals_px: np.ndarray
    names: tuple = ()
    at_bounds: tuple = field(default=())

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_px**2)))

    @property
    def worst(self) -> tuple[str, float]:
        """Name and reprojection error (px) of the worst-fitting control point."""
        i = int(np.argmax(self.residuals_px))
        return (self.names[i] if self.names else str(i)), float(self.residuals_px[i])


# ---------------------------------------------------------------------------- helpers
def _similarity(points: np.ndarray) -> np.ndarray:
    """Hartley normalisation: centroid to 0, mean distance sqrt(dim); (dim+1, dim+1)."""
    dim = points.shape[1]
    c = points.mean(axis=0)
    d = np.sqrt(((points - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(dim) / d if d > 0 else 1.0
    T = np.eye(dim + 1)
    T[:dim, :dim] *= s
    T[:dim, dim] = -s * c
    return T


def _homog(points: np.ndarray) -> np.ndarray:
    return np.hstack([points, np.ones((len(points), 1))])


def project_P(P: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Project world points (N, 3) with a 3x4 matrix; pixels (N, 2), no distortion."""
    h = _homog(np.asarray(world, float)) @ np.asarray(P, float).T
    return h[:, :2] / h[:, 2:3]


def reprojection_errors(camera: Camera, world, image) -> np.ndarray:
    """Euclidean reprojection error (px) of each point, shape (N,), distortion included."""
    X, x = check_point_pairs("reprojection_errors", world, image)
    return np.linalg.norm(camera.project(X) - x, axis=1)


# ---------------------------------------------------------------------------- DLT
def estimate_dlt(world, image) -> DLTEstimate | FailedEstimation:
    """Normalised 11-parameter DLT from control points.

    Parameters
    ----------
    world : array_like, shape (N, 3)
        Control point coordinates, world frame (metres).
    image : array_like, shape (N, 2)
        Their pixel coordinates (OpenCV convention).

    Returns
    -------
    DLTEstimate or FailedEstimation
        Failed for fewer than 6 points, coplanar or collinear points, or a rank-deficient
        system.
    """
    X, x = check_point_pairs("estimate_dlt", world, image)
    n = len(X)
    if n < 6:
        return FailedEstimation(f"only {n} control points; the 11-parameter DLT needs at least 6 non-coplanar points")
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if sv[0] == 0:
        return FailedEstimation("control points all coincide; the 11-parameter DLT needs a 3D control object")
    if sv[1] / sv[0] < COPLANAR_TOLERANCE:
        return FailedEstimation(
            f"control points are collinear (width/extent = {sv[1] / sv[0]:.2g} < {COPLANAR_TOLERANCE:g}); "
            "the 11-parameter DLT needs a 3D control object"
        )
    if sv[2] / sv[0] < COPLANAR_TOLERANCE:
        return FailedEstimation(
            f"control points are coplanar (thickness/extent = {sv[2] / max(sv[0], 1e-300):.2g} "
            f"< {COPLANAR_TOLERANCE:g}); the 11-parameter DLT needs a 3D control object"
        )
    # ---- normalise both point sets, solve A p = 0 by SVD, undo the normalisation
    T3, T2 = _similarity(X), _similarity(x)
    Xn = _homog(X) @ T3.T
    xn = (_homog(x) @ T2.T)[:, :2]
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xn
    A[0::2, 8:12] = -xn[:, :1] * Xn
    A[1::2, 4:8] = Xn
    A[1::2, 8:12] = -xn[:, 1:2] * Xn
    _, s, Vt = np.linalg.svd(A)
    if s[-2] < 1e-9 * s[0]:
        return FailedEstimation("the DLT system is rank deficient (degenerate point layout)")
    P = np.linalg.inv(T2) @ Vt[-1].reshape(3, 4) @ T3
    if abs(P[2, 3]) < 1e-12 * np.abs(P[2, :3]).max():
        return FailedEstimation(
            "the world origin lies in the camera's principal plane, so P[2,3] = 0 and the "
            "11-coefficient form does not exist; move the origin of the control coordinates"
        )
    P = P / P[2, 3]
    res = np.linalg.norm(project_P(P, X) - x, axis=1)
    return DLTEstimate(dlt_from_projection(P), P, res)


def dlt_from_projection(P) -> np.ndarray:
    """The 11 DLT coefficients of a 3x4 projection matrix, shape (11,)."""
    P = np.asarray(P, dtype=np.float64)
    if P.shape != (3, 4):
        raise ValueError(f"calibration.dlt_from_projection(): expected (3, 4), got {P.shape}")
    if abs(P[2, 3]) < 1e-12 * np.abs(P).max():
        raise ValueError(
            "calibration.dlt_from_projection(): P[2,3] is 0 (world origin in the camera's "
            "principal plane); no 11-coefficient form"
        )
    return (P / P[2, 3]).ravel()[:11].copy()


def projection_from_dlt(coefficients) -> np.ndarray:
    """The 3x4 projection matrix (``P[2, 3] = 1``) of 11 DLT coefficients."""
    L = np.asarray(coefficients, dtype=np.float64).ravel()
    if L.shape != (11,) or not np.isfinite(L).all():
        raise ValueError(f"calibration.projection_from_dlt(): expected 11 finite numbers, got {L.tolist()}")
    return np.append(L, 1.0).reshape(3, 4)


def decompose_projection(P, points=None):
    """Back-compute K, R and the camera centre from a projection matrix.

    Parameters
    ----------
    P : array_like, shape (3, 4)
        Projection matrix, any scale and sign.
    points : array_like, shape (N, 3), optional
        World points the camera sees; fixes the sign of P so that they lie in front (and
        then a mirrored P fails). Without them the sign that gives ``det(P[:, :3]) > 0``
        (a proper rotation) is used.

    Returns
    -------
    (K, R, C) or FailedEstimation
        K (3, 3) upper triangular with positive diagonal and ``K[2, 2] = 1``; R (3, 3) the
        proper world->camera rotation; C (3,) the centre in world metres. Failed when the
        points are not all in front of the camera or when P is mirrored (det < 0, e.g. a
        wrong ``--v-up`` setting).
    """
    from scipy.linalg import rq

    P = np.asarray(P, dtype=np.float64)
    if P.shape != (3, 4) or not np.isfinite(P).all():
        raise ValueError(f"calibration.decompose_projection(): expected finite (3, 4), got {P}")
    if abs(np.linalg.det(P[:, :3])) < 1e-12 * np.abs(P[:, :3]).max() ** 3:
        return FailedEstimation("P[:, :3] is singular: not a finite perspective camera")
    if points is None:
        P = P * np.sign(np.linalg.det(P[:, :3]))
    else:
        pts = np.asarray(points, float).reshape(-1, 3)
        w = _homog(pts) @ P[2]
        P = P * (1.0 if np.median(w) > 0 else -1.0)
        w = _homog(pts) @ P[2]
        if np.any(w <= 0):
            return FailedEstimation(f"{int((w <= 0).sum())} of {len(w)} points lie behind the camera of this DLT")
    M = P[:, :3]
    if np.linalg.det(M) <= 0:
        return FailedEstimation(
            "the DLT describes a mirrored camera (det < 0): is the image v axis upward "
            "(--v-up) or are the control coordinates left-handed?"
        )
    K, Q = rq(M)
    D = np.diag(np.sign(np.diag(K)))
    K, R = K @ D, D @ Q
    C = -np.linalg.solve(M, P[:, 3])
    return K / K[2, 2], R, C


def camera_from_projection(P, size, name="camera", points=None) -> Camera | FailedEstimation:
    """A :class:`Camera` (general K, no distortion) from a projection matrix."""
    dec = decompose_projection(P, points)
    if not dec:
        return dec
    K, R, C = dec
    return Camera(name, (int(size[0]), int(size[1])), K, np.zeros(4), cv2.Rodrigues(R)[0].ravel(), -R @ C)


# ---------------------------------------------------------------------------- the procedure
def calibrate_camera(
    world, image, size, *, name="camera", names=(), model="restricted", bounds=None, anneal_maxiter=300, seed=0
) -> Calibration | FailedEstimation:
    """Calibrate one camera from control points: DLT, back-computation, model fit.

    Parameters
    ----------
    world : array_like, shape (N, 3)
        Control points, world frame (metres), N >= 6, not coplanar.
    image : array_like, shape (N, 2)
        Their pixels (OpenCV convention: origin top-left pixel centre, v down).
    size : (int, int)
        Image width and height (pixels).
    name : str
        Camera name.
    names : sequence of str
        Point names (for the worst-point report), length N.
    model : {"dlt", "restricted", "full"}
        ``dlt``: the back-computed DLT camera (general K, may have skew and fx != fy);
        ``restricted``: the paper's 7 parameters; ``full``: restricted plus principal point
        and k1, k2.
    bounds, anneal_maxiter, seed
        Passed to :func:`fit_restricted`.

    Returns
    -------
    Calibration or FailedEstimation
    """
    if model not in MODELS:
        raise ValueError(f"calibration.calibrate_camera(): model {model!r} not in {MODELS}")
    X, x = check_point_pairs("calibrate_camera", world, image)
    if names and len(names) != len(X):
        raise ValueError(f"calibration.calibrate_camera(): {len(names)} names for {len(X)} points")
    est = estimate_dlt(X, x)
    if not est:
        return est
    cam = camera_from_projection(est.P, size, name, points=X)
    if not cam:
        return cam
    at_bounds: tuple = ()
    if model in ("restricted", "full"):
        cam, at_bounds = fit_restricted(X, x, size, cam, bounds=bounds, anneal_maxiter=anneal_maxiter, seed=seed)
    if model == "full":
        cam = fit_full(X, x, size, cam)
    res = reprojection_errors(cam, X, x)
    extra = {"dlt": [float(v) for v in est.coefficients], "reprojection_rms_px": float(np.sqrt(np.mean(res**2)))}
    cam = replace(cam, extra=extra)
    return Calibration(cam, model, est, res, tuple(names), at_bounds)
