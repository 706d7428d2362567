"""Body files derived from a Yeadon (1990) 95-measurement file.

:func:`derive` builds two bodies of the same person, with identical segments, joint
centres, masses and pose variables:

* the tracking model, 18 segments and 33 ellipsoids (Yeadon, Trewartha & Knight 2004). Each
  ellipsoid replaces a stretch of Yeadon's stadium solids. By default (``method="volume"``)
  its long semi-axis spans the stretch (times an overlap factor, so that neighbours meet),
  its cross-section has the stretch's mean width/depth ratio, and its volume equals the
  stretch's volume. With ``method="outline"`` the ellipsoids of each chain (trunk and head,
  each arm, each leg) are fitted together so that their union has the outline of the stadium
  solids seen from the front, the side and at 45 deg
  (:func:`mitrack.body.stadium.fit_chain`); see docs/model.md for why that is not the default;
* a smooth "truth" body lofted through the same stadium cross-sections (for synthetic data
  that is *not* rendered with the tracking model).

Segment masses and mass centres come from the ``yeadon`` package (Dempster densities).
:func:`write_bodies` writes both files; :func:`main` is the command line of
``tools/derive_body.py``. Frames: lab x forward, y left, z up; metres, kilograms, degrees.
"""

from __future__ import annotations

import argparse
import tomllib
import warnings
from pathlib import Path

import numpy as np

from .layout import HAIR, JOINTS, LEOTARD, OVERLAP_LIMB, ROOT_VARIABLES, SEGMENTS, SKIN, SOCKS, TIGHTS
from .model import smooth_twin_path
from .stadium import StadiumProfile, chain_stations, fit_chain, outline_error, volume_chain


def ellipsoid_at(mid, a, b, c, direction, origin_world, segment_origin, name, segment, colour):
    """An ellipsoid dict centred ``mid`` m along ``direction`` from ``origin_world``."""
    centre = origin_world + direction * mid
    return {
        "name": name,
        "segment": segment,
        "centre": _r(centre - segment_origin),
        "semi_axes": _r([a, b, c]),
        "rotation": [0.0, 0.0, 0.0],
        "colour": colour,
    }


def _r(v, nd=5):
    return [round(float(x), nd) for x in np.asarray(v).ravel()]


def _lab(v):
    """yeadon's global frame (x left, z up) -> lab (x forward, y left, z up)."""
    v = np.asarray(v, float).ravel()
    return np.array([0.0, v[0], v[2]])


# ---------------------------------------------------------------------------- joint centres
def _levels(m) -> dict:
    """Torso levels ``s0..s8`` above the hip centre (m), from the measurements ``m``."""
    return {
        "s0": 0.0, "s1": m["Ls1L"], "s2": m["Ls2L"], "s3": m["Ls3L"], "s4": m["Ls4L"],
        "s5": m["Ls5L"], "s6": m["Ls5L"] + m["Ls6L"], "s7": m["Ls5L"] + m["Ls7L"],
        "s8": m["Ls5L"] + m["Ls8L"],
    }  # fmt: skip


def _origins(seg, m, z) -> dict:
    """Each segment's origin in the lab frame at the zero pose (m), hip centre at 0."""
    origins = {
        "pelvis": np.zeros(3),
        "abdomen": np.array([0, 0, z["s2"]]),
        "thorax": np.array([0, 0, z["s3"]]),
        "head": np.array([0, 0, z["s5"]]),
        "l_clavicle": np.array([0.0, 0.02, z["s4"]]),
        "r_clavicle": np.array([0.0, -0.02, z["s4"]]),
        "l_upper_arm": _lab(seg["A1"].pos),
        "r_upper_arm": _lab(seg["B1"].pos),
        "l_forearm": _lab(seg["A2"].pos),
        "r_forearm": _lab(seg["B2"].pos),
        "l_hand": _lab(seg["A2"].solids[2].pos),
        "r_hand": _lab(seg["B2"].solids[2].pos),
        "l_thigh": _lab(seg["J1"].pos),
        "r_thigh": _lab(seg["K1"].pos),
        "l_calf": _lab(seg["J2"].pos),
        "r_calf": _lab(seg["K2"].pos),
        "l_foot": _lab(seg["J2"].solids[2].pos),
        "r_foot": _lab(seg["K2"].solids[2].pos),
    }
    # hand and foot origins sit at the wrist / ankle: the top of the 3rd forearm-hand solid
    origins["l_hand"][2] = origins["l_upper_arm"][2] - m["La4L"]
    origins["r_hand"][2] = origins["r_upper_arm"][2] - m["Lb4L"]
    origins["l_foot"][2] = -m["Lj5L"]
    origins["r_foot"][2] = -m["Lk5L"]
    return origins


