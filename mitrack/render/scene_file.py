"""Scene files (``scenes/*.toml``): the recording environment as a :class:`SceneSpec`.

:func:`load_scene` reads and validates a scene file (format: ``docs/formats.md``): floor and
walls, the ambient light (grey or coloured), the render settings, the calibrated cameras (with
per-channel gains) and the room lights: spotlights and rectangular area lights.
:mod:`mitrack.render.scene` builds the Mitsuba scene from the result (and re-exports these
names).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..calibration.camera import Camera
from ..io.toml import InputError, Table, load_toml, resolve_path
from .lighting import AreaLight, Spotlight, blackbody_rgb

INTEGRATORS = ("path", "direct", "prb", "direct_projective", "prb_projective", "studio", "studio_indirect",
               "studio_projective")  # fmt: skip
LUMINANCE = (0.2126, 0.7152, 0.0722)  # Y of linear Rec.709/sRGB primaries
DEFAULT_PANEL_K = 5600.0  # colour temperature of an area light without colour (K): a daylight LED panel
DEFAULT_PANEL_EFFICACY = 100.0  # luminous efficacy of an LED panel (lm/W)


@dataclass(frozen=True)
class Surface:
    """A diffuse rectangle (floor or wall). Lab frame, metres.

    ``texture``: an image file (absolute path) whose pixels, decoded from sRGB, are the
    reflectance across the rectangle instead of the uniform ``colour`` (a photographed
    floor mat, a cluttered wall); its first image axis runs along ``size[0]``.
    """

    name: str
    centre: np.ndarray
    normal: np.ndarray
    size: tuple[float, float]
    colour: np.ndarray
    texture: str | None = None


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
    area_grid: int = 2  # the studio integrators sample each area light at area_grid^2 points per hit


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
        Luminance of a uniform environment (image units before exposure).
    white_balance_k : float or None
        Colour temperature the cameras are balanced for (None: no balance).
    render : RenderSettings
    path : Path or None
    description : str
    area_lights : list of AreaLight
    ambient_colour : ndarray, shape (3,), or None
        Linear RGB colour of the ambient light with Y = 1; None: white (1, 1, 1).
    channel_gains : ndarray, shape (n_cameras, 3), or None
        Per-camera, per-channel gains on top of ``exposures`` and the white balance (a fitted
        white balance, :mod:`mitrack.score.photometric`); None: ones.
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
    area_lights: list[AreaLight] = field(default_factory=list)
    ambient_colour: np.ndarray | None = None
    channel_gains: np.ndarray | None = None

    @property
    def ambient_rgb(self) -> np.ndarray:
        """Ambient radiance per channel (image units before exposure), shape (3,)."""
        colour = np.ones(3) if self.ambient_colour is None else np.asarray(self.ambient_colour, float)
        return self.ambient * colour

    @property
    def camera_gains(self) -> np.ndarray:
        """Per-channel gain of every camera: exposure x white balance x channel gains, (n_cameras, 3)."""
        from .lighting import white_balance_gains

        gains = np.array([e * white_balance_gains(self.white_balance_k) for e in self.exposures])
        return gains if self.channel_gains is None else gains * np.asarray(self.channel_gains, float)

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

    def with_channel_gains(self, gains) -> "SceneSpec":
        """A copy whose cameras' per-channel gains are ``gains`` (n_cameras, 3)."""
        gains = np.asarray(gains, float)
        if gains.shape != (len(self.cameras), 3) or not np.all(np.isfinite(gains)) or np.any(gains <= 0):
            raise ValueError(f"SceneSpec.with_channel_gains(): need ({len(self.cameras)}, 3) positive gains, "
                             f"got shape {gains.shape}")  # fmt: skip
        return replace(self, channel_gains=gains.copy())


def _surface(t: Table, default_name: str) -> Surface:
    t.check_keys(("name", "centre", "normal", "size", "colour", "texture"), ("centre", "normal", "size"))
    n = np.array(t.vec("normal", 3))
    if np.linalg.norm(n) < 1e-9:
        raise t.error("normal", "must not be zero")
    colour = np.array(t.vec("colour", 3, (0.5, 0.5, 0.5)))
    if np.any(colour < 0) or np.any(colour > 1):
        raise t.error("colour", f"reflectance must lie in [0, 1], got {colour.tolist()}")
    size = t.vec("size", 2, positive=True)
    texture = None
    if t.has("texture"):
        if t.has("colour"):
            raise t.error("texture", "give a colour or a texture, not both")
        texture = resolve_path(t.str("texture"), t.file)
        if texture.suffix.lower() not in (".png", ".jpg", ".jpeg", ".exr"):
            raise t.error("texture", f"{texture}: not a PNG, JPEG or EXR image")
        if not texture.is_file():
            raise t.error("texture", f"{texture}: no such file")
        texture = str(texture.resolve())
    return Surface(t.str("name", default=default_name), np.array(t.vec("centre", 3)),
                   n / np.linalg.norm(n), (size[0], size[1]), colour, texture)  # fmt: skip


