"""Motions of real performers from motion capture (BVH files) as the body's pose variables.

:func:`convert_bvh` takes a BVH file (:mod:`mitrack.io.bvh`) through these steps:

1. Forward kinematics of the file's skeleton to joint positions, in metres (``metres_per_unit``;
   the CMU files' 0.45 inch by default) and in the lab frame (a Y-up file's (X, Y, Z) as lab
   (y, z, x)); frames at ``rate_hz`` (the capture's rate, which a file may misstate).
2. A name map (``CMU_BVH`` by default, ``mitrack/configs/landmark_maps.toml``) names them as
   the body's points (:mod:`mitrack.body.points`); the lumbar and thoracic points come from
   the spine joints' frames (:func:`spine_points`).
3. A turn about the vertical through the lab origin, so that the performer faces lab +x at the
   first frame (forward = left x up, left = left hip - right hip).
4. A body scaled to the performer (:func:`mitrack.body.from_landmarks.scale_body` of the
   template: segment lengths from the joint distances), and inverse kinematics
   of every frame on it, solved afresh where following the previous frame leaves a limb on a
   wrong branch (:func:`solve_with_restarts`). The residuals measure how well the fitted
   skeleton follows the file's; the scaled body shares the template's variables.
   With ``field_rate``, the landmarks are first resampled to the fields of a video rate.
5. The poses put on the template (the body the suite renders): the performer's angles, and a
   shift of the pelvis path so that its A-P and lateral mid-range lie at ``centre_xy`` and the
   template's lowest point over the motion (joint centres and coarse mesh, as
   :func:`mitrack.data.synth_checks.check_motion` poses it) is ``clearance`` above the floor.
   The template's segment lengths differ from the performer's, so its feet or hands touch the
   floor where the performer's did only up to that difference.

The mass centre of the performer's body during flight gives a check of the rate: it must fall
at 9.81 m/s^2 (:attr:`MocapConversion.gravity`).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.bvh import CMU_METRES_PER_UNIT, read_bvh, to_landmarks
from ..io.errors import InputError
from .motion import Motion

__all__ = ["MocapConversion", "convert_bvh", "face_forward", "flight_gravity", "solve_with_restarts",
           "continuous_angles", "spine_points", "resample_landmarks", "DEFAULT_MAP", "CMU_SPINE", "CLEARANCE",
           "RESTART_MM"]  # fmt: skip

#: Name map of :func:`convert_bvh` unless given another.
DEFAULT_MAP = "CMU_BVH"
#: The CMU skeleton's spine for :func:`spine_points`: body point -> the joint it follows, and the
#: root's two hip joints.
CMU_SPINE = ({"lumbar": "Hips", "thoracic": "Spine"}, ("LeftUpLeg", "RightUpLeg"))
#: Height (m) of the template's lowest point over the motion above the floor.
CLEARANCE = 0.005
#: RMS residual (mm) of a frame above which :func:`solve_with_restarts` solves it afresh.
RESTART_MM = 10.0
#: Most fresh solves of :func:`solve_with_restarts` (each solves the rest of the motion).
MAX_RESTARTS = 12


@dataclass(frozen=True)
class MocapConversion:
    """What :func:`convert_bvh` made.

    Attributes
    ----------
    motion : Motion
        The template's variables; frames renumbered from 0, times from 0 (seconds).
    ik : IKResult
        The fit on the performer's body (residuals in mm per frame and landmark).
    landmarks : Landmarks
        The named points after the turn (lab frame, metres), frames as in the file.
    performer : BodyModel
        The template scaled to the performer.
    lengths : dict
        What :func:`mitrack.body.from_landmarks.measure_lengths` found (m, frames).
    gravity : float or None
        Downward acceleration (m/s^2) of the performer's mass centre fitted over the frames
        in which no landmark is within ``flight_height`` of the lowest landmark height of
        the motion (None with fewer than 5 such frames).
    shift : ndarray, shape (3,)
        Translation (m) added to the pelvis in step 5.
    """

    motion: Motion
    ik: object
    landmarks: object
    performer: object
    lengths: dict
    gravity: float | None
    shift: np.ndarray


def face_forward(landmarks):
    """The landmarks turned about the lab z axis so that the performer faces +x at the first frame.

    Needs ``l_hip`` and ``r_hip``; forward is ``(l_hip - r_hip) x z`` in the horizontal plane.
    """
    from ..io.landmarks import Landmarks

    for n in ("l_hip", "r_hip"):
        if n not in landmarks.names:
            raise InputError(f"{landmarks.source}: no {n!r} landmark to find the performer's facing")
    left = landmarks.point("l_hip")[0] - landmarks.point("r_hip")[0]
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    if not np.all(np.isfinite(fwd)) or np.hypot(fwd[0], fwd[1]) < 1e-6:
        raise InputError(f"{landmarks.source}: the hips of the first frame give no horizontal facing")
    a = -np.arctan2(fwd[1], fwd[0])
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return Landmarks(landmarks.names, landmarks.frames, landmarks.times, np.asarray(landmarks.xyz) @ R.T,
                     landmarks.rate_hz, landmarks.source)  # fmt: skip


def spine_points(bvh, frames, metres_per_unit: float, up: str = "y", spine=CMU_SPINE):
    """Landmarks for the body's lumbar and thoracic points from a BVH skeleton's spine joints.

    The CMU root (``Hips``, where the lower back turns) lies above and behind the hip joints,
    the body's lumbar point straight above their mid-point (at the zero pose), so the file's
    joints would put a constant tilt into the pelvis. Each point here is its joint's position
    shifted by ``R_root s``: ``s`` is the horizontal part (file X and Z) of the mean offset of
    the root's two hip joints, in the root's frame. The lumbar point then lies above the hips'
    mid-point along the root's vertical and the thoracic one follows the lower back's rotation,
    so the pelvis and abdomen take the file's orientations: without them the pelvis's turn about
    the hip axis is free (hips and their mid-point are on a line) and trades off against the
    trunk and thigh angles from frame to frame.

    Returns
    -------
    names : tuple of str
    xyz : ndarray, shape (F, P, 3)
        Lab frame, metres (:func:`mitrack.io.bvh.to_lab`).
    """
    from ..io.bvh import Bvh, to_lab

    points, hips = spine
    names = [j.name for j in bvh.joints]
    missing = [n for n in (*points.values(), *hips) if n not in names]
    if missing or bvh.joints[0].name != points.get("lumbar", bvh.joints[0].name):
        return (), np.zeros((len(frames), 0, 3))
    s = np.mean([bvh.joints[names.index(h)].offset for h in hips], axis=0) * [1.0, 0.0, 1.0]
    sub = Bvh(bvh.joints, bvh.frame_time, bvh.motion[np.asarray(list(frames), int)], bvh.source)
    R, p = sub.transforms()
    shift = np.einsum("fij,j->fi", R[:, 0], s)
    xyz = np.stack([p[:, names.index(j)] + shift for j in points.values()], axis=1)
    return tuple(points), to_lab(xyz, metres_per_unit, up)


def resample_landmarks(landmarks, rate_hz: float):
    """Landmarks at another rate over the same span of time: a cubic spline through each coordinate.

    Frames are numbered from 0 at the first frame's time; ``floor(span * rate) + 1`` of them.
    """
    from scipy.interpolate import CubicSpline

    from ..io.landmarks import Landmarks

    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"resample_landmarks(): rate_hz must be positive, got {rate_hz!r}")
    t = np.asarray(landmarks.times, float)
    n = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-6)) + 1
    new_t = t[0] + np.arange(n) / rate_hz
    xyz = CubicSpline(t, np.asarray(landmarks.xyz, float), axis=0)(new_t)
    return Landmarks(landmarks.names, np.arange(n), new_t, xyz, float(rate_hz),
                     f"{landmarks.source} at {rate_hz:g} Hz")  # fmt: skip


def flight_gravity(body, q: np.ndarray, times: np.ndarray, airborne: np.ndarray) -> float | None:
    """Downward acceleration (m/s^2) of a body's mass centre over the airborne frames.

    A parabola ``z(t)`` fitted by least squares to the mass centre's height (lab z) at the
    frames where ``airborne`` is True; None with fewer than 5 of them.
    """
    from ..body.kinematics import Kinematics

    idx = np.flatnonzero(airborne)
    if idx.size < 5:
        return None
    kin = Kinematics(body)
    z = np.array([kin.mass_centre(q[i])[2] for i in idx])
    return float(-2.0 * np.polyfit(times[idx] - times[idx[0]], z, 2)[0])


def solve_with_restarts(body, landmarks, restart_mm: float = RESTART_MM):
    """Inverse kinematics of every frame, solved afresh where following the previous frame fails.

    :func:`mitrack.body.ik.solve_ik` starts each frame from the previous solution, so a limb
    that swings fast can be left on a wrong branch of its angles (stuck at a bound, a residual
    of several centimetres) for the rest of the motion. Here, at the first frame whose RMS
    residual exceeds ``restart_mm``, the remaining frames are solved again from that frame,
    which gets the first frame's many starts; the new solutions are kept from there when that
    frame fits better, and the search goes on after it. A frame still over the limit is solved
    backward from the next frame that fits (within three), kept where it fits better.
    Somersault and twist are then unwrapped (whole turns added) to follow the previous frame,
    and every joint takes the branch of its angles nearest the previous frame's
    (:func:`continuous_angles`).

    Returns
    -------
    IKResult
    """
    from dataclasses import replace

    from ..body.ik import solve_ik

    result = solve_ik(body, landmarks)
    q, res = result.q.copy(), result.residual_mm.copy()
    frames = [int(f) for f in landmarks.frames]
    k, restarts = 1, 0
    while k < len(frames) and restarts < MAX_RESTARTS:
        restarts += 1
        rms = np.sqrt(np.nanmean(res**2, axis=1))
        bad = [i for i in range(k, len(frames)) if rms[i] > restart_mm]
        if not bad:
            break
        k = bad[0]
        again = solve_ik(body, landmarks, frames=frames[k:])
        if again.ok[0] and again.rms_mm()[0] < rms[k]:
            q[k:], res[k:] = again.q, again.residual_mm
        k += 1
    # a frame still over the limit: solved backward from the next frame that fits
    rms = np.sqrt(np.nanmean(res**2, axis=1))
    for k in np.flatnonzero(rms > restart_mm):
        after = [j for j in range(k + 1, min(k + 4, len(frames))) if rms[j] <= restart_mm]
        if after:
            back = solve_ik(body, landmarks, frames=[frames[i] for i in range(after[0], k - 1, -1)])
            if back.ok[-1] and back.rms_mm()[-1] < rms[k]:
                q[k], res[k] = back.q[-1], back.residual_mm[-1]
    var = body.variables
    for n in ("somersault", "twist"):
        if n in var:
            i = var.index[n]
            q[:, i] = q[0, i] + np.unwrap(q[:, i] - q[0, i])
    return replace(result, q=continuous_angles(body, q), residual_mm=res)


def continuous_angles(body, q: np.ndarray) -> np.ndarray:
    """Poses whose three-angle joints take, frame by frame, the branch nearest the previous frame.

    ``(q1, q2, q3)`` and ``(q1 + pi, pi - q2, q3 + pi)`` are the same rotation (the body's
    joint axes are orthogonal), as are angles a whole turn apart: of the forms that lie inside
    the variables' bounds, each frame keeps the one nearest the previous frame's, so that a
    fresh solve or a limb passing its straight position does not put a 180 deg jump into the
    motion. The points of the body do not move.

    Parameters
    ----------
    body : BodyModel
    q : ndarray, shape (F, n_variables)
        Radians (translations untouched).
    """
    from itertools import product

    from ..body.kinematics import Kinematics

    kin, var = Kinematics(body), body.variables
    lo, hi = var.lower, var.upper
    q = np.array(q, float)
    for t in range(1, len(q)):
        for s in range(1, len(body.segments)):
            idx = list(kin.joints[s])
            if len(idx) != 3:
                continue
            a, b, c = q[t, idx]
            best, best_d = q[t, idx].copy(), np.inf
            for flip, ka, kc in product((0, 1), (-1, 0, 1), (-1, 0, 1)):
                x = np.array([a + flip * np.pi + 2 * np.pi * ka, np.pi - b if flip else b,
                              c + flip * np.pi + 2 * np.pi * kc])  # fmt: skip
                if np.any(x < lo[idx]) or np.any(x > hi[idx]):
                    continue
                d = float(np.sum((x - q[t - 1, idx]) ** 2))
                if d < best_d:
                    best, best_d = x, d
            q[t, idx] = best
    return q


def _lowest(body, q: np.ndarray) -> float:
    """Lowest lab z (m) of a body's joint centres and coarse mesh over the poses ``q`` (F, n)."""
    from ..body.kinematics import Kinematics
    from ..body.mesh import body_mesh

    kin, mesh = Kinematics(body), body_mesh(body, "coarse")
    low = [min(kin.joint_centres(r)[:, 2].min(), kin.transform_points(r, mesh.vertices, mesh.segment)[:, 2].min())
           for r in q]  # fmt: skip
    return float(min(low))