def _masses(seg, origins) -> tuple[dict, dict]:
    """Segment masses (kg) and mass centres (m, from the segment origin) from yeadon's solids."""
    owners = {
        "pelvis": seg["P"].solids, "abdomen": seg["T"].solids,
        "thorax": seg["C"].solids[:2], "head": seg["C"].solids[2:],
        "l_upper_arm": seg["A1"].solids, "r_upper_arm": seg["B1"].solids,
        "l_forearm": seg["A2"].solids[:2], "r_forearm": seg["B2"].solids[:2],
        "l_hand": seg["A2"].solids[2:], "r_hand": seg["B2"].solids[2:],
        "l_thigh": seg["J1"].solids, "r_thigh": seg["K1"].solids,
        "l_calf": seg["J2"].solids[:2], "r_calf": seg["K2"].solids[:2],
        "l_foot": seg["J2"].solids[2:], "r_foot": seg["K2"].solids[2:],
    }  # fmt: skip
    mass, com = {}, {}
    for name, _, _ in SEGMENTS:
        solids = owners.get(name, [])
        mtot = sum(float(s.mass) for s in solids)
        mass[name] = mtot
        if mtot > 0:
            c = sum(float(s.mass) * _lab(s.center_of_mass) for s in solids) / mtot
            com[name] = c - origins[name]
        else:
            com[name] = np.zeros(3)
    return mass, com


# ---------------------------------------------------------------------------- profiles
def _profiles(seg, z, origins) -> dict:
    """Stadium profiles of the chains: ``trunk``, ``head``, ``arm`` and ``leg`` (by side)."""
    torso = chain_stations(seg["P"].solids + seg["T"].solids + seg["C"].solids[:2], False)
    neck_head = chain_stations(seg["C"].solids[2:4], False)
    r7 = float(seg["C"].solids[3].stads[1].radius)
    h7 = z["s8"] - z["s7"]
    cap = [(z["s7"] + h7 * t, r7 * np.sqrt(1 - t**2), r7 * np.sqrt(1 - t**2)) for t in (0.3, 0.6, 0.8, 0.93, 1.0)]
    head_stations = neck_head + [c for c in cap if c[0] > neck_head[-1][0]]

    def limb(solids, top):
        rows = chain_stations(solids, True)
        return StadiumProfile([(top - r[0], r[1], r[2]) for r in rows])

    shoulder_l, shoulder_r = origins["l_upper_arm"], origins["r_upper_arm"]
    return {
        "trunk": StadiumProfile([(0.0 - 0.08, *torso[0][1:])] + torso),
        "head": StadiumProfile(head_stations),
        "arm": {"l": limb(seg["A1"].solids + seg["A2"].solids, shoulder_l[2]),
                "r": limb(seg["B1"].solids + seg["B2"].solids, shoulder_r[2])},
        "leg": {"l": limb(seg["J1"].solids + seg["J2"].solids, 0.0),
                "r": limb(seg["K1"].solids + seg["K2"].solids, 0.0)},
    }  # fmt: skip


