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
- **limb direction error**: the angle between a limb segment's long axis in its parent's
  frame, tracked and truth (:func:`limb_direction_errors`): what its elevation and
  abduction set, without their singularity at 90 deg of abduction; judged beside them.
"""

from __future__ import annotations

import math

import numpy as np

#: A field is lost when any joint centre is further than this from the truth (mm).
LOST_MM = 50.0

#: Pass/fail targets of the movement suite (RMS over the fields; mm or deg; rates as fractions).
TARGETS = {"orientation_rms_deg": 1.0, "pelvis_rms_mm": 10.0, "joint_centre_rms_mm": 20.0,
           "limb_angle_rms_deg": 3.0, "limb_direction_rms_deg": 3.0, "lost_fields": 0, "flag_recall": 1.0,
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


def limb_axes(body) -> dict:
    """Each limb segment's long axis in its own frame (:data:`LIMB_SEGMENTS`, both sides):
    the vector to its child's joint centre at the zero pose (the elbow for the upper arm),
    or to its mass centre where it has no child (hands, feet); ``{name: (index, vector)}``,
    metres. Segments whose vector is zero are left out."""
    children = {s.parent: s for s in body.segments if s.parent >= 0}
    out = {}
    for i, seg in enumerate(body.segments):
        if seg.name[:2] not in ("l_", "r_") or seg.name[2:] not in LIMB_SEGMENTS:
            continue
        axis = np.asarray(children[i].origin if i in children else seg.com, float)
        if np.linalg.norm(axis) > 0:
            out[seg.name] = (i, axis)
    return out


def limb_direction_errors(q_truth: np.ndarray, q_track: np.ndarray, body_truth, body_track) -> dict:
    """Angle (deg) between each limb segment's long axis (:func:`limb_axes`) in its parent
    segment's frame, tracked against truth, per field: ``{name: ndarray (F,)}``.

    What a segment's elevation and abduction angles set together (its direction from the
    joint, relative to the parent, as they are), without their singularity: with an arm
    abducted 90 deg, elevation turns the arm about its own long axis, so elevation and the
    rotation about that axis can trade tens of degrees with the arm where it should be.
    """
    from ..body.kinematics import Kinematics

    q_truth, q_track = np.atleast_2d(q_truth), np.atleast_2d(q_track)
    kt, kr = Kinematics(body_truth), Kinematics(body_track)
    at, ar = limb_axes(body_truth), limb_axes(body_track)
    names = [n for n in ar if n in at]
    out = {n: [] for n in names}
    parent = {n: body_track.segments[ar[n][0]].parent for n in names}
    for a, b in zip(q_truth, q_track):
        Rt, Rr = kt.segment_transforms(a)[0], kr.segment_transforms(b)[0]
        for n in names:
            i, p = ar[n][0], parent[n]
            u, v = Rt[p].T @ Rt[at[n][0]] @ at[n][1], Rr[p].T @ Rr[i] @ ar[n][1]
            c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
            out[n].append(math.degrees(math.acos(min(1.0, max(-1.0, c)))))
    return {n: np.array(e) for n, e in out.items()}


def direction_summary(errors: dict) -> dict:
    """RMS and max (deg) of :func:`limb_direction_errors` per segment, and the worst RMS."""
    per = {n: {"rms_deg": round(float(np.sqrt(np.mean(e**2))), 3), "max_deg": round(float(e.max()), 3)}
           for n, e in errors.items() if len(e)}  # fmt: skip
    return {"segments": per, "worst_rms_deg": max((v["rms_deg"] for v in per.values()), default=None)}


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


def judge(variables: dict, classes: dict, joints: dict, fields: dict, directions: dict | None = None) -> dict:
    """Issue 24's targets for one case as booleans (None where a case cannot judge one).

    Parameters
    ----------
    variables : dict
        ``{NAME: {"rms_error", ...}}`` of :func:`mitrack.report.evaluate.evaluate`.
    classes : dict
        ``{NAME: class}`` (:func:`variable_class`).
    joints, fields : dict
        :func:`joint_summary` and :func:`field_summary`.
    directions : dict, optional
        :func:`direction_summary` (without it, ``limb_directions`` is None).

    Returns
    -------
    dict
        ``orientation``, ``pelvis``, ``limb_angles`` (the worst RMS of the class within its
        target; None when the case tracks none), ``limb_directions`` (the worst segment's RMS
        within ``limb_direction_rms_deg``), ``joint_centres``, ``no_field_lost``,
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
    dw = (directions or {}).get("worst_rms_deg")
    return {
        "orientation": within("orientation", t["orientation_rms_deg"]),
        "pelvis": within("pelvis", t["pelvis_rms_mm"]),
        "limb_angles": within("limb_angle", t["limb_angle_rms_deg"]),
        "limb_directions": None if dw is None else bool(dw <= t["limb_direction_rms_deg"]),
        "joint_centres": bool(joints["rms_mm"] <= t["joint_centre_rms_mm"]),
        "no_field_lost": len(fields["lost"]) <= t["lost_fields"],
        "flag_recall": None if fields["flag_recall"] is None else bool(fields["flag_recall"] >= t["flag_recall"]),
        "false_flags": None if ff is None else bool(ff < t["false_flag_rate"]),
        "worst": {c: round(x, 3) for c, x in worst.items()},
    }
