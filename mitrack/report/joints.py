"""Joint-centre errors, lost and flagged fields, and the movement suite's pass/fail targets.

The movement suite's measures and pass/fail targets, on arrays that any run and its truth give:

- **joint-centre error**: the distance (mm) of every segment origin of the body
  (:meth:`mitrack.body.kinematics.Kinematics.joint_centres`: pelvis, abdomen, thorax, neck,
  sterno-clavicular joints, shoulders, elbows, wrists, hips, knees, ankles) between the
  *truth* body posed at the truth pose and the *tracking* body posed at the tracked pose.
  Each body poses itself: the error is that of the tracked skeleton against the performer's
  joints, so a tracking body with other segment lengths than the performer's shows its
  length error here too (the shipped smooth truth body and ellipsoid tracking body share
  their joint centres, so with them only the pose counts).
- a field is **lost** when any joint centre is more than :data:`LOST_MM` off the truth;
- **flag recall**: the share of lost fields that the run flagged (``track.csv``'s ``flag``);
  **false-flag rate**: the share of good fields that it flagged.
- variables are judged by class (:func:`variable_class`): whole-body orientation, pelvis
  position and limb elevation/abduction angles; rotation about a limb's long axis and the
  trunk, head and clavicle angles are reported, not judged (the joint centres judge them).
"""

from __future__ import annotations

import math

import numpy as np

#: A field is lost when any joint centre is further than this from the truth (mm).
LOST_MM = 50.0

#: Pass/fail targets of the movement suite (RMS over the fields; mm or deg; rates as fractions).
TARGETS = {"orientation_rms_deg": 1.0, "pelvis_rms_mm": 10.0, "joint_centre_rms_mm": 20.0,
           "limb_angle_rms_deg": 3.0, "lost_fields": 0, "flag_recall": 1.0,
           "false_flag_rate": 0.05}  # fmt: skip

#: Segments whose elevation and abduction angles are judged (their rotation is not).
LIMB_SEGMENTS = ("upper_arm", "forearm", "hand", "thigh", "calf", "foot")


def variable_class(var) -> str:
    """The class of a pose variable for the suite's targets.

    Parameters
    ----------
    var : mitrack.body.pose.PoseVariable

    Returns
    -------
    str
        ``orientation`` (somersault, tilt, twist), ``pelvis`` (the translations),
        ``limb_angle`` (elevation or abduction of a limb segment, :data:`LIMB_SEGMENTS`),
        ``long_axis`` (rotation of a limb segment about its long axis) or ``other`` (trunk,
        head, clavicles).
    """
    if var.kind == "orientation":
        return "orientation"
    if var.kind == "translation":
        return "pelvis"
    limb = var.segment.split("_", 1)[-1] in LIMB_SEGMENTS and var.segment[:2] in ("l_", "r_")
    if limb and var.name.endswith(("_elevation", "_abduction")):
        return "limb_angle"
    if limb and var.name.endswith("_rotation"):
        return "long_axis"
    return "other"


def joint_centre_errors(q_truth: np.ndarray, q_track: np.ndarray, body_truth, body_track) -> np.ndarray:
    """Distances of the joint centres, tracked against truth.

    Parameters
    ----------
    q_truth, q_track : ndarray, shape (F, n_variables)
        Truth and tracked poses of the same fields (metres, radians).
    body_truth, body_track : BodyModel
        The body that rendered the images and the body that tracked them; the same segments.

    Returns
    -------
    ndarray, shape (F, n_segments)
        Millimetres, per field and segment origin.
    """
    from ..body.kinematics import Kinematics

    q_truth, q_track = np.atleast_2d(q_truth), np.atleast_2d(q_track)
    if q_truth.shape != q_track.shape:
        raise ValueError(f"joint_centre_errors(): truth {q_truth.shape} and tracked {q_track.shape} poses differ")
    kt, kr = Kinematics(body_truth), Kinematics(body_track)
    out = [np.linalg.norm(kr.joint_centres(b) - kt.joint_centres(a), axis=1) for a, b in zip(q_truth, q_track)]
    return 1000.0 * np.array(out)