# ---------------------------------------------------------------------------- ellipsoids
def _ellipsoids(prof, origins, m, z, method) -> tuple[list, dict]:
    """The tracking body's 33 ellipsoids and each chain's RMS outline errors (depth, width; m)."""
    up, down = np.array([0, 0, 1.0]), np.array([0, 0, -1.0])
    E = []
    errors = {}  # chain -> RMS outline errors (depth, width), m

    def add_chain(chain, profile, pieces, lo, hi, direction, origin_world):
        """Shape one chain's ellipsoids (``method``) and append them to ``E``.

        ``pieces``: ``(name, segment, s0, s1, colour, overlap, volume_profile)``; the last two
        are used by the volume method only.
        """
        if method == "outline":
            shapes = fit_chain(profile, [(p[2], p[3]) for p in pieces], lo, hi)
        else:
            shapes = volume_chain([(p[6], p[2], p[3], p[5]) for p in pieces])
        for (name, segname, _, _, colour, _, _), (mid, a, b, c) in zip(pieces, shapes):
            E.append(ellipsoid_at(mid, a, b, c, direction, origin_world, origins[segname], name, segname, colour))
        errors[chain] = outline_error(profile, shapes, lo, hi)

    trunk_p, head_p = prof["trunk"], prof["head"]
    # Trunk and head form one chain: the neck joins them, so their outlines are fitted together.
    # The shoulders end at s5, where the neck steps in (0.1 mm later).
    trunk_head_p = StadiumProfile(
        [r for r in zip(trunk_p.s, trunk_p.hx, trunk_p.hy) if r[0] <= z["s5"]]
        + [(max(s, z["s5"] + 1e-4), hx, hy) for s, hx, hy in zip(head_p.s, head_p.hx, head_p.hy) if s >= z["s5"]]
    )
    T, H, L_ = trunk_p, head_p, OVERLAP_LIMB
    add_chain("trunk+head", trunk_head_p, [
        ("pelvis_hips", "pelvis", -0.10, 0.10, LEOTARD, 1.0, T),
        ("pelvis_waist", "pelvis", 0.03, z["s2"] + 0.03, LEOTARD, 1.0, T),
        ("abdomen", "abdomen", z["s2"] - 0.03, z["s3"] + 0.03, LEOTARD, 1.0, T),
        ("thorax_chest", "thorax", z["s3"] - 0.04, z["s4"] + 0.01, LEOTARD, 1.0, T),
        ("thorax_upper", "thorax", z["s4"] - 0.08, z["s5"] + 0.02, LEOTARD, 1.0, T),
        ("thorax_shoulders", "thorax", z["s4"] - 0.03, z["s5"] + 0.03, LEOTARD, 1.0, T),
        ("head_neck", "head", z["s5"] - 0.01, z["s5"] + 0.09, SKIN, 1.0, H),
        ("head_face", "head", z["s5"] + 0.07, z["s7"], SKIN, 1.05, H),
        ("head_cranium", "head", z["s6"], z["s8"], HAIR, 1.0, H),
    ], -0.08, z["s8"], up, np.zeros(3))  # fmt: skip
    for side, sign in (("l", 1.0), ("r", -1.0)):
        sh = origins[f"{side}_upper_arm"]
        cl = origins[f"{side}_clavicle"]
        E.append({
            "name": f"{side}_clavicle", "segment": f"{side}_clavicle",
            "centre": _r(np.array([-0.01, sign * 0.62 * abs(sh[1]), z["s4"] + 0.015]) - cl),
            "semi_axes": _r([0.045, 0.42 * abs(sh[1]), 0.04]), "rotation": [0.0, 0.0, 0.0],
            "colour": LEOTARD,
        })  # fmt: skip
        a = prof["arm"][side]
        la = {"La2L": m["La2L" if side == "l" else "Lb2L"], "La4L": m["La4L" if side == "l" else "Lb4L"]}
        wrist_mid = 0.5 * (la["La2L"] + la["La4L"])
        add_chain(f"{side} arm", a, [
            (f"{side}_upper_arm_proximal", f"{side}_upper_arm", -0.02, 0.5 * la["La2L"], SKIN, L_, a),
            (f"{side}_upper_arm_distal", f"{side}_upper_arm", 0.5 * la["La2L"], la["La2L"], SKIN, L_, a),
            (f"{side}_forearm_proximal", f"{side}_forearm", la["La2L"], wrist_mid, SKIN, L_, a),
            (f"{side}_forearm_distal", f"{side}_forearm", wrist_mid, la["La4L"], SKIN, L_, a),
            (f"{side}_hand", f"{side}_hand", la["La4L"], a.s[-1], SKIN, L_, a),
        ], -0.03, a.s[-1], down, sh)  # fmt: skip
        g = prof["leg"][side]
        knee = -origins[f"{side}_calf"][2]
        ankle = -origins[f"{side}_foot"][2]
        arch = 0.5 * (ankle + g.s[-1])
        add_chain(f"{side} leg", g, [
            (f"{side}_thigh_proximal", f"{side}_thigh", 0.0, 0.5 * knee, TIGHTS, L_, g),
            (f"{side}_thigh_distal", f"{side}_thigh", 0.5 * knee, knee, TIGHTS, L_, g),
            (f"{side}_calf_proximal", f"{side}_calf", knee, 0.5 * (knee + ankle) - 0.02, TIGHTS, L_, g),
            (f"{side}_calf_distal", f"{side}_calf", 0.5 * (knee + ankle) - 0.02, ankle, TIGHTS, L_, g),
            (f"{side}_foot_rear", f"{side}_foot", ankle - 0.01, arch, SOCKS, L_, g),
            (f"{side}_foot_front", f"{side}_foot", arch, g.s[-1], SOCKS, L_, g),
        ], -0.02, g.s[-1], down, origins[f"{side}_thigh"])  # fmt: skip
    return E, errors