def _read_surfaces(env: Table) -> list[Surface]:
    """The floor (``[environment.floor]``, a horizontal rectangle) and the ``[[environment.wall]]`` tables."""
    surfaces = []
    if env.has("floor"):
        f = env.sub("floor")
        f.check_keys(("height", "size", "centre", "colour", "texture"))
        cx, cy = f.vec("centre", 2, (0.0, 0.0))
        floor = Table(
            {"name": "floor", "centre": [cx, cy, f.num("height", 0.0)], "normal": [0, 0, 1],
             "size": list(f.vec("size", 2, (20.0, 20.0))),
             **({"texture": f.get("texture")} if f.has("texture") else
                {"colour": list(f.vec("colour", 3, (0.4, 0.4, 0.4)))})},
            f.file, f.where,
        )  # fmt: skip
        surfaces.append(_surface(floor, "floor"))
    for i, w in enumerate(env.subs("wall")):
        surfaces.append(_surface(w, f"wall{i}"))
    return surfaces


def _read_render(top: Table) -> RenderSettings:
    """The ``[render]`` table; a missing key keeps the :class:`RenderSettings` default."""
    r = top.sub("render", required=False)
    r.check_keys(("scale", "spp", "max_depth", "seed", "integrator", "ad_integrator", "mesh", "edge_spp",
                  "area_grid"))  # fmt: skip
    d = RenderSettings()
    return RenderSettings(
        scale=r.num("scale", d.scale, positive=True, maximum=4.0),
        spp=r.int("spp", d.spp, minimum=1),
        max_depth=r.int("max_depth", d.max_depth, minimum=1),
        seed=r.int("seed", d.seed, minimum=0),
        integrator=r.str("integrator", d.integrator, choices=INTEGRATORS),
        ad_integrator=r.str("ad_integrator", d.ad_integrator, choices=INTEGRATORS),
        mesh=r.str("mesh", d.mesh, choices=("coarse", "normal", "fine")),
        edge_spp=r.int("edge_spp", d.edge_spp, minimum=0),
        area_grid=r.int("area_grid", d.area_grid, minimum=1),
    )


def _read_cameras(top: Table) -> tuple[list[Camera], list[float], np.ndarray | None]:
    """The ``[[camera]]`` tables: cameras (unique names, renderable), their exposures (linear gains)
    and their per-channel gains (None when no camera has ``channel_gains``)."""
    cameras, exposures, channel = [], [], []
    for t in top.subs("camera"):
        ct = Table({k: v for k, v in t.data.items() if k not in ("exposure", "channel_gains")}, t.file, t.where)
        ct.check_keys(("name", "size", "matrix", "distortions", "rotation", "translation",
                       "fisheye"), ("name", "size", "matrix", "rotation", "translation"))  # fmt: skip
        cam = Camera.from_table(ct)
        if cam.render_problem():  # refused now, not when the sensor is built after writing began
            raise ct.error(*cam.render_problem())
        if any(c.name == cam.name for c in cameras):
            raise t.error("name", f"duplicate camera {cam.name!r}")
        cameras.append(cam)
        exposures.append(t.num("exposure", 1.0, positive=True))
        channel.append(t.vec("channel_gains", 3, (1.0, 1.0, 1.0), positive=True) if t.has("channel_gains") else None)
    if not cameras:
        raise top.error("camera", "a scene needs at least one [[camera]]")
    if all(c is None for c in channel):
        return cameras, exposures, None
    return cameras, exposures, np.array([(1.0, 1.0, 1.0) if c is None else c for c in channel])


def _read_lamps(top: Table) -> list[Spotlight]:
    """The ``[[lamp]]`` tables (positions in m, lab frame; power W; angles deg)."""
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
    return lamps


def _light_colour(t: Table, default_k: float) -> np.ndarray:
    """A light's linear RGB colour with Y = 1: ``colour_temperature_k`` (default ``default_k``)
    through :func:`blackbody_rgb`, or ``colour`` (linear RGB, scaled to Y = 1); not both."""
    if t.has("colour") and t.has("colour_temperature_k"):
        raise t.error("colour", "give colour or colour_temperature_k, not both")
    if t.has("colour"):
        rgb = np.array(t.vec("colour", 3))
        y = float(np.dot(LUMINANCE, rgb))
        if np.any(rgb < 0) or y <= 0:
            raise t.error("colour", f"must be non-negative with a positive luminance, got {rgb.tolist()}")
        return rgb / y
    return np.array(blackbody_rgb(t.num("colour_temperature_k", default_k, minimum=1000.0, maximum=25000.0)))


