"""Airborne phases: the whole-body mass centre follows a parabola under gravity.

In flight no external force but gravity acts (air resistance is negligible at these
speeds), so the mass centre moves with constant horizontal velocity and a vertical
acceleration of ``-g`` (Yeadon 1990, *The simulation of aerial movement*). Two uses:

* :func:`extrapolate_flight`: start estimates of the tracker, the mass centre put on the
  parabola through the previous two fields;
* :func:`fit_flight`: after tracking, the parabola that best fits the tracked mass centres
  (least squares, ``g`` known), and the poses translated onto it (``track-flight.csv``).
  Its residuals are a check of the tracking: they should be a few millimetres.

Positions in metres, times in seconds, lab frame (z up).
"""

from __future__ import annotations

import numpy as np

from ..body.kinematics import G, Kinematics
from ..optimise import extrapolate


def _shift(kin: Kinematics, q: np.ndarray, shift: np.ndarray, translations) -> None:
    """Move the body by ``shift`` (3,) m through its translation variables, in place."""
    for i in translations:
        v = kin.body.variables.variables[int(i)]
        if v.kind != "translation":
            raise ValueError(f"flight: variable {v.name!r} is not a translation")
        q[int(i)] += float(np.dot(v.axis, shift))


def extrapolate_flight(kin: Kinematics, prev2: np.ndarray, prev1: np.ndarray, dt: float,
                       translations) -> np.ndarray:  # fmt: skip
    """Start pose of a field in flight: the mass centre extrapolated under gravity.

    Every variable is extrapolated linearly (``2 * prev1 - prev2``, as in
    :func:`mitrack.optimise.start.extrapolate`), then the body is translated so that its mass
    centre lies on the parabola through the two previous mass centres::

        c = 2 c1 - c2 - (0, 0, g dt^2)

    which is exact for an airborne body (no external force but gravity). The linear
    extrapolation alone puts the pelvis ``g dt^2`` too high (53 mm at 13.6 frames/s,
    3.9 mm at 50 fields/s).

    Parameters
    ----------
    kin : Kinematics
        Of a body with segment masses.
    prev2, prev1 : ndarray, shape (n,)
        Results of the fields two and one before, internal units.
    dt : float
        Time between consecutive fields, s (equal spacing).
    translations : sequence of int
        Indices of the translation variables that may move (the tracked ones); their lab
        axes carry the correction (projected on each axis).

    Returns
    -------
    ndarray, shape (n,)
    """
    q = extrapolate(prev2, prev1)
    want = 2.0 * kin.mass_centre(prev1) - kin.mass_centre(prev2) - np.array([0.0, 0.0, G * dt**2])
    _shift(kin, q, want - kin.mass_centre(q), translations)
    return q


def fit_flight(kin: Kinematics, poses: np.ndarray, times: np.ndarray, translations):
    """Translate tracked poses so that their mass centres lie on one flight parabola.

    Parameters
    ----------
    kin : Kinematics
        Of a body with segment masses.
    poses : ndarray, shape (F, n)
        Tracked poses of the flight fields, internal units (F >= 3).
    times : ndarray, shape (F,)
        Their times, s.
    translations : sequence of int
        Translation variables that carry the correction (the tracked ones).

    Returns
    -------
    poses : ndarray, shape (F, n)
        The poses moved onto the parabola (angles unchanged).
    residual_rms : ndarray, shape (3,)
        RMS distance (m) of the tracked mass centres from the fitted parabola, per lab axis.

    Notes
    -----
    Per lab axis the mass centre is fitted by ``a + b t`` (vertical: ``a + b t - g t^2 / 2``),
    by least squares over the fields. Each pose is then translated by its mass centre's
    residual, so random errors of the tracked position shrink by about ``sqrt(F / 2)``; an
    error common to every field (a bias of the body model) stays.
    """
    poses = np.array(poses, float)
    t = np.asarray(times, float)
    if poses.ndim != 2 or len(poses) != len(t) or len(t) < 3:
        raise ValueError(f"fit_flight(): need poses (F, n) and times (F,) with F >= 3, got "
                         f"{poses.shape} and {t.shape}")  # fmt: skip
    com = np.array([kin.mass_centre(q) for q in poses])
    gravity = np.outer(-0.5 * G * t**2, [0.0, 0.0, 1.0])
    A = np.c_[np.ones_like(t), t]
    coef, *_ = np.linalg.lstsq(A, com - gravity, rcond=None)
    fitted = A @ coef + gravity
    for q, shift in zip(poses, fitted - com):
        _shift(kin, q, shift, translations)
    return poses, np.sqrt(np.mean((com - fitted) ** 2, axis=0))