# ---------------------------------------------------------------------------- lofts
def _lofts(prof, origins, z) -> list:
    """The smooth body's lofts, one per segment (none for the clavicles)."""
    up, down = np.array([0, 0, 1.0]), np.array([0, 0, -1.0])

    def loft(segname, profile, s0, s1, world_start, direction, colour):
        keep = [(s, hx, hy) for s, hx, hy in zip(profile.s, profile.hx, profile.hy) if s0 < s < s1]
        rows = [(s0, *profile.at(s0))] + keep + [(s1, *profile.at(s1))]
        rows = [(round(float(s - s0), 5), round(float(hx), 5), round(float(hy), 5)) for s, hx, hy in rows]
        start = world_start + direction * s0 - origins[segname]
        return {"name": segname, "segment": segname, "start": _r(start), "direction": _r(direction),
                "stations": [list(r) for r in rows], "colour": colour}  # fmt: skip

    trunk_p, head_p = prof["trunk"], prof["head"]
    L = [
        loft("pelvis", trunk_p, -0.08, z["s2"], np.zeros(3), up, LEOTARD),
        loft("abdomen", trunk_p, z["s2"], z["s3"], np.zeros(3), up, LEOTARD),
        loft("thorax", trunk_p, z["s3"], z["s5"], np.zeros(3), up, LEOTARD),
        loft("head", head_p, z["s5"] - 0.01, z["s8"], np.zeros(3), up, SKIN),
    ]
    for side in ("l", "r"):
        a, g = prof["arm"][side], prof["leg"][side]
        sh = origins[f"{side}_upper_arm"]
        hip = origins[f"{side}_thigh"]
        elbow = sh[2] - origins[f"{side}_forearm"][2]
        wrist = sh[2] - origins[f"{side}_hand"][2]
        knee, ankle = -origins[f"{side}_calf"][2], -origins[f"{side}_foot"][2]
        L += [
            loft(f"{side}_upper_arm", a, -0.03, elbow, sh, down, SKIN),
            loft(f"{side}_forearm", a, elbow, wrist, sh, down, SKIN),
            loft(f"{side}_hand", a, wrist, a.s[-1], sh, down, SKIN),
            loft(f"{side}_thigh", g, -0.02, knee, hip, down, TIGHTS),
            loft(f"{side}_calf", g, knee, ankle, hip, down, TIGHTS),
            loft(f"{side}_foot", g, ankle, g.s[-1], hip, down, SOCKS),
        ]
    return L


# ---------------------------------------------------------------------------- segments, variables
def _segments(origins, mass, com) -> list:
    """``[[segment]]`` tables: origin from the parent's (m), mass (kg), mass centre (m)."""
    segments = []
    for name, parent, _group in SEGMENTS:
        origin = origins[name] - (origins[parent] if parent else 0.0)
        entry = {"name": name, "parent": parent, "origin": _r(origin),
                 "mass": round(mass[name], 4), "com": _r(com[name])}  # fmt: skip
        if not parent:
            entry.pop("parent")
        segments.append(entry)
    return segments


def _variables() -> list:
    """``[[variable]]`` tables: the pelvis's 6 and each joint's 3 (right side mirrored)."""
    variables = []
    for name, kind, axis, (lo, hi), desc in ROOT_VARIABLES:
        variables.append({"name": name, "segment": "pelvis", "kind": kind, "axis": axis,
                          "lower": lo, "upper": hi, "group": "pelvis", "description": desc})  # fmt: skip
    for name, _parent, group in SEGMENTS[1:]:
        side = name[:2] if name[:2] in ("l_", "r_") else ""
        key = name[2:] if side else name
        for vname, axis, (lo, hi), desc in JOINTS[key]:
            ax = list(axis)
            if side == "r_":
                ax = [-axis[0], axis[1], -axis[2]]
            full = f"{side}{vname}" if side else vname
            full = full.replace("upper_arm_", "")
            variables.append({"name": full, "segment": name, "kind": "joint",
                              "axis": [float(v) for v in ax], "lower": lo, "upper": hi,
                              "group": group, "description": desc})  # fmt: skip
    return variables


