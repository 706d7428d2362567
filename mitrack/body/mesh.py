"""Triangle meshes of a body: ellipsoids (tracking model) or lofted stadium tubes (truth).

Every body becomes one merged mesh whose vertices are stored in their *segment* frames,
with a segment index per vertex; :class:`mitrack.body.kinematics.Kinematics` poses them. Meshes
are closed and consistently wound (outward normals), without duplicated seam vertices, so
that Mitsuba's recomputed vertex normals are smooth everywhere (facet shading edges would
move with the pose and bias the gradients).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import BodyModel


@dataclass(frozen=True)
class BodyMesh:
    """A body as one triangle mesh in segment-local coordinates.

    Attributes
    ----------
    vertices : ndarray, shape (N, 3)
        Vertex positions in their segment's frame, metres.
    faces : ndarray of uint32, shape (F, 3)
        Counter-clockwise seen from outside.
    segment : ndarray of int32, shape (N,)
        Segment index of each vertex.
    part : ndarray of int32, shape (N,)
        Index of the ellipsoid (or loft) a vertex belongs to.
    face_part : ndarray of int32, shape (F,)
        Ellipsoid (or loft) index of each face.
    colours : ndarray, shape (N, 3)
        Linear RGB reflectance per vertex.
    part_names : list of str
    normals : ndarray, shape (N, 3)
        Unit outward normals in the segment frames: exact for ellipsoids, area-weighted
        for lofts. Constant under posing (segments are rigid), so posed normals are a
        rotation away and need no (non-deterministic, parallel) recomputation.
    """

    vertices: np.ndarray
    faces: np.ndarray
    segment: np.ndarray
    part: np.ndarray
    face_part: np.ndarray
    colours: np.ndarray
    part_names: list
    normals: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def part_first_vertex(self) -> np.ndarray:
        """Index of each part's first vertex, shape (n_parts,) int: where a per-vertex value
        that is constant over a part (its segment, its colour) is read once per part."""
        n_parts = int(self.face_part.max()) + 1
        return np.array([np.flatnonzero(self.part == k)[0] for k in range(n_parts)])


def unit_sphere(n_lat: int = 10, n_lon: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """UV sphere without seam duplicates: ``(n_lat - 1) * n_lon + 2`` vertices.

    Returns
    -------
    vertices : ndarray, shape (V, 3)
    faces : ndarray, shape (F, 3), outward (counter-clockwise) winding
    """
    if n_lat < 2 or n_lon < 3:
        raise ValueError(f"unit_sphere(): need n_lat >= 2 and n_lon >= 3, got {n_lat}, {n_lon}")
    theta = np.pi * np.arange(1, n_lat) / n_lat  # polar angle of the rings
    phi = 2 * np.pi * np.arange(n_lon) / n_lon
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack([st * np.cos(phi), st * np.sin(phi), np.repeat(ct, n_lon, 1)], -1)
    verts = np.vstack([[0, 0, 1.0], ring.reshape(-1, 3), [0, 0, -1.0]])
    return verts, _tube_faces(n_lat - 1, n_lon, cap_top=True, cap_bottom=True)


def _tube_faces(n_rings: int, n_lon: int, cap_top: bool, cap_bottom: bool) -> np.ndarray:
    """Faces of rings of ``n_lon`` vertices, with pole vertices first/last when capped.

    Vertex layout: [top pole], ring 0, ..., ring n_rings-1, [bottom pole]; ring 0 is at the
    top (+z side) and rings go downward, counter-clockwise about +z.
    """
    faces = []
    off = 1 if cap_top else 0
    j = np.arange(n_lon)
    jn = (j + 1) % n_lon
    if cap_top:
        faces += list(zip(np.zeros(n_lon, int), off + j, off + jn))
    for r in range(n_rings - 1):
        a, b = off + r * n_lon, off + (r + 1) * n_lon
        faces += list(zip(a + j, b + j, b + jn))
        faces += list(zip(a + j, b + jn, a + jn))
    if cap_bottom:
        pole = off + n_rings * n_lon
        last = off + (n_rings - 1) * n_lon
        faces += list(zip(last + j, np.full(n_lon, pole), last + jn))
    return np.asarray(faces, dtype=np.uint32)


def _merge(parts, names, normals=True) -> BodyMesh:
    """One mesh from ``(vertices, faces, segment, colour, normals or None)`` parts."""
    V, F, S, P, FP, C, N = [], [], [], [], [], [], []
    offset = 0
    for k, (v, f, seg, colour, n) in enumerate(parts):
        F.append(f + offset)
        offset += len(v)
        V.append(v)
        N.append(n)
        S.append(np.full(len(v), seg))
        P.append(np.full(len(v), k))
        FP.append(np.full(len(f), k))
        C.append(np.repeat(np.asarray(colour)[None], len(v), 0))
    verts, faces = np.vstack(V), np.vstack(F).astype(np.uint32)
    return BodyMesh(
        verts, faces, np.concatenate(S).astype(np.int32), np.concatenate(P).astype(np.int32),
        np.concatenate(FP).astype(np.int32), np.vstack(C), list(names),
        np.vstack(N) if normals else vertex_normals(verts, faces),
    )  # fmt: skip


def ellipsoid_mesh(body: BodyModel, n_lat: int = 10, n_lon: int = 16) -> BodyMesh:
    """The body's ellipsoids as one mesh (segment-local vertices).

    With the defaults, 33 ellipsoids give 4818 vertices and 9504 triangles.
    """
    if not body.ellipsoids:
        raise ValueError(f"ellipsoid_mesh(): body {body.name!r} has no ellipsoids")
    sv, sf = unit_sphere(n_lat, n_lon)
    parts = []
    for e in body.ellipsoids:
        v = e.centre + (sv * e.semi_axes) @ e.rotation.T
        n = (sv / e.semi_axes) @ e.rotation.T  # gradient of the implicit form: exact normal
        parts.append((v, sf, e.segment, e.colour, n / np.linalg.norm(n, axis=1, keepdims=True)))
    return _merge(parts, [e.name for e in body.ellipsoids])


def stadium_ring(hx: float, hy: float, n: int) -> np.ndarray:
    """Points (n, 2) around a stadium of half-extents ``hx``, ``hy`` (counter-clockwise).

    The rounded ends have the radius of the smaller half-extent; the straight sides are
    blended smoothly (tanh) so that the loft has no crease.
    """
    phi = 2 * np.pi * np.arange(n) / n
    r = min(hx, hy)
    tx, ty = hx - r, hy - r
    k = 4.0
    x = r * np.cos(phi) + tx * np.tanh(k * np.cos(phi)) / np.tanh(k)
    y = r * np.sin(phi) + ty * np.tanh(k * np.sin(phi)) / np.tanh(k)
    return np.stack([x, y], -1)


def loft_mesh(body: BodyModel, n_around: int = 24, rings_per_metre: float = 60.0) -> BodyMesh:
    """The body's lofts as one closed, smooth mesh (segment-local vertices)."""
    if not body.lofts:
        raise ValueError(f"loft_mesh(): body {body.name!r} has no lofts")
    parts = []
    for lo in body.lofts:
        st = lo.stations
        length = st[-1, 0] - st[0, 0]
        n_body = max(4, int(np.ceil(length * rings_per_metre)))
        s = np.linspace(st[0, 0], st[-1, 0], n_body)
        hx = np.maximum(np.interp(s, st[:, 0], st[:, 1]), 1e-3)
        hy = np.maximum(np.interp(s, st[:, 0], st[:, 2]), 1e-3)
        # domes at both ends: quarter-ellipse profiles of depth 0.8 x the end radius
        t = np.sin(np.linspace(0, np.pi / 2, 5)[1:-1])
        d0, d1 = 0.8 * min(hx[0], hy[0]), 0.8 * min(hx[-1], hy[-1])
        s_full = np.concatenate([s[0] - d0 * t[::-1], s, s[-1] + d1 * t])
        f0 = np.sqrt(1 - t[::-1] ** 2)
        f1 = np.sqrt(1 - t**2)
        hx_full = np.concatenate([hx[0] * f0, hx, hx[-1] * f1])
        hy_full = np.concatenate([hy[0] * f0, hy, hy[-1] * f1])
        pole0, pole1 = s[0] - d0, s[-1] + d1
        # local frame: w along the loft direction, (u, v) across it with u ~ segment x
        w = lo.direction
        u = np.array([1.0, 0, 0]) - w * w[0]
        if np.linalg.norm(u) < 1e-6:
            u = np.array([0, 1.0, 0]) - w * w[1]
        u /= np.linalg.norm(u)
        v = np.cross(w, u)
        rings = []
        for si, ax, ay in zip(s_full, hx_full, hy_full):
            xy = stadium_ring(ax, ay, n_around)
            rings.append(lo.start + si * w + xy[:, :1] * u + xy[:, 1:] * v)
        # ring order runs along +w; our face builder expects rings going "down" (-z side
        # last) with counter-clockwise order about +z, i.e. about the first-to-last axis
        # reversed. Build with the bottom pole at +w and flip winding if needed.
        verts = np.vstack([lo.start + pole0 * w, *rings, lo.start + pole1 * w])
        faces = _tube_faces(len(rings), n_around, True, True)
        faces = _orient_outward(verts, faces)
        parts.append((verts, faces, lo.segment, lo.colour, None))
    return _merge(parts, [lo.name for lo in body.lofts], normals=False)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) of a closed mesh."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)  # length = 2 x area
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def _orient_outward(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Flip all faces if the closed mesh's signed volume is negative."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    return faces[:, [0, 2, 1]] if vol < 0 else faces


def body_mesh(body: BodyModel, quality: str = "normal") -> BodyMesh:
    """Mesh of a body: ellipsoids when it has them, otherwise its lofts.

    ``quality`` is ``coarse`` / ``normal`` / ``fine`` (tessellation density).
    """
    dens = {"coarse": (8, 12, 16, 40.0), "normal": (10, 16, 24, 60.0), "fine": (16, 28, 32, 90.0)}
    if quality not in dens:
        raise ValueError(f"body_mesh(): quality must be one of {list(dens)}, got {quality!r}")
    n_lat, n_lon, n_around, rpm = dens[quality]
    if body.ellipsoids:
        return ellipsoid_mesh(body, n_lat, n_lon)
    return loft_mesh(body, n_around, rpm)
