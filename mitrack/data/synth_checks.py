"""Checks of a synthetic motion before and while it is rendered (:mod:`mitrack.data.synth`).

:func:`check_motion` refuses a motion that leaves a camera's view or goes below the floor
before anything is written; :func:`silhouette_iou` measures how far the tracking body's
silhouette is from the truth body's at the same pose; :func:`contact_sheet` puts every image
of a dataset on one picture, to be checked by eye.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .dataset import Dataset


def check_motion(motion, body, scene_spec=None, floor: float = 0.0,
                 margin_px: float = 0.0) -> list[str]:  # fmt: skip
    """Problems of a motion: body below the floor or out of a camera's view.

    Every frame is posed with ``body``; its joint centres and the vertices of a coarse body
    mesh must lie above ``floor`` (lab z, metres), and project inside every camera's image
    (``margin_px`` from the border, in front of the camera).

    Returns
    -------
    list of str
        One line per (frame, check) that fails; empty when the motion is fine.
    """
    from ..body.kinematics import Kinematics
    from ..body.mesh import body_mesh

    kin = Kinematics(body)
    mesh = body_mesh(body, "coarse")
    problems = []
    for f, q in zip(motion.frames, motion.q, strict=True):
        pts = np.vstack([kin.joint_centres(q),
                         kin.transform_points(q, mesh.vertices, mesh.segment)])  # fmt: skip
        low = pts[:, 2].min()
        if low <= floor:
            problems.append(f"frame {f}: body {-(low - floor) * 1000:.0f} mm below the floor")
        for cam in scene_spec.cameras if scene_spec is not None else []:
            zc = (pts @ cam.R.T + cam.translation)[:, 2]
            uv = cam.project(pts)
            w, h = cam.size
            m = margin_px
            out = (zc <= 0) | (uv[:, 0] < m - 0.5) | (uv[:, 0] > w - 0.5 - m) | \
                  (uv[:, 1] < m - 0.5) | (uv[:, 1] > h - 0.5 - m)  # fmt: skip
            if out.any():
                problems.append(f"frame {f}: {int(out.sum())} body points outside camera "
                                f"{cam.name!r} ({w}x{h})")  # fmt: skip
    return problems


def silhouette_iou(scene_a, scene_b, q: np.ndarray) -> np.ndarray:
    """Silhouette IoU of two bodies at the same pose in every camera.

    Parameters
    ----------
    scene_a, scene_b : Scene
        Same scene spec and render scale, different bodies with the same variables.
    q : ndarray, shape (n_variables,)
        Pose, metres and radians.

    Returns
    -------
    ndarray, shape (n_cameras,)
        ``|A & B| / |A | B|`` of the masks (pixel-centre ray casts); NaN where both are empty.
    """
    from ..render.renderer import Renderer

    scene_a.set_pose(q)
    scene_b.set_pose(q)
    ra, rb = Renderer(scene_a), Renderer(scene_b)
    out = []
    for c in range(len(scene_a.cameras)):
        a, b = ra.mask(c), rb.mask(c)
        union = np.count_nonzero(a | b)
        out.append(np.count_nonzero(a & b) / union if union else math.nan)
    return np.array(out)


def contact_sheet(ds: Dataset, path: Path, max_height: int = 2400) -> Path:
    """Frames (rows) x cameras (columns) grid of downscaled images with labels (PNG)."""
    import cv2

    from ..io.files import read_image, write_png

    n = ds.n_frames
    w0, h0 = ds.image_sizes[0]
    th = int(max(24, min(h0, 192, (max_height - 4) // n - 4)))
    tw = int(round(w0 * th / h0))
    gap = 4
    sheet = np.full((n * (th + gap) + gap, len(ds.cameras) * (tw + gap) + gap, 3), 40, np.uint8)
    for i, f in enumerate(ds.frames):
        for c, name in enumerate(ds.cameras):
            img = cv2.resize(read_image(ds.image_path(f, c))[..., :3].astype(np.uint8), (tw, th),
                             interpolation=cv2.INTER_AREA)  # fmt: skip
            if th >= 48:
                cv2.putText(img, f"{f} {name}", (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                            (255, 255, 160), 1, cv2.LINE_AA)  # fmt: skip
            y, x = gap + i * (th + gap), gap + c * (tw + gap)
            sheet[y : y + th, x : x + tw] = img
    write_png(path, sheet)
    return path
