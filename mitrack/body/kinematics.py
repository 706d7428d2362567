"""Pose -> world transforms of segments and geometry; a numpy path and a Dr.Jit path.

Convention: a segment's world rotation ``R`` (3, 3) maps segment-frame vectors to the lab
frame and ``p`` (3,) is its origin in the lab (metres), so a point ``x`` fixed to the segment
is at ``p + R @ x``. For the root, ``p`` is the sum of the translation variables along their
lab axes and ``R`` the product of the orientation rotations in table order (body-fixed,
e.g. somersault, tilt, twist). For every other segment::

    R_s = R_parent @ R(axis_1, q_1) @ R(axis_2, q_2) @ R(axis_3, q_3)
    p_s = p_parent + R_parent @ origin_s

The Dr.Jit path computes the chain in double precision (``Float64``) so that it agrees with
numpy to far better than 1e-6 m, and lets gradients flow from pose variables to vertices.
"""

from __future__ import annotations

import numpy as np

from .model import BodyModel

#: Gravitational acceleration (m/s^2), downward along the lab's z.
G = 9.81


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` radians about the unit ``axis`` (right hand)."""
    return axis_rotations(np.asarray(axis, float)[None], np.array([angle], float))[0]


def axis_rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of ``angles[k]`` radians about the unit ``axes[k]`` (n, 3)."""
    a = np.asarray(axes, float)
    t = np.asarray(angles, float)
    K = np.zeros((len(a), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = a[:, 2], -a[:, 1], a[:, 0]
    c, s = np.cos(t)[:, None, None], np.sin(t)[:, None, None]
    return c * np.eye(3) + s * K + (1 - c) * (a[:, :, None] * a[:, None, :])


class Kinematics:
    """Forward kinematics of one body.

    Parameters
    ----------
    body : BodyModel
    """

    def __init__(self, body: BodyModel):
        self.body = body
        var = body.variables
        self.translation = [i for i, v in enumerate(var) if v.kind == "translation"]
        self.orientation = [i for i, v in enumerate(var) if v.kind == "orientation"]
        self.joints = [body.joint_variables(s) for s in range(len(body.segments))]
        self.axes = np.array([v.axis for v in var], dtype=float)
        ell = body.ellipsoids
        self._ell_segment = np.array([e.segment for e in ell], int)
        self._ell_rotation = np.array([e.rotation for e in ell], float).reshape(len(ell), 3, 3)
        self._ell_centre = np.array([e.centre for e in ell], float).reshape(len(ell), 3)
        self._last = None  # (pose bytes, R, p) of the last segment_transforms call

    # ------------------------------------------------------------------ numpy path
    def segment_transforms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations and origins of all segments.

        Parameters
        ----------
        q : ndarray, shape (n_variables,)
            Pose, metres and radians.

        Returns
        -------
        R : ndarray, shape (n_segments, 3, 3)
        p : ndarray, shape (n_segments, 3)
            Lab frame, metres. Read-only: the last pose's transforms are kept, since
            posing a scene asks for them twice (vertices and normals).
        """
        q = np.asarray(q, float)
        key = q.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        rot = axis_rotations(self.axes, q)
        S = len(self.body.segments)
        R = np.zeros((S, 3, 3))
        p = np.zeros((S, 3))
        for s, seg in enumerate(self.body.segments):
            if seg.parent < 0:
                Rs = np.eye(3)
                for i in self.orientation:
                    Rs = Rs @ rot[i]
                ps = sum((q[i] * self.axes[i] for i in self.translation), np.zeros(3))
            else:
                Rp, pp = R[seg.parent], p[seg.parent]
                Rs = Rp
                for i in self.joints[s]:
                    Rs = Rs @ rot[i]
                ps = pp + Rp @ seg.origin
            R[s], p[s] = Rs, ps
        R.setflags(write=False)
        p.setflags(write=False)
        self._last = (key, R, p)
        return R, p

    def joint_centres(self, q: np.ndarray) -> np.ndarray:
        """Segment origins (joint centres) in the lab frame, shape (n_segments, 3), metres."""
        return self.segment_transforms(q)[1]

    def transform_points(self, q, points: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """Lab positions of segment-fixed points.

        Parameters
        ----------
        q : ndarray, shape (n_variables,)
        points : ndarray, shape (N, 3)
            Points in their segment's frame (metres).
        segment : ndarray of int, shape (N,)
            Segment index of each point.

        Returns
        -------
        ndarray, shape (N, 3)
        """
        R, p = self.segment_transforms(q)
        seg = np.asarray(segment)
        return p[seg] + np.einsum("nij,nj->ni", R[seg], np.asarray(points, float))

    def ellipsoid_transforms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World axes (E, 3, 3) and centres (E, 3) of every ellipsoid."""
        R, p = self.segment_transforms(q)
        Re = R[self._ell_segment]
        return Re @ self._ell_rotation, p[self._ell_segment] + np.einsum("eij,ej->ei", Re, self._ell_centre)

    def mass_centre(self, q: np.ndarray) -> np.ndarray:
        """Whole-body mass centre in the lab frame (metres), shape (3,)."""
        body = self.body
        if body.mass <= 0:
            raise ValueError(f"Kinematics.mass_centre(): body {body.name!r} has no masses")
        R, p = self.segment_transforms(q)
        m = np.array([s.mass for s in body.segments])
        c = np.array([p[i] + R[i] @ s.com for i, s in enumerate(body.segments)])
        return (m[:, None] * c).sum(0) / m.sum()

    # ------------------------------------------------------------------ Dr.Jit path
    def segment_transforms_dr(self, q):
        """Dr.Jit twin of :meth:`segment_transforms`.

        Parameters
        ----------
        q : drjit.llvm.ad.Float64 or drjit.cuda.ad.Float64, shape (n_variables,)
            Pose; may have gradients enabled.

        Returns
        -------
        list of (Matrix3f64, Array3f64)
            Per segment, width-1 rotation and origin.
        """
        import drjit as dr

        m = _dr_types(q)
        Float64, M3, A3 = m.Float64, m.Matrix3f64, m.Array3f64

        def var(i):
            return dr.gather(Float64, q, i)

        def rot(i):
            a = self.axes[i]
            theta = var(i)
            c, s = dr.cos(theta), dr.sin(theta)
            K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            aa = np.outer(a, a)
            e = [
                c * float(1.0 * (r == k) - aa[r, k]) + s * float(K[r, k]) + float(aa[r, k])
                for r in range(3)
                for k in range(3)
            ]
            return M3(*e)

        out = []
        for s, seg in enumerate(self.body.segments):
            if seg.parent < 0:
                Rs = dr.identity(M3)
                for i in self.orientation:
                    Rs = Rs @ rot(i)
                ps = A3(0.0, 0.0, 0.0)
                for i in self.translation:
                    ps = ps + A3(*(float(v) for v in self.axes[i])) * var(i)
            else:
                Rp, pp = out[seg.parent]
                Rs = Rp
                for i in self.joints[s]:
                    Rs = Rs @ rot(i)
                ps = pp + Rp @ A3(*(float(v) for v in seg.origin))
            out.append((Rs, ps))
        return out

    def rotate_vectors(self, q, vectors: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """Lab directions (N, 3) of segment-fixed directions (rotation only)."""
        R, _ = self.segment_transforms(q)
        return np.einsum("nij,nj->ni", R[np.asarray(segment)], np.asarray(vectors, float))

    def transform_points_dr(self, q, points: np.ndarray, segment: np.ndarray, scale=None,
                            directions: bool = False):  # fmt: skip
        """Dr.Jit twin of :meth:`transform_points`, returning single-precision ``Array3f``.

        Parameters
        ----------
        q : Float64, shape (n_variables,)
        points : ndarray, shape (N, 3)
            Segment-frame points (constants).
        segment : ndarray of int, shape (N,)
        scale : ndarray, shape (N,), optional
            Per-point factor on ``points`` (0 collapses a point onto its segment origin:
            used to hide segments without changing array sizes).
        directions : bool
            Treat ``points`` as directions (rotate only, e.g. normals).

        Returns
        -------
        Array3f (width N), lab frame, metres.
        """
        import drjit as dr

        m = _dr_types(q)
        transforms = self.segment_transforms_dr(q)
        flat = []
        for Rs, ps in transforms:
            flat += [Rs[r][k] for r in range(3) for k in range(3)] + [ps[0], ps[1], ps[2]]
        table = dr.concat(flat)
        seg = m.UInt32(np.asarray(segment, dtype=np.uint32)) * 12
        pts = np.asarray(points, float)
        if scale is not None:
            pts = pts * np.asarray(scale, float)[:, None]
        x = [m.Float64(pts[:, k]) for k in range(3)]
        g = [dr.gather(m.Float64, table, seg + j) for j in range(12)]
        world = [g[3 * r] * x[0] + g[3 * r + 1] * x[1] + g[3 * r + 2] * x[2] for r in range(3)]
        if not directions:
            world = [world[r] + g[9 + r] for r in range(3)]
        return m.Array3f(m.Float(world[0]), m.Float(world[1]), m.Float(world[2]))


def _dr_types(q):
    """The Dr.Jit type module (llvm.ad or cuda.ad) that ``q`` belongs to."""
    import drjit as dr

    if dr.backend_v(q) == dr.JitBackend.CUDA:
        import drjit.cuda.ad as m
    else:
        import drjit.llvm.ad as m
    return m
