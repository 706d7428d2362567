"""The body's named points: joint centres (segment origins) and segment end points.

Landmark files name points their own way; a name map (:mod:`mitrack.body.landmark_names`)
turns them into these names, and inverse kinematics (:mod:`mitrack.body.ik`) fits the pose
variables to them. A joint centre is the origin of the segment it moves, as the body file
defines it (:class:`mitrack.body.model.Segment`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "JOINT_CENTRES",
    "END_POINTS",
    "END_POINT_RULES",
    "POINT_NAMES",
    "body_points",
    "point_offsets",
    "support_point",
]

#: Joint centre name -> segment whose origin it is.
JOINT_CENTRES = {
    "pelvis": "pelvis",
    "lumbar": "abdomen",
    "thoracic": "thorax",
    "neck": "head",
    "l_sternoclavicular": "l_clavicle",
    "r_sternoclavicular": "r_clavicle",
    "l_shoulder": "l_upper_arm",
    "r_shoulder": "r_upper_arm",
    "l_elbow": "l_forearm",
    "r_elbow": "r_forearm",
    "l_wrist": "l_hand",
    "r_wrist": "r_hand",
    "l_hip": "l_thigh",
    "r_hip": "r_thigh",
    "l_knee": "l_calf",
    "r_knee": "r_calf",
    "l_ankle": "l_foot",
    "r_ankle": "r_foot",
}

#: Segment end points (defined from the body's geometry by :data:`END_POINT_RULES`).
END_POINTS = ("head_top", "l_hand_end", "r_hand_end", "l_heel", "r_heel", "l_toe", "r_toe")

#: End point -> (segment, direction in the segment frame) whose farthest surface point it is.
#: At the zero pose the head points up (+z), hands and feet down (-z, toes pointed); the sole
#: faces -x, so the heel is the rear foot's extreme towards the sole and the ankle (-x, +z).
END_POINT_RULES = {
    "head_top": ("head", (0.0, 0.0, 1.0)),
    "l_hand_end": ("l_hand", (0.0, 0.0, -1.0)),
    "r_hand_end": ("r_hand", (0.0, 0.0, -1.0)),
    "l_heel": ("l_foot", (-math.sqrt(0.5), 0.0, math.sqrt(0.5))),
    "r_heel": ("r_foot", (-math.sqrt(0.5), 0.0, math.sqrt(0.5))),
    "l_toe": ("l_foot", (0.0, 0.0, -1.0)),
    "r_toe": ("r_foot", (0.0, 0.0, -1.0)),
}

#: Every point name, joint centres first, in a stable order.
POINT_NAMES = tuple(JOINT_CENTRES) + END_POINTS


def support_point(body, segment: int, direction, mesh=None) -> np.ndarray:
    """The surface point of a segment's geometry farthest along ``direction``.

    Parameters
    ----------
    body : BodyModel
    segment : int
        Segment index.
    direction : array_like, shape (3,)
        In the segment frame (need not be unit).
    mesh : BodyMesh, optional
        The body's loft mesh when it has lofts (:func:`mitrack.body.mesh.loft_mesh`), to reuse
        across calls.

    Returns
    -------
    ndarray, shape (3,)
        Segment frame, metres. For ellipsoids the exact support point
        ``c + A A^T d / |A^T d|`` (``A`` = axes times semi-axes); for lofts the farthest vertex
        of the body's fine loft mesh (its end domes included), as rendered.
    """
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    best, point = -np.inf, None
    for e in body.ellipsoids:
        if e.segment != segment:
            continue
        A = e.rotation * e.semi_axes  # columns: the ellipsoid's axes scaled by the semi-axes
        v = A.T @ d
        x = e.centre + A @ v / np.linalg.norm(v)
        if x @ d > best:
            best, point = x @ d, x
    if any(lo.segment == segment for lo in body.lofts):
        mesh = _loft_mesh(body) if mesh is None else mesh
        verts = mesh.vertices[mesh.segment == segment]
        k = int(np.argmax(verts @ d))
        if verts[k] @ d > best:
            best, point = verts[k] @ d, verts[k]
    if point is None:
        raise ValueError(f"support_point(): segment {body.segments[segment].name!r} of body {body.name!r} "
                         "has no geometry")  # fmt: skip
    return np.asarray(point, float)


def _loft_mesh(body):
    """The body's loft mesh at the finest tessellation :func:`~mitrack.body.mesh.body_mesh` offers."""
    from .mesh import loft_mesh

    return loft_mesh(body, n_around=32, rings_per_metre=90.0)


def point_offsets(body, names=None) -> tuple[tuple, np.ndarray, np.ndarray]:
    """Where each named point sits: its segment and its position in that segment's frame.

    A joint centre is its segment's origin (offset 0); an end point follows
    :data:`END_POINT_RULES`: the farthest point of the segment's ellipsoids (or lofts) along
    the rule's direction, e.g. ``head_top`` = the head's highest surface point at the zero
    pose, ``l_toe`` = the foot's tip along its long axis.

    Parameters
    ----------
    body : BodyModel
    names : sequence of str, optional
        Default :data:`POINT_NAMES`.

    Returns
    -------
    names : tuple of str
    segment : ndarray of int, shape (P,)
    offset : ndarray, shape (P, 3)
        Segment frame, metres.
    """
    names = POINT_NAMES if names is None else tuple(names)
    seg = np.zeros(len(names), int)
    off = np.zeros((len(names), 3))
    mesh = _loft_mesh(body) if body.lofts and any(n in END_POINT_RULES for n in names) else None
    for k, n in enumerate(names):
        if n in JOINT_CENTRES:
            seg[k] = body.segment_index(JOINT_CENTRES[n])
        elif n in END_POINT_RULES:
            s, d = END_POINT_RULES[n]
            seg[k] = body.segment_index(s)
            off[k] = support_point(body, seg[k], d, mesh)
        else:
            raise ValueError(f"point_offsets(): unknown point {n!r} (points: {', '.join(POINT_NAMES)})")
    return names, seg, off


def body_points(body, q, names=None) -> np.ndarray:
    """Lab positions of named points (joint centres and end points) at poses ``q``.

    Parameters
    ----------
    body : BodyModel
    q : ndarray, shape (n_variables,) or (T, n_variables)
        Poses, internal units (metres, radians).
    names : sequence of str, optional
        Default :data:`POINT_NAMES`.

    Returns
    -------
    ndarray, shape (P, 3) or (T, P, 3)
        Lab frame, metres, from :class:`~mitrack.body.kinematics.Kinematics` (one forward
        kinematics pass per frame).
    """
    from .kinematics import Kinematics

    names, seg, off = point_offsets(body, names)
    kin = Kinematics(body)
    q = np.asarray(q, float)
    rows = q[None] if q.ndim == 1 else q
    out = np.array([kin.transform_points(row, off, seg) for row in rows]).reshape(len(rows), len(names), 3)
    return out[0] if q.ndim == 1 else out
