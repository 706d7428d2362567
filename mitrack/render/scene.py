"""Scene files (``scenes/*.toml``) and the Mitsuba scene built from them.

A scene is the simulated copy of the recording environment: floor and walls with their
reflectance, a uniform ambient light (grey or coloured), calibrated cameras (Pose2Sim/anipose
``Calib.toml`` keys) and the room lights (spotlights, rectangular area lights). :class:`Scene`
adds a posable body mesh and keeps the ``mi.traverse`` keys, so that a pose change is a vertex
update (no JIT recompilation).

The file format is documented in ``docs/formats.md``; :mod:`mitrack.render.scene_file` reads
and validates it (:func:`load_scene`, :class:`SceneSpec`, also importable from here).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..body.kinematics import Kinematics
from ..body.mesh import BodyMesh, body_mesh
from ..body.model import BodyModel
from .lighting import rectangle_to_world

# the scene file's names stay importable from here
from .scene_file import INTEGRATORS, RenderSettings, SceneSpec, Surface, load_scene  # noqa: F401


# ---------------------------------------------------------------------------- Mitsuba
def _surface_dict(s: Surface) -> dict:
    up = np.array([0, 0, 1.0]) if abs(s.normal[2]) < 0.9 else np.array([1.0, 0, 0])
    reflectance = (
        {"type": "rgb", "value": s.colour.tolist()}
        if s.texture is None
        else {"type": "bitmap", "filename": s.texture, "filter_type": "bilinear", "wrap_mode": "clamp"}
    )
    return {
        "type": "rectangle",
        "to_world": rectangle_to_world(s.centre, s.normal, up, s.size),
        "bsdf": {"type": "twosided", "material": {"type": "diffuse", "reflectance": reflectance}},
    }  # fmt: skip


class Scene:
    """A Mitsuba scene of a scene file with a posable body.

    Parameters
    ----------
    spec : SceneSpec
    body : BodyModel or None
        Body to pose (None: the empty studio).
    scale : float, optional
        Render resolution relative to the camera images (default: the spec's).

    Attributes
    ----------
    cameras : list of Camera
        The cameras at render resolution.
    mi_scene : mitsuba.Scene
    params : mitsuba.SceneParameters
    """

    BODY_KEY = "body"

    def __init__(self, spec: SceneSpec, body: BodyModel | None, scale: float | None = None):
        from . import backend

        mi = backend.init()
        from .integrator import register

        register()
        self.spec = spec
        self.body = body
        self.scale = float(scale if scale is not None else spec.render.scale)
        self.cameras = [c.scaled(self.scale) for c in spec.cameras]
        self.gains = spec.camera_gains
        d: dict = {"type": "scene"}
        for s in spec.surfaces:
            d[s.name] = _surface_dict(s)
        for lamp in spec.lamps:
            d[f"lamp_{lamp.name}"] = lamp.mitsuba_emitter()
        for light in spec.area_lights:
            d[f"area_{light.name}"] = light.mitsuba_shape()
        if spec.ambient > 0:
            rgb = [spec.ambient] * 3 if spec.ambient_colour is None else spec.ambient_rgb.tolist()
            d["ambient"] = {"type": "constant", "radiance": {"type": "rgb", "value": rgb}}
        self.mesh: BodyMesh | None = None
        self.measured_mesh: BodyMesh | None = None
        self.kin: Kinematics | None = None
        if body is not None:
            self.mesh = body_mesh(body, spec.render.mesh)
            self.measured_mesh = self.mesh  # the body file's geometry (set_mesh replaces self.mesh)
            self.kin = Kinematics(body)
            d[self.BODY_KEY] = self._make_mesh(mi, self.mesh)
        self.mi_scene = mi.load_dict(d)
        self.params = mi.traverse(self.mi_scene)
        self.vertex_key = f"{self.BODY_KEY}.vertex_positions"
        self.normal_key = f"{self.BODY_KEY}.vertex_normals"
        self.sensors = [mi.load_dict(c.mitsuba_sensor(spp=spec.render.spp)) for c in self.cameras]
        self._integrators: dict = {}
        self.crop_sensors: dict = {}  # (camera, width, height) -> [sensor, params, crop]: see Renderer.sensor
        self.pose = None
        self.visible = None
        if body is not None:
            self.body_shape = next(s for s in self.mi_scene.shapes() if s.id() == self.BODY_KEY)
            self.set_pose(body.variables.zeros())

    @staticmethod
    def _make_mesh(mi, mesh: BodyMesh):
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(
            {"type": "diffuse", "reflectance": {"type": "mesh_attribute", "name": "vertex_color"}}
        )
        m = mi.Mesh("body", mesh.n_vertices, len(mesh.faces), props, has_vertex_normals=True)
        p = mi.traverse(m)
        p["vertex_positions"] = mi.Float(mesh.vertices.astype(np.float32).ravel())
        p["faces"] = mi.UInt32(mesh.faces.astype(np.uint32).ravel())
        p.update()
        m.add_attribute("vertex_color", 3, mi.Float(mesh.colours.astype(np.float32).ravel()))
        return m

    def set_indirect(self, light: np.ndarray | None) -> None:
        """Give the body baked indirect light (:func:`mitrack.render.indirect.bake_indirect`), shape
        (n_vertices, 3), which the ``studio`` integrators add as albedo x light; ``None``
        sets it to zero. The first call adds the mesh attribute (new kernels compile once);
        later calls only change its values."""
        import mitsuba as mi

        from .integrator import INDIRECT_ATTRIBUTE

        n = self.mesh.n_vertices
        light = np.zeros((n, 3), np.float32) if light is None else np.asarray(light, np.float32)
        if light.shape != (n, 3):
            raise ValueError(f"Scene.set_indirect(): expected shape ({n}, 3), got {light.shape}")
        values = mi.Float(light.ravel())
        key = f"{self.BODY_KEY}.{INDIRECT_ATTRIBUTE}"
        if not self.body_shape.has_attribute(INDIRECT_ATTRIBUTE):
            self.body_shape.add_attribute(INDIRECT_ATTRIBUTE, 3, values)
            self.params = mi.traverse(self.mi_scene)
            if self.pose is not None:
                self._repose()
        else:
            self.params[key] = values
            self.params.update()

    def set_colours(self, colours: np.ndarray | None) -> None:
        """Give the body's vertices other reflectances, linear RGB (n_vertices, 3) in [0, 1] (e.g. white
        to render the shading alone, :mod:`mitrack.score.photometric`); None restores the mesh's
        own colours. Only the values change: nothing recompiles."""
        import mitsuba as mi

        n = self.mesh.n_vertices
        colours = self.mesh.colours if colours is None else np.asarray(colours, float)
        if colours.shape != (n, 3):
            raise ValueError(f"Scene.set_colours(): expected shape ({n}, 3), got {colours.shape}")
        self.params[f"{self.BODY_KEY}.vertex_color"] = mi.Float(colours.astype(np.float32).ravel())
        self.params.update()

    def set_body_colours(self, colours: np.ndarray) -> None:
        """Make ``colours``, linear RGB (n_vertices, 3) in [0, 1], the body's own reflectances:
        rendered now and restored by ``set_colours(None)`` (the online colour update,
        :mod:`mitrack.track.colour_update`). The geometry is kept."""
        colours = np.asarray(colours, float)
        if colours.shape != (self.mesh.n_vertices, 3):
            raise ValueError(f"Scene.set_body_colours(): expected shape ({self.mesh.n_vertices}, 3), "
                             f"got {colours.shape}")  # fmt: skip
        self.mesh = replace(self.mesh, colours=colours)
        self.set_colours(None)

    def set_mesh(self, mesh: BodyMesh) -> None:
        """Replace the body's segment-local geometry by a mesh of the same topology.

        Only vertex positions and normals change (the body's shape, e.g.
        :mod:`mitrack.experimental.customise`), so nothing recompiles; the current pose is re-applied.
        """
        if (self.mesh is None or mesh.vertices.shape != self.mesh.vertices.shape
                or not np.array_equal(mesh.faces, self.mesh.faces)):  # fmt: skip
            raise ValueError("Scene.set_mesh(): the new mesh must have the body mesh's vertices and faces")
        self.mesh = mesh
        if self.pose is not None:
            self._repose()

    def _repose(self) -> None:
        """Pose the body again in its current pose (after its mesh or parameters changed)."""
        pose, self.pose = self.pose, None
        self.set_pose(pose, self.visible)

    # ------------------------------------------------------------------ posing
    def vertex_scale(self, segments=None) -> np.ndarray:
        """1 for vertices of visible segments, 0 for hidden ones, shape (N,)."""
        if segments is None:
            return np.ones(self.mesh.n_vertices)
        keep = np.zeros(len(self.body.segments), bool)
        keep[list(segments)] = True
        return keep[self.mesh.segment].astype(float)

    def world_vertices(self, q: np.ndarray, segments=None) -> np.ndarray:
        """Posed vertices (N, 3) in the lab frame; hidden segments collapse to their origin."""
        pts = self.mesh.vertices * self.vertex_scale(segments)[:, None]
        return self.kin.transform_points(q, pts, self.mesh.segment)

    def set_pose(self, q: np.ndarray, segments=None) -> None:
        """Pose the body (numpy path). ``segments``: indices to draw (None: all).

        The body already in that pose with those segments is left as it is: each update
        rebuilds the scene's BVH (the costliest part of an update). Whatever
        writes the mesh by other means sets ``pose`` to None (:meth:`set_pose_dr` does).
        """
        import mitsuba as mi

        q = np.asarray(q, float)
        visible = None if segments is None else tuple(segments)
        if self.pose is not None and visible == self.visible and np.array_equal(q, self.pose):
            return
        v = self.world_vertices(q, segments)
        n = self.kin.rotate_vectors(q, self.mesh.normals, self.mesh.segment)
        self.params[self.vertex_key] = mi.Float(v.astype(np.float32).ravel())
        self.params[self.normal_key] = mi.Float(n.astype(np.float32).ravel())
        self.params.update()
        self.pose, self.visible = q.copy(), visible

    def set_pose_dr(self, q_dr, segments=None) -> None:
        """Pose the body from a Dr.Jit ``Float64`` pose that may carry gradients."""
        import drjit as dr

        v = self.kin.transform_points_dr(q_dr, self.mesh.vertices, self.mesh.segment,
                                         self.vertex_scale(segments))  # fmt: skip
        n = self.kin.transform_points_dr(q_dr, self.mesh.normals, self.mesh.segment, directions=True)
        self.params[self.vertex_key] = dr.ravel(v)
        self.params[self.normal_key] = dr.ravel(n)
        self.params.update()
        self.pose, self.visible = None, None if segments is None else tuple(segments)

    def integrator(self, kind: str | None = None, max_depth: int | None = None):
        """A cached Mitsuba integrator (``path``, ``direct_projective``, ...)."""
        import mitsuba as mi

        kind = kind or self.spec.render.integrator
        depth = int(max_depth or self.spec.render.max_depth)
        key = (kind, depth)
        if key not in self._integrators:
            d = {"type": kind}
            if kind == "studio_projective":
                d = {"type": kind, "edge_spp": int(self.spec.render.edge_spp), **self._studio_props()}
            elif kind.startswith("studio"):
                d = {"type": "studio", "indirect": kind == "studio_indirect", **self._studio_props()}
            if kind in ("path", "prb", "prb_projective"):
                d["max_depth"] = depth
            if kind.endswith("_projective"):
                d["guiding"] = "none"
            self._integrators[key] = mi.load_dict(d)
        return self._integrators[key]

    def _studio_props(self) -> dict:
        """The ``studio`` integrators' light properties: the ambient level (and its colour, when
        not white) and the area lights' sampling grid (when the scene has any)."""
        d = {"ambient": float(self.spec.ambient)}
        if self.spec.ambient_colour is not None:
            d["ambient_rgb"] = [float(v) for v in self.spec.ambient_rgb]
        if self.spec.area_lights:
            d["area_grid"] = int(self.spec.render.area_grid)
        return d
