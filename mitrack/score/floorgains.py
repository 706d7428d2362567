"""Relative camera gains from the floor of the background plates.

A matte floor sends the same radiance towards every camera, so where two cameras' plates see
the same patch of floor, the ratio of their pixel values is the ratio of their gains
(exposure and white balance), per channel, whatever the room's light and the floor's colour.
This is the gain estimate of footage with plates (``docs/room.md``, *When gains and colours
are fitted*): unlike a fit through the body's mask
(:func:`mitrack.score.photometric.fit_photometry`) it does not need the body's colours, its
pose or its shading, and it is not biased by the room's interreflections, which light the
sides of the body that different cameras see in different colours.

The floor is the scene's ``[environment.floor]`` rectangle, cut into square cells. Each
plate pixel is traced back to the floor plane and binned into its cell; a cell that lies
wholly inside a camera's image (its corners in front of the camera and inside the frame)
gets that camera's mean over its pixels, which is the floor's mean radiance over the cell
whatever the camera's resolution and angle. With ``m[c, k]`` camera ``c``'s mean of cell
``k``, ``log m[c, k] = log g[c] + log L[k]`` is solved by alternating medians over the cells
two or more cameras see (objects standing on the floor, a glossy highlight or a patch of
sunlight in one view are outliers the medians leave out), and the gains are scaled to a
geometric mean of 1 per channel.

Images are linear RGB (H, W, 3) at each camera's ``size``; cameras are
:class:`mitrack.calibration.camera.Camera` (lens distortion honoured); lab frame, metres.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .photometric import log_gains

#: Side of a floor cell (metres): large against a pixel's footprint and the calibration's
#: reprojection error, small enough that a few dozen cells lie where the cameras' views meet.
CELL_M = 0.25


@dataclass(frozen=True)
class FloorGains:
    """What :func:`floor_gains` found.

    Attributes
    ----------
    gains : ndarray, shape (n_cameras, 3)
        Per-camera, per-channel gains, geometric mean 1 per channel over the cameras.
    cells : ndarray of int, shape (n_cameras,)
        Floor cells each camera shares with at least one other camera.
    spread : ndarray, shape (n_cameras, 3)
        Robust standard deviation (1.4826 x median absolute deviation) of each camera's
        per-cell log ratios about its gain: the floor's departure from a matte surface and
        the plates' noise, as a fraction.
    """

    gains: np.ndarray
    cells: np.ndarray
    spread: np.ndarray


def _cell_means(plate, cam, floor, cell: float, saturation: float):
    """Camera ``cam``'s mean of ``plate`` over every floor cell wholly in its view, (K, 3)
    (NaN where a cell is not wholly seen, is clipped, or holds fewer than 4 pixels)."""
    import cv2

    w, h = cam.size
    nx, ny = (max(1, int(np.floor(s / cell))) for s in floor.size)
    x0, y0, height = floor.centre[0] - nx * cell / 2, floor.centre[1] - ny * cell / 2, floor.centre[2]
    # Rays of every pixel, traced to the floor plane z = height.
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], -1)[:, None]
    norm = cv2.undistortPoints(pts, np.asarray(cam.matrix, float), np.asarray(cam.distortions, float))[:, 0]
    rays = np.concatenate([norm, np.ones((len(norm), 1))], 1) @ cam.R  # world directions (camera -> scene)
    centre = cam.center
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (height - centre[2]) / rays[:, 2]
    hit = np.isfinite(s) & (s > 0)
    x = centre[0] + s * rays[:, 0]
    y = centre[1] + s * rays[:, 1]
    ix, iy = np.floor((x - x0) / cell), np.floor((y - y0) / cell)
    hit &= (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    k = (ix[hit] * ny + iy[hit]).astype(np.int64)
    img = np.asarray(plate, float).reshape(-1, 3)[hit]
    count = np.bincount(k, minlength=nx * ny)
    sums = np.stack([np.bincount(k, img[:, ch], minlength=nx * ny) for ch in range(3)], -1)
    clipped = np.bincount(k, (img.max(1) >= saturation).astype(float), minlength=nx * ny) > 0
    # A cell is wholly seen when its four corners are in front of the camera and in the frame.
    gx, gy = np.meshgrid(x0 + cell * np.arange(nx + 1), y0 + cell * np.arange(ny + 1), indexing="ij")
    corners = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, height)], -1)
    uv = cam.project(corners)
    inside = ((cam.depth(corners) > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0)
              & (uv[:, 1] <= h - 1)).reshape(nx + 1, ny + 1)  # fmt: skip
    whole = (inside[:-1, :-1] & inside[1:, :-1] & inside[:-1, 1:] & inside[1:, 1:]).ravel()
    good = whole & ~clipped & (count >= 4)
    means = np.full((nx * ny, 3), np.nan)
    means[good] = sums[good] / count[good, None]
    return means


def floor_gains(plates, cameras, floor, cell: float = CELL_M, min_cells: int = 8, saturation: float = 0.98,
                iterations: int = 20) -> FloorGains:  # fmt: skip
    """Per-camera, per-channel gains from the floor the cameras' plates share (module notes).

    Parameters
    ----------
    plates : sequence of ndarray, each (H, W, 3)
        Per camera, its background plate (the empty room), linear RGB at the camera's ``size``.
    cameras : sequence of mitrack.calibration.camera.Camera
        The calibrated cameras, at the plates' resolution.
    floor : mitrack.render.scene_file.Surface
        The scene's floor: a horizontal rectangle (normal along +z).
    cell, min_cells, saturation, iterations : float, int, float, int
        Cell side (metres); fewest cells a camera must share with the others; a cell with a
        pixel channel at or above ``saturation`` is left out; rounds of alternating medians.

    Returns
    -------
    FloorGains

    Raises
    ------
    ValueError
        Plates and cameras differ in number or size, the floor is not horizontal, a plate holds
        a value that is not finite, or a camera shares fewer than ``min_cells`` cells of floor
        with the others (it does not see the floor where another camera does).
    """
    if len(plates) != len(cameras) or len(cameras) < 2:
        raise ValueError(f"floor_gains(): need a plate for each of two or more cameras, got {len(plates)} plates "
                         f"for {len(cameras)} cameras")  # fmt: skip
    if abs(abs(float(np.asarray(floor.normal, float)[2])) - 1.0) > 1e-6:
        raise ValueError(f"floor_gains(): the floor must be horizontal, its normal is {list(floor.normal)}")
    means = []
    for plate, cam in zip(plates, cameras):
        plate = np.asarray(plate)
        if plate.shape != (cam.size[1], cam.size[0], 3):
            raise ValueError(f"floor_gains(): camera {cam.name}: plate {plate.shape}, camera size {cam.size}")
        if not np.isfinite(plate).all():
            raise ValueError(f"floor_gains(): camera {cam.name}: the plate holds a value that is not finite")
        means.append(_cell_means(plate, cam, floor, cell, saturation))
    m = np.stack(means)  # (C, K, 3)
    seen = np.isfinite(m).all(-1) & (m > 0).all(-1)
    shared = seen & (seen.sum(0) >= 2)[None]
    cells = shared.sum(1)
    for cam, n in zip(cameras, cells):
        if n < min_cells:
            raise ValueError(f"floor_gains(): camera {cam.name} sees {int(n)} cells of floor ({cell} m) that another "
                             f"camera sees too, fewer than {min_cells}")  # fmt: skip
    log_m = np.where(shared[..., None], np.log(np.where(shared[..., None], m, 1.0)), np.nan)
    log_g = log_gains(log_m, iterations)
    with warnings.catch_warnings():  # cells no two cameras share are NaN throughout, quietly
        warnings.simplefilter("ignore", RuntimeWarning)
        res = log_m - log_g[:, None] - np.nanmedian(log_m - log_g[:, None], axis=0)[None]
        spread = 1.4826 * np.nanmedian(np.abs(res), axis=1)
    return FloorGains(np.exp(log_g), cells, spread)
