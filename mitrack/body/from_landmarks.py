"""A body scaled to a performer from 3D landmarks (joint centres and segment end points).

Lengths: two joint centres on the same segment keep their distance whatever the pose, so
each segment's joint offset (``origin`` in the body file) is the *median* over the frames of
the distance between its joint centre and its parent's (hip width from ``pelvis`` to the
hips, or half the hip-to-hip distance; thigh, shank, trunk heights, clavicles, upper arm,
forearm), and the lengths of the end segments are the median distances to their end points
(head: ``neck`` to ``head_top``, hand: wrist to hand end, foot: ankle to toe). Each offset
keeps the template's direction and takes the measured length. Where a pair was not seen:
the clavicles' sideways offsets follow the shoulder width (``l_shoulder`` to ``r_shoulder``)
when the sternoclavicular joints are missing; anything else is scaled by the median ratio
of the lengths that were measured.

Other dimensions (the template's geometry, segment by segment, in the segment frame): the
segment's long axis ``u`` (towards its main child joint or its end point) is stretched by
the ratio ``f`` of its measured to its template length, and the directions across it by a
width ratio ``w``: ``D = w I + (f - w) u u^T`` maps ellipsoid centres and axes, loft starts
and sections, and mass centres. ``w = f`` (the segment's shape kept) for limbs, hands,
feet, head and clavicles; for the pelvis the hip width's ratio, for the thorax the shoulder
width's, for the abdomen their mean. Masses scale with volume (``w^2 f``, the template's
densities); with ``mass`` given they are then rescaled to that total.

The pose variables (names, axes, bounds) are the template's.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..io.toml import InputError
from .model import BodyModel, default_body_path, load_body
from .points import END_POINT_RULES, JOINT_CENTRES, point_offsets

__all__ = ["measure_lengths", "scale_body", "write_body", "LENGTH_ENDS"]

#: Segment -> the end point whose distance from the segment's joint centre is its length.
LENGTH_ENDS = {"head": "head_top", "l_hand": "l_hand_end", "r_hand": "r_hand_end",
               "l_foot": "l_toe", "r_foot": "r_toe"}  # fmt: skip
#: Segment -> the child segment along whose joint offset it is measured (its long axis).
_MAIN_CHILD = {"pelvis": "abdomen", "abdomen": "thorax", "thorax": "head", "l_clavicle": "l_upper_arm",
               "r_clavicle": "r_upper_arm", "l_upper_arm": "l_forearm", "r_upper_arm": "r_forearm",
               "l_forearm": "l_hand", "r_forearm": "r_hand", "l_thigh": "l_calf", "r_thigh": "r_calf",
               "l_calf": "l_foot", "r_calf": "r_foot"}  # fmt: skip
_CENTRE_OF = {seg: name for name, seg in JOINT_CENTRES.items()}


def _median_distance(landmarks, a: str, b: str) -> tuple[float, int]:
    """Median distance (m) between two landmarks over the frames holding both, and that count."""
    if a not in landmarks.names or b not in landmarks.names:
        return np.nan, 0
    d = np.linalg.norm(landmarks.point(a) - landmarks.point(b), axis=1)
    d = d[np.isfinite(d)]
    return (float(np.median(d)), len(d)) if len(d) else (np.nan, 0)


def measure_lengths(landmarks, template: BodyModel) -> dict:
    """Median joint-centre distances of a template's segments.

    Parameters
    ----------
    landmarks : Landmarks
        Named as the body's points (:data:`mitrack.body.points.POINT_NAMES`), metres.
    template : BodyModel
        Gives the tree (which joint centres share a segment).

    Returns
    -------
    dict
        ``segment name -> (length m, frames used)`` for each non-root segment (its joint
        offset) whose two joint centres were seen, and ``"<segment>:end"`` for the end lengths
        of :data:`LENGTH_ENDS`; plus ``"hip_width"`` and ``"shoulder_width"`` when seen.
    """
    out = {}
    for s in template.segments[1:]:
        parent = template.segments[s.parent].name
        if s.name in _CENTRE_OF and parent in _CENTRE_OF:
            d, n = _median_distance(landmarks, _CENTRE_OF[parent], _CENTRE_OF[s.name])
            if n:
                out[s.name] = (d, n)
    for seg, end in LENGTH_ENDS.items():
        d, n = _median_distance(landmarks, _CENTRE_OF[seg], end)
        if n:
            out[f"{seg}:end"] = (d, n)
    for key, (a, b) in (("hip_width", ("l_hip", "r_hip")), ("shoulder_width", ("l_shoulder", "r_shoulder"))):
        d, n = _median_distance(landmarks, a, b)
        if n:
            out[key] = (d, n)
    return out


def _stretch(u: np.ndarray, f: float, w: float) -> np.ndarray:
    """``D = w I + (f - w) u u^T``: ``f`` along the unit ``u``, ``w`` across it."""
    return w * np.eye(3) + (f - w) * np.outer(u, u)


def _origins(template: BodyModel, lengths: dict) -> tuple[dict, list, float]:
    """New joint offsets per segment (m), the segments not measured, and the median ratio."""
    segs = template.segments
    new = {s.name: np.array(s.origin, float) for s in segs}
    measured = {}
    for s in segs[1:]:
        L0 = np.linalg.norm(s.origin)
        if s.name in lengths and L0 > 0:
            measured[s.name] = lengths[s.name][0] / L0
    if "hip_width" in lengths:  # hips without the pelvis landmark
        for side in ("l_thigh", "r_thigh"):
            if side not in measured and side in new:
                measured[side] = 0.5 * lengths["hip_width"][0] / np.linalg.norm(new[side])
    ratios = [lengths[k][0] / np.linalg.norm(segs[template.segment_index(k)].origin) for k in lengths
              if k in new and np.linalg.norm(new[k]) > 0]  # fmt: skip
    ratios += [lengths[k][0] / _end_length(template, k[:-4]) for k in lengths if k.endswith(":end")]
    if not ratios:
        raise InputError("body from landmarks: no pair of joint centres (or end point) was seen in any frame")
    g = float(np.median(ratios))
    missing = []
    for s in segs[1:]:
        if s.name in measured:
            new[s.name] = new[s.name] * measured[s.name]
        elif s.name.endswith("clavicle") or s.name.endswith("upper_arm"):
            missing.append(s.name)
            new[s.name] = new[s.name].copy()
            k = _shoulder_ratio(template, lengths)
            if k is not None:
                new[s.name][1] *= k
            else:
                new[s.name] *= g
        else:
            missing.append(s.name)
            new[s.name] = new[s.name] * g
    return new, missing, g


def _shoulder_width(origins: dict) -> float:
    """Distance (m) between the shoulders at the zero pose, from the joint offsets."""
    left = origins["l_clavicle"] + origins["l_upper_arm"]
    return float(np.linalg.norm(left - origins["r_clavicle"] - origins["r_upper_arm"]))


def _shoulder_ratio(template, lengths):
    """Measured / template shoulder width, or None."""
    if "shoulder_width" not in lengths:
        return None
    y = [
        template.segments[template.segment_index(n)].origin[1]
        for n in ("l_clavicle", "l_upper_arm", "r_clavicle", "r_upper_arm")
    ]
    return lengths["shoulder_width"][0] / (abs(y[0] + y[1]) + abs(y[2] + y[3]))


def _end_length(body: BodyModel, segment: str) -> float:
    """Distance (m) from a segment's joint centre to its end point (:data:`LENGTH_ENDS`)."""
    _, _, off = point_offsets(body, [LENGTH_ENDS[segment]])
    return float(np.linalg.norm(off[0]))