def _read_area_lights(top: Table) -> list[AreaLight]:
    """The ``[[area_light]]`` tables (centre m, lab frame; size m; power W or radiance)."""
    lights = []
    for t in top.subs("area_light"):
        t.check_keys(("name", "centre", "normal", "axis", "size", "power_w", "efficacy_lm_per_w", "radiance",
                      "colour", "colour_temperature_k"), ("centre", "size"))  # fmt: skip
        n = np.array(t.vec("normal", 3, (0.0, 0.0, -1.0)))
        if np.linalg.norm(n) < 1e-9:
            raise t.error("normal", "must not be zero")
        n = n / np.linalg.norm(n)
        a = np.array(t.vec("axis", 3, (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0)))
        a = a - np.dot(a, n) * n
        if np.linalg.norm(a) < 1e-6:
            raise t.error("axis", "must not be parallel to the normal")
        size = t.vec("size", 2, positive=True)
        if t.has("power_w") == t.has("radiance"):
            raise t.error("power_w", "give exactly one of power_w and radiance")
        if t.has("radiance"):
            radiance = t.num("radiance", minimum=0.0)
        else:
            eff = t.num("efficacy_lm_per_w", DEFAULT_PANEL_EFFICACY, positive=True)
            radiance = AreaLight.radiance_of_power(t.num("power_w", minimum=0.0), size, eff)
        lights.append(AreaLight(t.str("name", default=f"panel{len(lights)}"), np.array(t.vec("centre", 3)), n,
                                a / np.linalg.norm(a), (size[0], size[1]), radiance,
                                _light_colour(t, DEFAULT_PANEL_K)))  # fmt: skip
    return lights


def _read_ambient(env: Table) -> tuple[float, np.ndarray | None]:
    """``environment.ambient``: a float (white, as always) or ``[r, g, b]`` linear radiance, and
    ``ambient_colour_temperature_k`` tinting a float. Returns the luminance and the colour
    (Y = 1; None for white)."""
    value = env.get("ambient", 0.0)
    k = env.num("ambient_colour_temperature_k", minimum=1000.0, maximum=25000.0) \
        if env.has("ambient_colour_temperature_k") else None  # fmt: skip
    if isinstance(value, list):
        if k is not None:
            raise env.error("ambient_colour_temperature_k", "only tints a scalar ambient, not [r, g, b]")
        rgb = np.array(env.vec("ambient", 3))
        if np.any(rgb < 0):
            raise env.error("ambient", f"must not be negative, got {rgb.tolist()}")
        y = float(np.dot(LUMINANCE, rgb))
        return (y, rgb / y) if y > 0 else (0.0, None)
    level = env.num("ambient", 0.0, minimum=0.0)
    return level, None if k is None else np.array(blackbody_rgb(k))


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
    top.check_keys(("scene", "environment", "render", "camera", "lamp", "area_light"), ("scene", "camera"))
    head = top.sub("scene")
    head.check_keys(("name", "description", "white_balance_k"), ("name",))
    env = top.sub("environment", required=False)
    env.check_keys(("ambient", "ambient_colour_temperature_k", "floor", "wall"))
    surfaces = _read_surfaces(env)
    settings = _read_render(top)
    cameras, exposures, channel_gains = _read_cameras(top)
    lamps = _read_lamps(top)
    ambient, ambient_colour = _read_ambient(env)
    wb = head.num("white_balance_k", minimum=1000.0) if head.has("white_balance_k") else None
    return SceneSpec(
        head.str("name"), cameras, np.array(exposures), lamps, surfaces,
        ambient, wb, settings, Path(path), head.str("description", default=""),
        _read_area_lights(top), ambient_colour, channel_gains,
    )  # fmt: skip


def write_channel_gains(path: str | os.PathLike, gains, out: str | os.PathLike) -> Path:
    """Write the scene file ``path`` to ``out`` with every camera's ``channel_gains``
    multiplied by ``gains`` (n_cameras, 3, in file order), e.g. those fitted by
    :func:`mitrack.score.photometric.fit_photometry`. The file's comments are not kept."""
    import tomli_w

    from ..io.files import atomic_write_text

    path = resolve_path(path)
    doc = load_toml(path)
    cams = doc.get("camera", [])
    gains = np.asarray(gains, float)
    if gains.shape != (len(cams), 3) or not np.all(np.isfinite(gains)) or np.any(gains <= 0):
        raise ValueError(f"write_channel_gains(): {path} has {len(cams)} cameras; need ({len(cams)}, 3) "
                         f"positive gains, got shape {gains.shape}")  # fmt: skip
    for cam, g in zip(cams, gains):
        old = np.asarray(cam.get("channel_gains", [1.0, 1.0, 1.0]), float)
        cam["channel_gains"] = [round(float(v), 6) for v in old * g]
    header = f"# Written by mitrack colours from {Path(path).as_posix()}: channel_gains fitted to images.\n"
    out = Path(out)
    atomic_write_text(out, header + tomli_w.dumps(doc))
    return out
