"""Scene files (``scenes/*.toml``) and the Mitsuba scene built from them.

A scene is the simulated copy of the recording environment: floor and walls with their
reflectance, a uniform ambient level, calibrated cameras (Pose2Sim/anipose ``Calib.toml``
keys) and spotlights. :class:`Scene` adds a posable body mesh and keeps the ``mi.traverse``
keys, so that a pose change is a vertex update (no JIT recompilation).

The file format is documented in ``docs/formats.md``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..body.kinematics import Kinematics
from ..body.mesh import BodyMesh, body_mesh
from ..body.model import BodyModel
from ..calibration.camera import Camera
from ..io.toml import InputError, Table, load_toml, resolve_path
from .lighting import Spotlight, white_balance_gains

INTEGRATORS = ("path", "direct", "prb", "direct_projective", "prb_projective", "studio", "studio_indirect",
               "studio_projective")


@dataclass(frozen=True)
class Surface:
    """A diffuse rectangle (floor or wall). Lab frame, metres."""

    name: str
    centre: np.ndarray
    normal: np.ndarray
    size: tuple[float, float]
    colour: np.ndarray


@dataclass(frozen=True)
class RenderSettings:
    """How images are rendered (defaults for every render call)."""

    scale: float = 0.25
    spp: int = 16
    max_depth: int = 3
    seed: int = 0
    integrator: str = "path"
    ad_integrator: str = "direct_projective"
    mesh: str = "normal"
    edge_spp: int = 0  # outline samples per pixel of studio_projective (0: the render's spp)


@dataclass(frozen=True)
class SceneSpec:
    """Everything a scene file says.

    Attributes
    ----------
    name : str
    cameras : list of Camera
        In file order (the order of every per-camera list in mitrack).
    exposures : ndarray, shape (n_cameras,)
        Linear gain per camera applied to rendered radiance.
    lamps : list of Spotlight
    surfaces : list of Surface
    ambient : float
        Radiance of a uniform, white environment (image units before exposure).
    white_balance_k : float or None
        Colour temperature the cameras are balanced for (None: no balance).
    render : RenderSettings
    path : Path or None
    """

    name: str
    cameras: list[Camera]
    exposures: np.ndarray
    lamps: list[Spotlight]
    surfaces: list[Surface]
    ambient: float = 0.0
    white_balance_k: float | None = None
    render: RenderSettings = field(default_factory=RenderSettings)
    path: Path | None = None
    description: str = ""

    def camera_index(self, name: str) -> int:
        for i, c in enumerate(self.cameras):
            if c.name == name:
                return i
        raise InputError(f"{self.path}: no camera named {name!r}")

    def with_render(self, **kw) -> "SceneSpec":
        """A copy with some render settings changed."""
        return replace(self, render=replace(self.render, **kw))

    def with_lamps(self, lamps: list[Spotlight]) -> "SceneSpec":
        return replace(self, lamps=list(lamps))

    def without_lamps(self) -> "SceneSpec":
        return replace(self, lamps=[])


def _surface(t: Table, default_name: str) -> Surface:
    t.check_keys(("name", "centre", "normal", "size", "colour"), ("centre", "normal", "size"))
    n = np.array(t.vec("normal", 3))
    if np.linalg.norm(n) < 1e-9:
        raise t.error("normal", "must not be zero")
    colour = np.array(t.vec("colour", 3, (0.5, 0.5, 0.5)))
    if np.any(colour < 0) or np.any(colour > 1):
        raise t.error("colour", f"reflectance must lie in [0, 1], got {colour.tolist()}")
    size = t.vec("size", 2, positive=True)
    return Surface(t.str("name", default=default_name), np.array(t.vec("centre", 3)),
                   n / np.linalg.norm(n), (size[0], size[1]), colour)  # fmt: skip


def load_scene(path: str | os.PathLike) -> SceneSpec:
    """Read and validate a scene file (see ``docs/formats.md``).

    Raises
    ------
    InputError
        Naming the file and field, e.g. an unknown key or a camera rotation that is not a
        rotation matrix.
    """
    path = resolve_path(path)
    top = Table(load_toml(path), path)
    top.check_keys(("scene", "environment", "render", "camera", "lamp"), ("scene", "camera"))
    head = top.sub("scene")
    head.check_keys(("name", "description", "white_balance_k"), ("name",))
    env = top.sub("environment", required=False)
    env.check_keys(("ambient", "floor", "wall"))
    surfaces = []
    if env.has("floor"):
        f = env.sub("floor")
        f.check_keys(("height", "size", "centre", "colour"))
        cx, cy = f.vec("centre", 2, (0.0, 0.0))
        floor = Table(
            {"name": "floor", "centre": [cx, cy, f.num("height", 0.0)], "normal": [0, 0, 1],
             "size": list(f.vec("size", 2, (20.0, 20.0))),
             "colour": list(f.vec("colour", 3, (0.4, 0.4, 0.4)))},
            f.file, f.where,
        )  # fmt: skip
        surfaces.append(_surface(floor, "floor"))
    for i, w in enumerate(env.subs("wall")):
        surfaces.append(_surface(w, f"wall{i}"))
    r = top.sub("render", required=False)
    r.check_keys(("scale", "spp", "max_depth", "seed", "integrator", "ad_integrator", "mesh", "edge_spp"))
    d = RenderSettings()
    settings = RenderSettings(
        scale=r.num("scale", d.scale, positive=True, maximum=4.0),
        spp=r.int("spp", d.spp, minimum=1),
        max_depth=r.int("max_depth", d.max_depth, minimum=1),
        seed=r.int("seed", d.seed, minimum=0),
        integrator=r.str("integrator", d.integrator, choices=INTEGRATORS),
        ad_integrator=r.str("ad_integrator", d.ad_integrator, choices=INTEGRATORS),
        mesh=r.str("mesh", d.mesh, choices=("coarse", "normal", "fine")),
        edge_spp=r.int("edge_spp", d.edge_spp, minimum=0),
    )
    cameras, exposures = [], []
    for t in top.subs("camera"):
        ct = Table({k: v for k, v in t.data.items() if k != "exposure"}, t.file, t.where)
        ct.check_keys(("name", "size", "matrix", "distortions", "rotation", "translation",
                       "fisheye"), ("name", "size", "matrix", "rotation", "translation"))  # fmt: skip
        cam = Camera.from_table(ct)
        if cam.render_problem():  # refused now, not when the sensor is built after writing began
            raise ct.error(*cam.render_problem())
        if any(c.name == cam.name for c in cameras):
            raise t.error("name", f"duplicate camera {cam.name!r}")
        cameras.append(cam)
        exposures.append(t.num("exposure", 1.0, positive=True))
    if not cameras:
        raise top.error("camera", "a scene needs at least one [[camera]]")
    lamps = []
    for t in top.subs("lamp"):
        t.check_keys(("name", "position", "target", "power_w", "colour_temperature_k",
                      "cutoff_deg", "beam_deg", "efficacy_lm_per_w"), ("position", "target"))  # fmt: skip
        lamp = Spotlight(
            t.str("name", default=f"lamp{len(lamps)}"),
            np.array(t.vec("position", 3)),
            np.array(t.vec("target", 3)),
            t.num("power_w", 2000.0, minimum=0.0),
            t.num("colour_temperature_k", 3200.0, minimum=1000.0, maximum=25000.0),
            t.num("cutoff_deg", 35.0, positive=True, maximum=89.0),
            t.num("beam_deg", 25.0, positive=True, maximum=89.0),
            t.num("efficacy_lm_per_w", 27.0, positive=True),
        )
        if lamp.beam_deg > lamp.cutoff_deg:
            raise t.error("beam_deg", f"must not exceed cutoff_deg ({lamp.beam_deg} > {lamp.cutoff_deg})")
        if np.linalg.norm(lamp.target - lamp.position) < 1e-6:
            raise t.error("target", "lamp target equals its position")
        lamps.append(lamp)
    wb = head.num("white_balance_k", minimum=1000.0) if head.has("white_balance_k") else None
    return SceneSpec(
        head.str("name"), cameras, np.array(exposures), lamps, surfaces,
        env.num("ambient", 0.0, minimum=0.0), wb, settings, Path(path),
        head.str("description", default=""),
    )  # fmt: skip


# ---------------------------------------------------------------------------- Mitsuba
def _surface_dict(s: Surface) -> dict:
    import mitsuba as mi

    up = np.array([0, 0, 1.0]) if abs(s.normal[2]) < 0.9 else np.array([1.0, 0, 0])
    T = mi.ScalarTransform4f().look_at(
        origin=s.centre.tolist(), target=(s.centre + s.normal).tolist(), up=up.tolist()
    ) @ mi.ScalarTransform4f().scale([s.size[0] / 2, s.size[1] / 2, 1.0])
    return {
        "type": "rectangle",
        "to_world": T,
        "bsdf": {"type": "twosided", "material": {"type": "diffuse",
                                                  "reflectance": {"type": "rgb", "value": s.colour.tolist()}}},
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
        self.gains = np.array([e * white_balance_gains(spec.white_balance_k) for e in spec.exposures])
        d: dict = {"type": "scene"}
        for s in spec.surfaces:
            d[s.name] = _surface_dict(s)
        for lamp in spec.lamps:
            d[f"lamp_{lamp.name}"] = lamp.mitsuba_emitter()
        if spec.ambient > 0:
            d["ambient"] = {"type": "constant", "radiance": {"type": "rgb", "value": [spec.ambient] * 3}}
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
                d = {"type": kind, "ambient": float(self.spec.ambient), "edge_spp": int(self.spec.render.edge_spp)}
            elif kind.startswith("studio"):
                d = {"type": "studio", "ambient": float(self.spec.ambient),
                     "indirect": kind == "studio_indirect"}  # fmt: skip
            if kind in ("path", "prb", "prb_projective"):
                d["max_depth"] = depth
            if kind.endswith("_projective"):
                d["guiding"] = "none"
            self._integrators[key] = mi.load_dict(d)
        return self._integrators[key]