def derive(meas_path: Path, method: str = "volume"):
    """Derive both bodies' tables from a measurement file.

    Parameters
    ----------
    meas_path : Path
        A TOML file with a ``[measurements]`` table (Yeadon's 95 measurements, metres and
        kilograms as the ``yeadon`` package reads them) and optionally ``[subject]``.
    method : {"volume", "outline"}
        How the ellipsoids are shaped (module docstring).

    Returns
    -------
    doc : dict
        The measurement file as read.
    segments, ellipsoids, lofts, variables : list of dict
        The body files' ``[[segment]]``, ``[[ellipsoid]]``, ``[[loft]]`` and ``[[variable]]``.
    total_mass : float
        kg, from yeadon.
    errors : dict
        Chain name -> RMS outline errors (depth, width) of its ellipsoids, metres.
    """
    import yeadon

    with open(meas_path, "rb") as f:
        doc = tomllib.load(f)
    meas = {k: float(v) for k, v in doc["measurements"].items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        human = yeadon.Human(dict(meas), symmetric=False)
    seg = {s.label.split(":")[0]: s for s in human.segments}
    z = _levels(meas)
    origins = _origins(seg, meas, z)
    mass, com = _masses(seg, origins)
    prof = _profiles(seg, z, origins)
    E, errors = _ellipsoids(prof, origins, meas, z, method)
    L = _lofts(prof, origins, z)
    return doc, _segments(origins, mass, com), E, L, _variables(), human.mass, errors


# ---------------------------------------------------------------------------- files
def write_bodies(measurements: Path, out: Path, method: str = "volume") -> dict:
    """Write the tracking body to ``out`` and the smooth body beside it (``<stem>-smooth.toml``).

    A measurement file under the shipped scenes is named ``scenes/...`` in the bodies'
    headers and ``measurements`` keys (as :func:`mitrack.io.toml.resolve_path` finds it);
    any other path as given. Returns what :func:`main` reports: ``smooth_path``,
    ``segments``, ``ellipsoids``, ``variables`` (counts), ``mass`` (kg) and ``errors``
    (as :func:`derive`).
    """
    import tomli_w

    from ..io.files import atomic_write_text
    from ..io.toml import scenes_dir

    measurements, out = Path(measurements), Path(out)
    doc, segments, E, L, variables, total, errors = derive(measurements, method)
    name = doc.get("subject", {}).get("name", out.stem)
    source = measurements.resolve()
    scenes = scenes_dir().resolve()
    shipped = source.is_relative_to(scenes)
    ref = f"scenes/{source.relative_to(scenes).as_posix()}" if shipped else measurements.as_posix()
    header = (
        f"# Generated by tools/derive_body.py from {ref}; do not edit by\n"
        "# hand, re-run the tool. Format: docs/formats.md. Units: metres, kilograms, degrees.\n"
        "# Frames: x forward, y left, z up; segment frames parallel to the lab at the zero pose.\n"
    )
    base = {"name": name, "mass": round(total, 3), "measurements": ref}
    described = "Tracking model: 18 segments, 33 ellipsoids (Yeadon et al. 2004)."
    if method == "outline":
        described += " Ellipsoids fitted to the outline of the stadium solids."
    track = {
        "body": dict(base, description=described),
        "segment": segments, "ellipsoid": E, "variable": variables,
    }  # fmt: skip
    smooth = {
        "body": dict(base, name=f"{name}-smooth",
                     description="Smooth truth body lofted through Yeadon's stadium sections."),
        "segment": segments, "loft": L, "variable": variables,
    }  # fmt: skip
    atomic_write_text(out, header + tomli_w.dumps(track))
    smooth_path = smooth_twin_path(out)
    atomic_write_text(smooth_path, header + tomli_w.dumps(smooth))
    return {"smooth_path": smooth_path, "segments": len(segments), "ellipsoids": len(E),
            "variables": len(variables), "mass": total, "errors": errors}  # fmt: skip


def main(argv=None) -> int:
    """``tools/derive_body.py MEASUREMENTS --out BODY.toml [--ellipsoids volume|outline]``."""
    ap = argparse.ArgumentParser(description="Derive mitrack body files from a Yeadon (1990) 95-measurement file.")
    ap.add_argument("measurements", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="ellipsoid body file to write")
    ap.add_argument("--ellipsoids", choices=("volume", "outline"), default="volume",
                    help="volume-matched stretches (default) or fitted to the stadium solids' outline")  # fmt: skip
    args = ap.parse_args(argv)
    info = write_bodies(args.measurements, args.out, args.ellipsoids)
    print(f"{args.ellipsoids} ellipsoids, RMS outline error against the stadium solids (mm, depth / width):")
    for chain, (d, w) in info["errors"].items():
        print(f"  {chain:10s} {1000 * d:5.1f} / {1000 * w:5.1f}")
    print(f"wrote {args.out} ({info['segments']} segments, {info['ellipsoids']} ellipsoids, "
          f"{info['variables']} variables, {info['mass']:.2f} kg) and {info['smooth_path']}")  # fmt: skip
    return 0
