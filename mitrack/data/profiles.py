"""Building blocks of a synthetic aerial movement: key-value profiles and the flight spec.

A :class:`Profile` is the time history of one variable through key values (display units:
metres or degrees) with smooth transitions; a :class:`FlightSpec` gathers the profiles, the
frame count and rate, and the mass centre's take-off state that
:func:`mitrack.data.motion.generate` turns into a motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

SHAPES = ("minjerk", "cosine", "linear")
TRANSLATIONS = ("pelvis_ap", "pelvis_lateral", "pelvis_vertical")


def _blend(s: np.ndarray, shape: str) -> np.ndarray:
    """Transition from 0 to 1 over ``s`` in [0, 1] (zero end velocity unless linear)."""
    if shape == "minjerk":
        return s**3 * (10 - 15 * s + 6 * s**2)
    if shape == "cosine":
        return 0.5 - 0.5 * np.cos(np.pi * s)
    return s


@dataclass(frozen=True)
class Profile:
    """Time history of one variable through key values.

    Attributes
    ----------
    keys : tuple of (phase, value)
        ``phase`` is the fraction of the motion's duration in [0, 1], strictly increasing;
        ``value`` is in display units (metres or degrees). Before the first key and after
        the last the value is held.
    shape : str
        Transition between consecutive keys: ``minjerk`` (quintic, zero velocity and
        acceleration at the keys), ``cosine`` (raised cosine) or ``linear``.
    """

    keys: tuple
    shape: str = "minjerk"

    def __post_init__(self):
        keys = tuple((float(u), float(v)) for u, v in self.keys)
        if not keys:
            raise ValueError("Profile(): needs at least one key")
        u = np.array([k[0] for k in keys])
        if np.any(u < 0) or np.any(u > 1) or np.any(np.diff(u) <= 0):
            raise ValueError(f"Profile(): phases must increase within [0, 1], got {u.tolist()}")
        if self.shape not in SHAPES:
            raise ValueError(f"Profile(): shape must be one of {SHAPES}, got {self.shape!r}")
        object.__setattr__(self, "keys", keys)

    def __call__(self, phase) -> np.ndarray:
        """Values (display units) at ``phase`` (array, fractions of the duration)."""
        u = np.atleast_1d(np.asarray(phase, float))
        ku = np.array([k[0] for k in self.keys])
        kv = np.array([k[1] for k in self.keys])
        out = np.full(u.shape, kv[0])
        for i in range(len(ku) - 1):
            s = np.clip((u - ku[i]) / (ku[i + 1] - ku[i]), 0.0, 1.0)
            out = np.where(u >= ku[i], kv[i] + (kv[i + 1] - kv[i]) * _blend(s, self.shape), out)
        return out


def ramp(u0: float, u1: float, v0: float, v1: float, shape: str = "minjerk") -> Profile:
    """A single transition from ``v0`` at phase ``u0`` to ``v1`` at phase ``u1``."""
    return Profile(((u0, v0), (u1, v1)), shape)


@dataclass(frozen=True)
class FlightSpec:
    """A configurable aerial movement.

    Attributes
    ----------
    name : str
    n_frames : int
        Frames from take-off (frame 0) to the last, evenly spaced in time.
    fps : float
        Frames per second (replaced when ``pelvis_ranges`` sets the vertical range).
    profiles : mapping of str to Profile
        Orientation and joint angles (degrees) by variable name; others stay 0.
    com_start : tuple of float, shape (3,)
        Mass-centre position at frame 0, lab frame, metres.
    velocity : tuple of float or None, shape (3,)
        Mass-centre velocity at frame 0 (m/s). A ``None`` vertical entry means a symmetric
        flight (the mass centre lands at its take-off height at the last frame).
    pelvis_ranges : mapping of str to float
        Target ``max - min`` over the frames (metres) of ``pelvis_ap`` (solves the A-P
        velocity), ``pelvis_lateral`` (the lateral velocity) and ``pelvis_vertical`` (the
        flight time of a symmetric flight, hence ``fps``).
    centre_xy : tuple of float or None
        When given, ``com_start`` x and y are shifted so that the pelvis path's A-P and
        lateral mid-range lie here (metres), e.g. the middle of the cameras' views.
    description : str
    """

    name: str
    n_frames: int
    fps: float
    profiles: Mapping[str, Profile]
    com_start: tuple = (0.0, 0.0, 1.2)
    velocity: tuple = (0.0, 0.0, None)
    pelvis_ranges: Mapping[str, float] = field(default_factory=dict)
    centre_xy: tuple | None = (0.5, 0.0)
    description: str = ""