def _factors(template, origins, lengths, g):
    """Per segment: long axis ``u`` (segment frame), length ratio ``f``, width ratio ``w``."""
    out = {}
    for s in template.segments:
        if s.name in _MAIN_CHILD:
            child = template.segments[template.segment_index(_MAIN_CHILD[s.name])]
            u = child.origin / np.linalg.norm(child.origin)
            f = np.linalg.norm(origins[child.name]) / np.linalg.norm(child.origin)
        else:
            end = LENGTH_ENDS[s.name]
            u = np.asarray(END_POINT_RULES[end][1], float)
            key = f"{s.name}:end"
            f = lengths[key][0] / _end_length(template, s.name) if key in lengths else g
        out[s.name] = [u, f, f]

    def width(a, b):
        return np.linalg.norm(origins[a] - origins[b]) / np.linalg.norm(
            template.segments[template.segment_index(a)].origin - template.segments[template.segment_index(b)].origin
        )

    hip = width("l_thigh", "r_thigh")
    tmpl = {s.name: s.origin for s in template.segments}
    sh = _shoulder_width(origins) / _shoulder_width(tmpl)
    out["pelvis"][2], out["thorax"][2], out["abdomen"][2] = hip, sh, 0.5 * (hip + sh)
    return {k: (u, f, w, _stretch(u, f, w)) for k, (u, f, w) in out.items()}