def field_summary(errors_mm: np.ndarray, flags, frames, lost_mm: float = LOST_MM) -> dict:
    """Lost and flagged fields, flag recall and false-flag rate.

    Parameters
    ----------
    errors_mm : ndarray, shape (F, J)
        Joint-centre errors (:func:`joint_centre_errors`).
    flags : array of bool, shape (F,)
        The run's failure flags.
    frames : array of int, shape (F,)
        Frame numbers (for the lists).

    Returns
    -------
    dict
        ``lost`` and ``flagged`` (frame lists), ``flag_recall`` (flagged lost fields / lost
        fields; None without a lost field), ``false_flag_rate`` (flagged good fields / good
        fields; None without a good field).
    """
    errors_mm = np.atleast_2d(errors_mm)
    flags = np.asarray(flags, bool)
    frames = [int(f) for f in frames]
    if not (len(frames) == len(flags) == len(errors_mm)):
        raise ValueError(f"field_summary(): {len(errors_mm)} error rows, {len(flags)} flags, {len(frames)} frames")
    lost = errors_mm.max(axis=1) > lost_mm
    good = ~lost
    return {
        "lost": [f for f, x in zip(frames, lost) if x],
        "flagged": [f for f, x in zip(frames, flags) if x],
        "flag_recall": float(np.mean(flags[lost])) if lost.any() else None,
        "false_flag_rate": float(np.mean(flags[good])) if good.any() else None,
    }


def joint_summary(errors_mm: np.ndarray, segments) -> dict:
    """RMS and max of the joint-centre errors over a case, per field and per joint (mm)."""
    e = np.atleast_2d(errors_mm)
    return {
        "rms_mm": float(math.sqrt(np.mean(e**2))),
        "max_mm": float(e.max()),
        "field_rms_mm": np.sqrt(np.mean(e**2, axis=1)).round(2).tolist(),
        "field_max_mm": e.max(axis=1).round(2).tolist(),
        "joint_rms_mm": {s: round(float(x), 2) for s, x in zip(segments, np.sqrt(np.mean(e**2, axis=0)))},
    }


def judge(variables: dict, classes: dict, joints: dict, fields: dict) -> dict:
    """Issue 24's targets for one case as booleans (None where a case cannot judge one).

    Parameters
    ----------
    variables : dict
        ``{NAME: {"rms_error", ...}}`` of :func:`mitrack.report.evaluate.evaluate`.
    classes : dict
        ``{NAME: class}`` (:func:`variable_class`).
    joints, fields : dict
        :func:`joint_summary` and :func:`field_summary`.

    Returns
    -------
    dict
        ``orientation``, ``pelvis``, ``limb_angles`` (the worst RMS of the class within its
        target; None when the case tracks none), ``joint_centres``, ``no_field_lost``,
        ``flag_recall`` (None without a lost field), ``false_flags``, and ``worst`` (the
        worst RMS per class, mm or deg).
    """
    worst = {}
    for name, v in variables.items():
        c = classes[name]
        worst[c] = max(worst.get(c, 0.0), v["rms_error"])
    t = TARGETS

    def within(c, limit):
        return None if c not in worst else bool(worst[c] <= limit)

    ff = fields["false_flag_rate"]
    return {
        "orientation": within("orientation", t["orientation_rms_deg"]),
        "pelvis": within("pelvis", t["pelvis_rms_mm"]),
        "limb_angles": within("limb_angle", t["limb_angle_rms_deg"]),
        "joint_centres": bool(joints["rms_mm"] <= t["joint_centre_rms_mm"]),
        "no_field_lost": len(fields["lost"]) <= t["lost_fields"],
        "flag_recall": None if fields["flag_recall"] is None else bool(fields["flag_recall"] >= t["flag_recall"]),
        "false_flags": None if ff is None else bool(ff < t["false_flag_rate"]),
        "worst": {c: round(x, 3) for c, x in worst.items()},
    }
