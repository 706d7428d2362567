"""Synthetic control objects and cameras: to test the calibration and to plan a control object.

A cube-shaped control volume stands on the floor at the world origin (metres, Z up); a
768x576 camera looks at its centre. :func:`simulate_control` draws control points on the
cube's edges (a rod frame with markers) or inside it and projects them with Gaussian pixel
noise; :func:`camera_errors` compares a calibrated camera with the true one. Used by
``tests/test_calibration.py`` and ``tools/bench_calibration.py``.
"""

from __future__ import annotations

import cv2
import numpy as np

from .camera import Camera


def simulate_control(
    side=3.0,
    distance=5.0,
    focal_px=700.0,
    size=(768, 576),
    n=40,
    noise_px=0.5,
    layout="frame",
    azimuth_deg=35.0,
    elevation_deg=15.0,
    seed=0,
    margin_px=10.0,
):
    """Synthetic control object and camera, to plan a calibration or test one.

    A cube of edge ``side`` (metres) stands on the floor at the origin (centre at
    ``z = side / 2``); the camera is ``distance`` metres from the cube centre, at
    ``azimuth_deg`` about Z and ``elevation_deg`` above the horizontal, looking at the
    centre. ``n`` control points are drawn among those that project at least ``margin_px``
    inside the image: ``layout="frame"`` puts them on the 12 edges of the cube (a rod frame
    with markers), ``"uniform"`` anywhere inside it.

    Returns
    -------
    world : ndarray, shape (n, 3)
        Control points (metres, world frame).
    image : ndarray, shape (n, 2)
        Their pixels with Gaussian noise of ``noise_px`` per coordinate.
    camera : Camera
        The true camera (square pixels, principal point at the image centre).
    """
    if layout not in ("frame", "uniform"):
        raise ValueError(f"simulate_control(): layout {layout!r} not in ('frame', 'uniform')")
    rng = np.random.default_rng(seed)
    centre = np.array([0.0, 0.0, side / 2])
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    direction = np.array([np.cos(a) * np.cos(e), np.sin(a) * np.cos(e), np.sin(e)])
    cam = Camera.look_at("camera", size, focal_px, centre + distance * direction, centre)
    w, h = size
    pts = np.zeros((0, 3))
    while len(pts) < n:
        X = rng.uniform(-1.0, 1.0, (4 * n, 3))
        if layout == "frame":  # two coordinates at +-1: a point on one of the 12 edges
            rows, free = np.arange(len(X)), rng.integers(0, 3, len(X))
            edge = rng.choice([-1.0, 1.0], X.shape)
            edge[rows, free] = X[rows, free]
            X = edge
        X = X * side / 2 + centre
        uv = cam.project(X)
        inside = ((uv >= margin_px) & (uv <= [w - 1 - margin_px, h - 1 - margin_px])).all(1)
        pts = np.vstack([pts, X[inside & (cam.depth(X) > 0)]])
    pts = pts[:n]
    return pts, cam.project(pts) + rng.normal(0.0, noise_px, (n, 2)), cam


def camera_errors(cam: Camera, truth: Camera) -> dict:
    """Centre (mm), focal length (% of truth) and orientation (deg) errors."""
    dR = cv2.Rodrigues(cam.R @ truth.R.T)[0]
    return {
        "centre_mm": float(np.linalg.norm(cam.center - truth.center) * 1000),
        "focal_pct": float(abs(0.5 * (cam.fx + cam.fy) / truth.fx - 1) * 100),
        "orientation_deg": float(np.degrees(np.linalg.norm(dR))),
    }
