"""Rotations that spin a body part about its own long axis (:func:`spin_rotations`).

A part that is long and nearly round in cross-section (the torso with the head, a straight
arm) changes its outline very little when it turns about its long axis: its silhouettes in
every camera stay nearly the same, and in a ring of cameras a quarter turn apart they are
the same set, camera for camera. A silhouette score of such a part alone is flat in that
rotation over tens of degrees, so a wide scan of it picks a value by the score's small
ripples, not by the images (:mod:`mitrack.track.hierarchy`).
"""

from __future__ import annotations

import math

import numpy as np

from .kinematics import Kinematics

__all__ = ["spin_rotations"]

#: A part is *long* where the standard deviation of its points along its main axis is at
#: least this many times that along the next axis.
MIN_ELONGATION = 2.0
#: A rotation spins a long part where its axis is within this angle of the part's main axis (deg)
#: and passes within the part (within the next axis's standard deviation of its centroid).
MAX_AXIS_ANGLE_DEG = 25.0


def _world_axis(kin: Kinematics, q: np.ndarray, i: int, s: int, h: float = 1e-4) -> np.ndarray:
    """Lab direction (3,) about which variable ``i`` turns segment ``s`` at pose ``q``."""
    R0 = kin.segment_transforms(q)[0][s].copy()
    qp = np.array(q, float)
    qp[i] += h
    dR = kin.segment_transforms(qp)[0][s] @ R0.T
    w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2.0 * math.sin(h))
    return w / max(np.linalg.norm(w), 1e-12)


def spin_rotations(kin: Kinematics, q, idx, points: np.ndarray, point_segment: np.ndarray) -> np.ndarray:
    """Which of the variables ``idx`` spin the parts they move about those parts' long axis.

    For angle variable ``i`` of segment ``s``, the part is the given points on ``s`` and its
    descendants, posed at ``q``. The variable *spins* it where the part is long (its main
    axis's standard deviation at least :data:`MIN_ELONGATION` times the next one's) and the
    rotation's axis, through the segment's origin, lies along that main axis (within
    :data:`MAX_AXIS_ANGLE_DEG`) and within the part (the centroid nearer the axis than the
    next axis's standard deviation).

    Parameters
    ----------
    kin : Kinematics
    q : ndarray, shape (n_variables,)
        Pose (m, rad).
    idx : sequence of int
        Variables to test; positions and variables without points on their part are False.
    points : ndarray, shape (N, 3)
        Points in their segments' frames (m), e.g. the drawn mesh vertices.
    point_segment : ndarray of int, shape (N,)

    Returns
    -------
    ndarray of bool, shape (len(idx),)
    """
    body = kin.body
    q = np.asarray(q, float)
    point_segment = np.asarray(point_segment, int)
    world = kin.transform_points(q, points, point_segment)
    origins = kin.segment_transforms(q)[1]
    below = {s: {j for j in range(len(body.segments)) if j == s or s in body.ancestors(j)}
             for s in range(len(body.segments))}  # fmt: skip
    out = np.zeros(len(idx), bool)
    cos_max = math.cos(math.radians(MAX_AXIS_ANGLE_DEG))
    for k, i in enumerate(idx):
        v = body.variables.variables[int(i)]
        if not v.is_angle:
            continue
        s = body.segment_index(v.segment)
        part = world[np.isin(point_segment, list(below[s]))]
        if len(part) < 3:
            continue
        c = part.mean(0)
        lam, vec = np.linalg.eigh(np.cov((part - c).T))  # ascending
        if not lam[2] >= MIN_ELONGATION**2 * lam[1]:
            continue
        a = _world_axis(kin, q, int(i), s)
        off = (c - origins[s]) - np.dot(c - origins[s], a) * a
        out[k] = abs(float(a @ vec[:, 2])) >= cos_max and np.linalg.norm(off) <= math.sqrt(lam[1])
    return out