def convert_bvh(path: str | os.PathLike, frames=None, rate_hz: float | None = None,
                metres_per_unit: float = CMU_METRES_PER_UNIT, up: str = "y", map_spec: str = DEFAULT_MAP,
                template=None, centre_xy=(0.5, 0.0), clearance: float = CLEARANCE,
                flight_height: float = 0.15, restart_mm: float = RESTART_MM, spine=CMU_SPINE,
                field_rate: float | None = None,
                name: str | None = None) -> MocapConversion:  # fmt: skip
    """Convert frames of a BVH file to a motion of the template's variables (module docstring).

    Parameters
    ----------
    path : str or Path
    frames : sequence of int, optional
        Frame numbers of the file (0 = its first frame line); default all.
    rate_hz : float, optional
        The capture's frame rate (default: the file's ``Frame Time``).
    metres_per_unit : float
    up : {'y', 'z'}
        The file's up axis.
    map_spec : str or Path
        A built-in name map or a TOML map (:func:`mitrack.body.landmark_names.name_map`).
    template : BodyModel, optional
        Default: the smooth truth body (:func:`mitrack.body.model.default_body_path`), which the
        movement suite renders.
    centre_xy : (float, float)
        Lab x, y (m) of the pelvis path's mid-range.
    clearance : float
        Height (m) of the template's lowest point over the motion.
    flight_height : float
        A frame is airborne for :attr:`MocapConversion.gravity` when every landmark is more
        than this (m) above the lowest landmark height of the motion.
    restart_mm : float
        RMS residual (mm) above which a frame is solved afresh (:func:`solve_with_restarts`).
    spine : tuple or None
        The skeleton's spine for :func:`spine_points` (default the CMU joints; None, or a skeleton
        without those joints: no lumbar and thoracic landmarks).
    field_rate : float, optional
        Fields per second of the motion: the landmarks are resampled (:func:`resample_landmarks`)
        before inverse kinematics, so that every field is a fit to the performer's positions
        and no angle is interpolated across a change of branch. Default: the file's frames.
    name : str, optional
        The motion's name (default: the file's stem).
    """
    from ..body.from_landmarks import measure_lengths, scale_body, write_body
    from ..body.landmark_names import apply_map, name_map
    from ..body.model import default_body_path, load_body

    template = template or load_body(default_body_path(smooth=True))
    from ..io.landmarks import Landmarks

    bvh = read_bvh(path)
    raw = to_landmarks(bvh, metres_per_unit, up, rate_hz, frames)
    lm = apply_map(raw, name_map(map_spec))
    names, xyz = spine_points(bvh, raw.frames, metres_per_unit, up, spine) if spine else ((), None)
    if names:
        lm = Landmarks(lm.names + names, lm.frames, lm.times, np.concatenate([lm.xyz, xyz], axis=1), lm.rate_hz,
                       lm.source)  # fmt: skip
    lm = face_forward(lm)
    if field_rate:
        lm = resample_landmarks(lm, field_rate)
    doc, _info = scale_body(lm, template, name=f"{template.name}-scaled-to-{Path(path).stem}")
    with tempfile.TemporaryDirectory() as tmp:
        performer = load_body(write_body(doc, Path(tmp) / "performer.toml"))
    ik = solve_with_restarts(performer, lm, restart_mm)
    if not ik.ok.all():
        bad = int(np.flatnonzero(~ik.ok)[0])
        raise InputError(f"{path}: frame {int(ik.frames[bad])} not solved: {ik.reason[bad]}")
    xyz = np.asarray(lm.xyz)
    low = np.nanmin(xyz[..., 2])
    airborne = np.nanmin(xyz[..., 2], axis=1) > low + flight_height
    times = np.asarray(lm.times) - float(lm.times[0])
    gravity = flight_gravity(performer, ik.q, times, airborne)

    var = template.variables
    q = ik.q.copy()
    tr = [var.index[n] for n in ("pelvis_ap", "pelvis_lateral", "pelvis_vertical")]
    shift = np.zeros(3)
    for axis in (0, 1):
        shift[axis] = centre_xy[axis] - 0.5 * (q[:, tr[axis]].max() + q[:, tr[axis]].min())
    q[:, tr[0]] += shift[0]
    q[:, tr[1]] += shift[1]
    shift[2] = clearance - _lowest(template, q)
    q[:, tr[2]] += shift[2]
    motion = Motion(name or Path(path).stem, var, np.arange(len(q)), times, q)
    return MocapConversion(motion, ik, lm, performer, measure_lengths(lm, template), gravity, shift)
