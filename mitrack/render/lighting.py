"""Room lights: studio lamps as Mitsuba ``spot`` emitters with physical intensity and
tungsten colour, and ceiling panels as ``rectangle`` shapes with an ``area`` emitter.

Conversion from electrical power to Mitsuba's radiant intensity
-------------------------------------------------------------
Mitsuba's ``spot`` takes ``intensity`` I, the radiant intensity on the beam axis (W/sr),
constant out to ``beam_width`` and falling linearly to zero at ``cutoff_angle``. A lamp of
electrical power P (W) and luminous efficacy eta (lm/W; a 3200 K tungsten-halogen lamp gives
about 27 lm/W, see ``docs/conventions.md``) emits the luminous flux ``Phi = eta * P``. The
reflector puts that flux into the cone; with the cone treated as uniform out to its
``beam`` angle theta_b plus half of the fall-off ring (the flux under a linear ramp)::

    Omega = 2 pi (1 - cos theta_eff),  theta_eff = (theta_b + theta_c) / 2
    I_v = Phi / Omega                  (candela, lm/sr)

mitrack's linear RGB images are in "photometric watts": a value of 1 is the radiance of
683 cd/m^2, so the RGB intensity given to Mitsuba is ``I_v / 683 * rgb`` where ``rgb`` is the
lamp's colour with luminance Y = 1. A white Lambertian surface (reflectance 1) at distance
d on the beam axis facing the lamp then has radiance ``I / (pi d^2)`` in those units. The
cameras' ``exposure`` (a gain per camera) maps radiance to image values, and absorbs the
unknown reflector and lens losses of a real studio.

Area lights (ceiling panels)
----------------------------
A panel of area A (m^2) is a one-sided Lambertian emitter of uniform radiance L. Its flux
is ``Phi = pi L A``, so a panel of electrical power P and efficacy eta has the radiance
``L = eta P / (683 pi A) * rgb`` in the same photometric units, ``rgb`` its colour with
Y = 1 (from a colour temperature through :func:`blackbody_rgb`, or given). The panel emits
on the side its ``normal`` points to (down for a ceiling panel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

LUMENS_PER_WATT_555NM = 683.0


@lru_cache(maxsize=64)
def blackbody_rgb(temperature_k: float) -> tuple[float, float, float]:
    """Linear sRGB colour of a blackbody of ``temperature_k`` K, luminance Y = 1.

    Uses colour-science: spectral distribution -> CIE 1931 XYZ -> linear sRGB (D65).
    3200 K gives about (1.0, 0.52, 0.19) before the luminance normalisation.
    """
    import colour

    sd = colour.sd_blackbody(float(temperature_k))
    XYZ = colour.sd_to_XYZ(sd)
    XYZ = XYZ / XYZ[1]
    rgb = colour.XYZ_to_sRGB(XYZ, apply_cctf_encoding=False)
    rgb = np.clip(rgb, 0.0, None)
    Y = float(np.dot([0.2126, 0.7152, 0.0722], rgb))
    return tuple(float(v) for v in rgb / Y)


@dataclass(frozen=True)
class Spotlight:
    """A studio spotlight.

    Attributes
    ----------
    name : str
    position : ndarray, shape (3,)
        Lamp centre in the lab frame (metres).
    target : ndarray, shape (3,)
        Aim point in the lab frame (metres).
    power_w : float
        Electrical power (W).
    colour_temperature_k : float
        Correlated colour temperature (K), e.g. 3200 for tungsten-halogen.
    cutoff_deg, beam_deg : float
        Half-angles of the cone's edge and of its full-intensity core (degrees).
    efficacy_lm_per_w : float
        Luminous efficacy (lm/W) of lamp plus reflector.
    """

    name: str
    position: np.ndarray
    target: np.ndarray
    power_w: float = 2000.0
    colour_temperature_k: float = 3200.0
    cutoff_deg: float = 35.0
    beam_deg: float = 25.0
    efficacy_lm_per_w: float = 27.0

    @property
    def luminous_intensity_cd(self) -> float:
        """Luminous intensity on the beam axis (cd)."""
        theta = math.radians(0.5 * (self.beam_deg + self.cutoff_deg))
        omega = 2 * math.pi * (1 - math.cos(theta))
        return self.efficacy_lm_per_w * self.power_w / omega

    @property
    def rgb_intensity(self) -> np.ndarray:
        """Mitsuba RGB radiant intensity on the axis (photometric W/sr), shape (3,)."""
        rgb = np.array(blackbody_rgb(self.colour_temperature_k))
        return self.luminous_intensity_cd / LUMENS_PER_WATT_555NM * rgb

    def intensity_towards(self, point: np.ndarray) -> float:
        """Relative beam profile (0..1) towards a lab point (linear fall-off as Mitsuba)."""
        axis = self.target - self.position
        d = np.asarray(point, float) - self.position
        cosang = np.dot(axis, d) / (np.linalg.norm(axis) * np.linalg.norm(d))
        ang = math.degrees(math.acos(np.clip(cosang, -1, 1)))
        if ang <= self.beam_deg:
            return 1.0
        if ang >= self.cutoff_deg:
            return 0.0
        return (self.cutoff_deg - ang) / (self.cutoff_deg - self.beam_deg)

    def mitsuba_emitter(self) -> dict:
        """Mitsuba ``spot`` emitter dictionary."""
        import mitsuba as mi

        up = np.array([0.0, 0.0, 1.0])
        axis = self.target - self.position
        if np.linalg.norm(np.cross(axis, up)) < 1e-6 * np.linalg.norm(axis):
            up = np.array([1.0, 0.0, 0.0])  # lamp pointing straight down or up
        return {
            "type": "spot",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=self.position.tolist(), target=self.target.tolist(), up=up.tolist()
            ),
            "intensity": {"type": "rgb", "value": self.rgb_intensity.tolist()},
            "cutoff_angle": float(self.cutoff_deg),
            "beam_width": float(self.beam_deg),
        }


def white_balance_gains(temperature_k: float | None) -> np.ndarray:
    """Per-channel gains (3,) that render a blackbody of ``temperature_k`` neutral.

    ``None`` gives no correction (ones). The green channel is kept at 1.
    """
    if temperature_k is None:
        return np.ones(3)
    rgb = np.array(blackbody_rgb(float(temperature_k)))
    return rgb[1] / rgb


def rectangle_to_world(centre, normal, up, size):
    """``to_world`` of a Mitsuba ``rectangle`` ([-1, 1]^2, normal +z) of ``size`` (metres) centred
    at ``centre`` facing ``normal``; local y lies along ``up`` (made perpendicular), local x
    along ``up x normal``."""
    import mitsuba as mi

    centre, normal = np.asarray(centre, float), np.asarray(normal, float)
    return mi.ScalarTransform4f().look_at(
        origin=centre.tolist(), target=(centre + normal).tolist(), up=np.asarray(up, float).tolist()
    ) @ mi.ScalarTransform4f().scale([size[0] / 2, size[1] / 2, 1.0])


@dataclass(frozen=True)
class AreaLight:
    """A rectangular area light (a ceiling panel), emitting on the side of its normal.

    Attributes
    ----------
    name : str
    centre : ndarray, shape (3,)
        Panel centre in the lab frame (metres).
    normal : ndarray, shape (3,)
        Unit normal, the direction the panel emits towards (lab frame).
    axis : ndarray, shape (3,)
        Unit vector along the panel's first side (``size[0]``), perpendicular to ``normal``.
    size : tuple of float
        Side lengths (metres) along ``axis`` and along ``normal x axis``.
    radiance : float
        Luminance of the panel in image units (photometric W / (sr m^2)); the emitted RGB
        radiance is ``radiance * rgb``.
    rgb : ndarray, shape (3,)
        Linear sRGB colour with luminance Y = 1.
    """

    name: str
    centre: np.ndarray
    normal: np.ndarray
    axis: np.ndarray
    size: tuple[float, float]
    radiance: float
    rgb: np.ndarray

    @staticmethod
    def radiance_of_power(power_w: float, size, efficacy_lm_per_w: float) -> float:
        """Luminance (photometric W / (sr m^2)) of a Lambertian panel of ``power_w`` W and
        ``efficacy_lm_per_w`` lm/W spread over ``size`` (metres): ``eta P / (683 pi A)``."""
        area = float(size[0]) * float(size[1])
        return efficacy_lm_per_w * power_w / (LUMENS_PER_WATT_555NM * math.pi * area)

    @property
    def area_m2(self) -> float:
        """Panel area (m^2)."""
        return float(self.size[0]) * float(self.size[1])

    @property
    def rgb_radiance(self) -> np.ndarray:
        """Emitted RGB radiance (photometric W / (sr m^2)), shape (3,)."""
        return self.radiance * np.asarray(self.rgb, float)

    def mitsuba_shape(self) -> dict:
        """Mitsuba ``rectangle`` with an ``area`` emitter and a black diffuse BSDF.

        The rectangle's local x axis is ``axis``, its local z (the emitting side) ``normal``.
        """
        up = np.cross(self.normal, self.axis)  # look_at's local x is up x dir = axis
        return {
            "type": "rectangle",
            "to_world": rectangle_to_world(self.centre, self.normal, up, self.size),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}},
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": self.rgb_radiance.tolist()}},
        }