def scale_body(landmarks, template: BodyModel | None = None, mass: float | None = None,
               name: str = "from-landmarks") -> tuple[dict, dict]:  # fmt: skip
    """The body-file document of a template scaled to landmarks (module docstring).

    Parameters
    ----------
    landmarks : Landmarks
        Named as the body's points, metres; any poses.
    template : BodyModel, optional
        Default: the shipped tracking body (:func:`mitrack.body.model.default_body_path`).
    mass : float, optional
        Total mass, kg (default: the template's densities).
    name : str
        The new body's name.

    Returns
    -------
    doc : dict
        The body file's tables (``body``, ``segment``, ``ellipsoid``/``loft``, ``variable``)
        as :func:`write_body` writes them.
    info : dict
        ``lengths`` (what :func:`measure_lengths` found), ``unmeasured`` (segments scaled by
        the median ratio ``ratio``), ``mass`` (kg).
    """
    template = load_body(default_body_path()) if template is None else template
    if mass is not None and not (np.isfinite(mass) and mass > 0):
        raise InputError(f"body from landmarks: --mass must be a positive number of kg, got {mass!r}")
    absent = [s for s in JOINT_CENTRES.values() if s not in template.segment_names]
    if absent:
        raise InputError(f"{template.path}: template body lacks segments {', '.join(absent)}")
    lengths = measure_lengths(landmarks, template)
    origins, missing, g = _origins(template, lengths)
    fac = _factors(template, origins, lengths, g)
    segs = template.segments
    masses = np.array([s.mass * fac[s.name][2] ** 2 * fac[s.name][1] for s in segs])
    if mass is not None and masses.sum() > 0:
        masses *= mass / masses.sum()
    doc = {"body": {"name": name, "mass": round(float(masses.sum()), 4),
                    "description": f"Scaled from {template.name!r} to landmarks ({landmarks.source or 'in memory'})."},
           "segment": [], "variable": []}  # fmt: skip
    for s, m in zip(segs, masses):
        entry = {"name": s.name, "origin": _r(origins[s.name]), "mass": round(float(m), 5),
                 "com": _r(fac[s.name][3] @ s.com)}  # fmt: skip
        if s.parent >= 0:
            entry["parent"] = segs[s.parent].name
        doc["segment"].append(entry)
    if template.ellipsoids:
        doc["ellipsoid"] = [_ellipsoid(e, segs, fac) for e in template.ellipsoids]
    if template.lofts:
        doc["loft"] = [_loft(lo, segs, fac) for lo in template.lofts]
    for v in template.variables:
        scale = 1.0 if v.kind == "translation" else 180.0 / np.pi
        doc["variable"].append({"name": v.name, "segment": v.segment, "kind": v.kind,
                                "axis": [float(a) for a in v.axis], "lower": round(v.lower * scale, 9),
                                "upper": round(v.upper * scale, 9), "group": v.group,
                                "description": v.description})  # fmt: skip
    return doc, {"lengths": lengths, "unmeasured": missing, "ratio": g, "mass": float(masses.sum())}


def _r(v, nd: int = 6) -> list:
    return [round(float(x), nd) for x in v]


def _ellipsoid(e, segs, fac) -> dict:
    D = fac[segs[e.segment].name][3]
    axes = D @ e.rotation  # columns: the ellipsoid's axes, stretched
    return {"name": e.name, "segment": segs[e.segment].name, "centre": _r(D @ e.centre),
            "semi_axes": _r(e.semi_axes * np.linalg.norm(axes, axis=0)),
            "rotation": _r(Rotation.from_matrix(e.rotation).as_rotvec(), 9), "colour": _r(e.colour, 6)}  # fmt: skip


def _loft(lo, segs, fac) -> dict:
    D = fac[segs[lo.segment].name][3]
    w = lo.direction
    u = np.array([1.0, 0, 0]) - w * w[0]  # the section's axes, as mitrack.body.mesh.loft_mesh builds them
    if np.linalg.norm(u) < 1e-6:
        u = np.array([0, 1.0, 0]) - w * w[1]
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    st = lo.stations * [np.linalg.norm(D @ w), np.linalg.norm(D @ u), np.linalg.norm(D @ v)]
    return {"name": lo.name, "segment": segs[lo.segment].name, "start": _r(D @ lo.start),
            "direction": _r(w, 9), "stations": [_r(row) for row in st], "colour": _r(lo.colour, 6)}  # fmt: skip


def write_body(doc: dict, path: str | os.PathLike) -> Path:
    """Write a body document (:func:`scale_body`) as a body TOML file that :func:`load_body` reads."""
    import tomli_w

    from ..io.files import atomic_write_text

    header = ("# Written by mitrack body --landmarks (mitrack.body.from_landmarks). Format: docs/formats.md.\n"
              "# Units: metres, kilograms, degrees. Frames: x forward, y left, z up.\n")  # fmt: skip
    path = Path(path)
    atomic_write_text(path, header + tomli_w.dumps(doc))
    return path
