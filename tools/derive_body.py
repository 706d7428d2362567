#!/usr/bin/env python3
"""Derive mitrack body files from a Yeadon (1990) 95-measurement file.

Writes two bodies of the same person, with identical segments, joint centres, masses and
pose variables:

* ``NAME.toml``: the tracking model, 18 segments and 33 ellipsoids (Yeadon, Trewartha &
  Knight 2004). Each ellipsoid replaces a stretch of Yeadon's stadium solids. By default
  (``--ellipsoids volume``) its long semi-axis spans the stretch (times an overlap factor,
  so that neighbours meet), its cross-section has the stretch's mean width/depth ratio,
  and its volume equals the stretch's volume. With ``--ellipsoids outline`` the ellipsoids
  of each chain (trunk and head, each arm, each leg) are fitted together so that their
  union has the outline of the stadium solids seen from the front, the side and at 45 deg
  (:func:`fit_chain`); see docs/model.md for why that is not the default.
* ``NAME-smooth.toml``: a smooth "truth" body lofted through the same stadium cross-sections
  (for synthetic data that is *not* rendered with the tracking model).

Segment masses and mass centres come from the ``yeadon`` package (Dempster densities).

Usage::

    python tools/derive_body.py mitrack/scenes/bodies/measurements/reference-male.toml \
        --out mitrack/scenes/bodies/reference-male.toml
"""

from __future__ import annotations

import argparse
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import tomli_w

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mitrack.io.files import atomic_write_text  # noqa: E402
from mitrack.io.toml import scenes_dir  # noqa: E402

# Linear sRGB reflectances of the default clothing (leotard, skin, hair, tights, socks).
LEOTARD = [0.06, 0.14, 0.50]
SKIN = [0.62, 0.40, 0.30]
HAIR = [0.10, 0.06, 0.03]
TIGHTS = [0.55, 0.55, 0.60]
SOCKS = [0.85, 0.85, 0.85]

# Long semi-axis of a volume-matched limb ellipsoid over its stretch's half-length, so that
# neighbours meet.
OVERLAP_LIMB = 1.3


# name, parent, group of the 18 segments (parents first)
SEGMENTS = [
    ("pelvis", "", "pelvis"),
    ("abdomen", "pelvis", "trunk"),
    ("thorax", "abdomen", "trunk"),
    ("head", "thorax", "head"),
    ("l_clavicle", "thorax", "arms"),
    ("r_clavicle", "thorax", "arms"),
    ("l_upper_arm", "l_clavicle", "arms"),
    ("r_upper_arm", "r_clavicle", "arms"),
    ("l_forearm", "l_upper_arm", "arms"),
    ("r_forearm", "r_upper_arm", "arms"),
    ("l_hand", "l_forearm", "arms"),
    ("r_hand", "r_forearm", "arms"),
    ("l_thigh", "pelvis", "legs"),
    ("r_thigh", "pelvis", "legs"),
    ("l_calf", "l_thigh", "legs"),
    ("r_calf", "r_thigh", "legs"),
    ("l_foot", "l_calf", "legs"),
    ("r_foot", "r_calf", "legs"),
]

# Joint-angle names, left-side axes (parent frame: x forward, y left, z up), bounds (deg)
# and meaning. Right-side axes are the mirror image (-x, y, -z) so that positive values mean
# the same movement on both sides.
JOINTS = {
    "abdomen": [
        ("abdomen_flexion", [0, 1, 0], (-60, 90), "trunk bends forward (+)"),
        ("abdomen_lateral_flexion", [-1, 0, 0], (-45, 45), "trunk bends to the left (+)"),
        ("abdomen_torsion", [0, 0, 1], (-60, 60), "upper trunk turns to the left (+)"),
    ],
    "thorax": [
        ("thorax_flexion", [0, 1, 0], (-60, 90), "chest bends forward (+)"),
        ("thorax_lateral_flexion", [-1, 0, 0], (-45, 45), "chest bends to the left (+)"),
        ("thorax_torsion", [0, 0, 1], (-60, 60), "chest turns to the left (+)"),
    ],
    "head": [
        ("head_flexion", [0, 1, 0], (-70, 80), "head nods forward (+)"),
        ("head_lateral_flexion", [-1, 0, 0], (-50, 50), "head tilts to the left (+)"),
        ("head_torsion", [0, 0, 1], (-80, 80), "head turns to the left (+)"),
    ],
    "clavicle": [
        ("clavicle_elevation", [1, 0, 0], (-15, 45), "shoulder rises (+)"),
        ("clavicle_protraction", [0, 0, -1], (-30, 30), "shoulder moves forward (+)"),
        ("clavicle_rotation", [0, 1, 0], (-30, 45), "clavicle rolls forward about its length (+)"),
    ],
    "upper_arm": [
        ("arm_elevation", [0, -1, 0], (-90, 200), "arm raised forward (flexion, +)"),
        ("arm_abduction", [1, 0, 0], (-45, 200), "arm raised sideways (+)"),
        ("arm_rotation", [0, 0, -1], (-100, 100), "internal rotation (+)"),
    ],
    "forearm": [
        ("forearm_elevation", [0, -1, 0], (-10, 160), "elbow flexion (+)"),
        ("forearm_abduction", [1, 0, 0], (-30, 30), "forearm deviates outward (+)"),
        ("forearm_rotation", [0, 0, -1], (-90, 90), "pronation (+)"),
    ],
    "hand": [
        ("hand_elevation", [0, -1, 0], (-80, 80), "wrist flexion, palm forward (+)"),
        ("hand_abduction", [1, 0, 0], (-30, 40), "hand deviates outward (+)"),
        ("hand_rotation", [0, 0, -1], (-20, 20), "hand turns inward (+)"),
    ],
    "thigh": [
        ("thigh_elevation", [0, -1, 0], (-40, 160), "hip flexion, thigh forward (+)"),
        ("thigh_abduction", [1, 0, 0], (-45, 90), "thigh sideways outward (+)"),
        ("thigh_rotation", [0, 0, -1], (-60, 60), "internal rotation (+)"),
    ],
    "calf": [
        ("calf_elevation", [0, 1, 0], (-10, 160), "knee flexion, calf backward (+)"),
        ("calf_abduction", [1, 0, 0], (-15, 15), "calf outward (+)"),
        ("calf_rotation", [0, 0, -1], (-40, 40), "internal rotation (+)"),
    ],
    "foot": [
        ("foot_elevation", [0, -1, 0], (-20, 120), "dorsiflexion from pointed toes (+; 90 = standing)"),
        ("foot_abduction", [1, 0, 0], (-40, 40), "eversion (+)"),
        ("foot_rotation", [0, 0, -1], (-40, 40), "toes turn inward (+)"),
    ],
}

ROOT_VARIABLES = [
    ("pelvis_ap", "translation", [1, 0, 0], (-50, 50), "pelvis origin, anterior-posterior lab axis X (m)"),
    ("pelvis_lateral", "translation", [0, 1, 0], (-50, 50), "pelvis origin, lateral lab axis Y, left + (m)"),
    ("pelvis_vertical", "translation", [0, 0, 1], (-50, 50), "pelvis origin, vertical lab axis Z (m)"),
    ("somersault", "orientation", [0, 1, 0], (-1080, 1080), "about the body's lateral axis; forward +"),
    ("tilt", "orientation", [1, 0, 0], (-90, 90),
     "about the body's anterior axis after somersault; head to the right +"),
    ("twist", "orientation", [0, 0, 1], (-1080, 1080), "about the longitudinal axis after tilt; to the left +"),
]  # fmt: skip


# ---------------------------------------------------------------------------- profiles
class Profile:
    """Stadium cross-sections along a chain: ``s`` (m along the chain) -> half-extents.

    Stations hold ``(s, half_depth_x, half_width_y)``; between stations radius and
    straight part vary linearly, as in Yeadon's stadium solids.
    """

    def __init__(self, stations):
        st = np.asarray(stations, float)
        self.s = st[:, 0]
        self.hx = st[:, 1]
        self.hy = st[:, 2]

    def at(self, s):
        s = np.clip(s, self.s[0], self.s[-1])
        return np.interp(s, self.s, self.hx), np.interp(s, self.s, self.hy)

    def piece(self, s0, s1, n=200):
        """Volume (m^3) and mean half-extents over [s0, s1]."""
        s = np.linspace(s0, s1, n)
        hx, hy = self.at(s)
        r = np.minimum(hx, hy)
        area = np.pi * r**2 + 4 * r * (np.maximum(hx, hy) - r)
        return np.trapezoid(area, s), hx.mean(), hy.mean()


def stad_extents(stad):
    """Yeadon stadium -> (half_depth_x, half_width_y)."""
    r, t = float(stad.radius), float(stad.thickness)
    if stad.alignment == "AP":
        return r + t, r
    return r, r + t


def chain_stations(solids, top_down: bool):
    """Stations of a chain of yeadon stadium solids (global z of their levels)."""
    rows = []
    for so in solids:
        z0, z1 = float(so.pos[2, 0]), float(so.end_pos[2, 0])
        rows.append((z0, *stad_extents(so.stads[0])))
        rows.append((z1, *stad_extents(so.stads[1])))
    rows = sorted(set(rows), key=lambda r: -r[0] if top_down else r[0])
    return rows


# Directions (rad from the depth axis x) in which each cross-section's outline is matched.
FIT_DIRECTIONS = np.radians([0.0, 45.0, 90.0])
FIT_STEP = 0.0025  # m between matched stations
FIT_MARGIN = 0.04  # m beyond a chain's ends where the outline must be empty


def stadium_support(hx, hy, theta):
    """Half-extent (m) of stadium sections ``(hx, hy)`` seen across direction ``theta`` (rad).

    The support function of a stadium: ``r + (hx - r)|cos| + (hy - r)|sin|`` with
    ``r = min(hx, hy)``.
    """
    r = np.minimum(hx, hy)
    return r + (hx - r) * np.abs(np.cos(theta)) + (hy - r) * np.abs(np.sin(theta))


def fit_chain(profile, stretches, lo, hi):
    """Fit coaxial ellipsoids to a chain so that their union has the chain's outline.

    Parameters
    ----------
    profile : Profile
        Stadium sections along the chain coordinate ``s`` (m).
    stretches : list of (float, float)
        Initial ``(s0, s1)`` of each ellipsoid (m along the chain).
    lo, hi : float
        Where the body's surface starts and ends on the chain (m).

    Returns
    -------
    list of (mid, a, b, c)
        Centre on the chain and semi-axes (depth x, width y, along the chain), m.

    Notes
    -----
    For coaxial ellipsoids seen perpendicular to the chain, the outline at ``s`` is the
    largest of their cross-sections' support functions there, so matching the outline in
    the directions ``FIT_DIRECTIONS`` matches the silhouettes of side, front and oblique
    views. Beyond ``[lo, hi]`` the outline must be empty (``FIT_MARGIN``). Centres may move
    by a quarter of their stretch, lengths vary from 0.5 to 1.6 times it, and cross-sections
    stay within 1.1 times the stretch's largest (its middle half).
    """
    from scipy.optimize import least_squares

    s = np.arange(lo - FIT_MARGIN, hi + FIT_MARGIN + 1e-9, FIT_STEP)
    hx, hy = profile.at(s)
    inside = (s >= lo) & (s <= hi)
    target = np.where(inside[:, None], stadium_support(hx[:, None], hy[:, None], FIT_DIRECTIONS), 0.0)
    cos2, sin2 = np.cos(FIT_DIRECTIONS) ** 2, np.sin(FIT_DIRECTIONS) ** 2

    def outline(p):
        mid, a, b, c = p.reshape(-1, 4).T
        u = (s[:, None] - mid) / c
        along = np.sqrt(np.clip(1.0 - u**2, 0.0, None))  # (S, n)
        across = np.sqrt(a[:, None] ** 2 * cos2 + b[:, None] ** 2 * sin2)  # (n, D)
        return (along[:, :, None] * across[None]).max(axis=1)  # (S, D)

    x0, lower, upper = [], [], []
    for s0, s1 in stretches:
        half = 0.5 * (s1 - s0)
        # An ellipsoid is no thicker than the middle of its stretch (the ends may lie in the
        # neighbour's), so that it does not take over a neighbour's girth.
        ax, ay = profile.at(np.linspace(s0 + 0.5 * half, s1 - 0.5 * half, 20))
        x0 += [0.5 * (s0 + s1), ax.max(), ay.max(), 1.15 * half]
        lower += [0.5 * (s0 + s1) - 0.5 * half, 0.005, 0.005, 0.5 * half]
        upper += [0.5 * (s0 + s1) + 0.5 * half, 1.1 * ax.max(), 1.1 * ay.max(), 1.6 * half]
    x0 = np.clip(x0, lower, upper)
    fit = least_squares(lambda p: (outline(p) - target).ravel(), x0, bounds=(lower, upper),
                        diff_step=1e-4, x_scale=0.01)  # fmt: skip
    return [tuple(row) for row in fit.x.reshape(-1, 4)]


def outline_error(profile, shapes, lo, hi):
    """RMS outline errors (m) of coaxial ellipsoids against the stadium profile over [lo, hi].

    Returns ``(depth, width)``: front-to-back (seen from the side) and side-to-side (seen
    from the front) half-extents of the union of ``shapes`` (``(mid, a, b, c)``) minus the
    profile's.
    """
    s = np.arange(lo, hi + 1e-9, FIT_STEP)
    hx, hy = profile.at(s)
    out = []
    for k, truth in ((0, hx), (1, hy)):
        union = np.zeros_like(s)
        for mid, a, b, c in shapes:
            union = np.maximum(union, (a, b)[k] * np.sqrt(np.clip(1.0 - ((s - mid) / c) ** 2, 0.0, None)))
        out.append(float(np.sqrt(np.mean((union - truth) ** 2))))
    return tuple(out)


def volume_chain(stretches):
    """Volume-matched ellipsoids, one per stretch (``--ellipsoids volume``).

    Parameters
    ----------
    stretches : list of (Profile, float, float, float)
        ``(profile, s0, s1, overlap)``: each ellipsoid's long semi-axis spans its stretch
        times ``overlap``, its cross-section has the stretch's mean depth/width ratio, and its
        volume equals the stretch's stadium volume.

    Returns
    -------
    list of (mid, a, b, c)
        As :func:`fit_chain`.
    """
    out = []
    for prof, s0, s1, overlap in stretches:
        vol, hx, hy = prof.piece(s0, s1)
        c = 0.5 * (s1 - s0) * overlap
        ab = 3.0 * vol / (4.0 * np.pi * c)
        ratio = hx / hy
        out.append((0.5 * (s0 + s1), np.sqrt(ab * ratio), np.sqrt(ab / ratio), c))
    return out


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


def derive(meas_path: Path, method: str = "volume"):
    import yeadon

    with open(meas_path, "rb") as f:
        doc = tomllib.load(f)
    meas = {k: float(v) for k, v in doc["measurements"].items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        human = yeadon.Human(dict(meas), symmetric=False)
    seg = {s.label.split(":")[0]: s for s in human.segments}

    def Y(v):  # yeadon global (x left, z up) -> lab (x forward, y left, z up)
        v = np.asarray(v, float).ravel()
        return np.array([0.0, v[0], v[2]])

    m = meas
    z = {  # torso levels above the hip centre
        "s0": 0.0, "s1": m["Ls1L"], "s2": m["Ls2L"], "s3": m["Ls3L"], "s4": m["Ls4L"],
        "s5": m["Ls5L"], "s6": m["Ls5L"] + m["Ls6L"], "s7": m["Ls5L"] + m["Ls7L"],
        "s8": m["Ls5L"] + m["Ls8L"],
    }  # fmt: skip
    shoulder_l, shoulder_r = Y(seg["A1"].pos), Y(seg["B1"].pos)
    hip_l, hip_r = Y(seg["J1"].pos), Y(seg["K1"].pos)
    origins = {
        "pelvis": np.zeros(3),
        "abdomen": np.array([0, 0, z["s2"]]),
        "thorax": np.array([0, 0, z["s3"]]),
        "head": np.array([0, 0, z["s5"]]),
        "l_clavicle": np.array([0.0, 0.02, z["s4"]]),
        "r_clavicle": np.array([0.0, -0.02, z["s4"]]),
        "l_upper_arm": shoulder_l,
        "r_upper_arm": shoulder_r,
        "l_forearm": Y(seg["A2"].pos),
        "r_forearm": Y(seg["B2"].pos),
        "l_hand": Y(seg["A2"].solids[2].pos),
        "r_hand": Y(seg["B2"].solids[2].pos),
        "l_thigh": hip_l,
        "r_thigh": hip_r,
        "l_calf": Y(seg["J2"].pos),
        "r_calf": Y(seg["K2"].pos),
        "l_foot": Y(seg["J2"].solids[2].pos),
        "r_foot": Y(seg["K2"].solids[2].pos),
    }
    # hand and foot origins sit at the wrist / ankle: the top of the 3rd forearm-hand solid
    origins["l_hand"][2] = origins["l_upper_arm"][2] - m["La4L"]
    origins["r_hand"][2] = origins["r_upper_arm"][2] - m["Lb4L"]
    origins["l_foot"][2] = -m["Lj5L"]
    origins["r_foot"][2] = -m["Lk5L"]

    # ---- masses and mass centres from yeadon solids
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
            c = sum(float(s.mass) * Y(s.center_of_mass) for s in solids) / mtot
            com[name] = c - origins[name]
        else:
            com[name] = np.zeros(3)

    # ---- profiles (chain coordinate s, stations (s, hx, hy))
    torso = chain_stations(seg["P"].solids + seg["T"].solids + seg["C"].solids[:2], False)
    neck_head = chain_stations(seg["C"].solids[2:4], False)
    r7 = float(seg["C"].solids[3].stads[1].radius)
    h7 = z["s8"] - z["s7"]
    cap = [(z["s7"] + h7 * t, r7 * np.sqrt(1 - t**2), r7 * np.sqrt(1 - t**2)) for t in (0.3, 0.6, 0.8, 0.93, 1.0)]
    head_stations = neck_head + [c for c in cap if c[0] > neck_head[-1][0]]
    trunk_p = Profile([(0.0 - 0.08, *torso[0][1:])] + torso)
    head_p = Profile(head_stations)

    def limb(solids, top):
        rows = chain_stations(solids, True)
        return Profile([(top - r[0], r[1], r[2]) for r in rows])

    arm = {"l": limb(seg["A1"].solids + seg["A2"].solids, shoulder_l[2]),
           "r": limb(seg["B1"].solids + seg["B2"].solids, shoulder_r[2])}  # fmt: skip
    leg = {"l": limb(seg["J1"].solids + seg["J2"].solids, 0.0),
           "r": limb(seg["K1"].solids + seg["K2"].solids, 0.0)}  # fmt: skip

    up, down = np.array([0, 0, 1.0]), np.array([0, 0, -1.0])
    E = []
    errors = {}  # chain -> RMS outline errors (depth, width), m

    def add_chain(chain, prof, pieces, lo, hi, direction, origin_world):
        """Shape one chain's ellipsoids (``method``) and append them to ``E``.

        ``pieces``: ``(name, segment, s0, s1, colour, overlap, volume_profile)``; the last two
        are used by the volume method only.
        """
        if method == "outline":
            shapes = fit_chain(prof, [(p[2], p[3]) for p in pieces], lo, hi)
        else:
            shapes = volume_chain([(p[6], p[2], p[3], p[5]) for p in pieces])
        for (name, segname, _, _, colour, _, _), (mid, a, b, c) in zip(pieces, shapes):
            E.append(ellipsoid_at(mid, a, b, c, direction, origin_world, origins[segname], name, segname, colour))
        errors[chain] = outline_error(prof, shapes, lo, hi)

    # Trunk and head form one chain: the neck joins them, so their outlines are fitted together.
    # The shoulders end at s5, where the neck steps in (0.1 mm later).
    trunk_head_p = Profile([r for r in zip(trunk_p.s, trunk_p.hx, trunk_p.hy) if r[0] <= z["s5"]]
                           + [(max(s, z["s5"] + 1e-4), hx, hy) for s, hx, hy in zip(head_p.s, head_p.hx, head_p.hy)
                              if s >= z["s5"]])  # fmt: skip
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
        a = arm[side]
        la = {"La2L": m["La2L" if side == "l" else "Lb2L"], "La4L": m["La4L" if side == "l" else "Lb4L"]}
        wrist_mid = 0.5 * (la["La2L"] + la["La4L"])
        add_chain(f"{side} arm", a, [
            (f"{side}_upper_arm_proximal", f"{side}_upper_arm", -0.02, 0.5 * la["La2L"], SKIN, L_, a),
            (f"{side}_upper_arm_distal", f"{side}_upper_arm", 0.5 * la["La2L"], la["La2L"], SKIN, L_, a),
            (f"{side}_forearm_proximal", f"{side}_forearm", la["La2L"], wrist_mid, SKIN, L_, a),
            (f"{side}_forearm_distal", f"{side}_forearm", wrist_mid, la["La4L"], SKIN, L_, a),
            (f"{side}_hand", f"{side}_hand", la["La4L"], a.s[-1], SKIN, L_, a),
        ], -0.03, a.s[-1], down, sh)  # fmt: skip
        g = leg[side]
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

    # ---- lofts of the smooth body, one per segment (none for the clavicles)
    def loft(segname, prof, s0, s1, world_start, direction, colour):
        keep = [(s, hx, hy) for s, hx, hy in zip(prof.s, prof.hx, prof.hy) if s0 < s < s1]
        rows = [(s0, *prof.at(s0))] + keep + [(s1, *prof.at(s1))]
        rows = [(round(float(s - s0), 5), round(float(hx), 5), round(float(hy), 5)) for s, hx, hy in rows]
        start = world_start + direction * s0 - origins[segname]
        return {"name": segname, "segment": segname, "start": _r(start), "direction": _r(direction),
                "stations": [list(r) for r in rows], "colour": colour}  # fmt: skip

    L = [
        loft("pelvis", trunk_p, -0.08, z["s2"], np.zeros(3), up, LEOTARD),
        loft("abdomen", trunk_p, z["s2"], z["s3"], np.zeros(3), up, LEOTARD),
        loft("thorax", trunk_p, z["s3"], z["s5"], np.zeros(3), up, LEOTARD),
        loft("head", head_p, z["s5"] - 0.01, z["s8"], np.zeros(3), up, SKIN),
    ]
    for side in ("l", "r"):
        a, g = arm[side], leg[side]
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

    # ---- segments and variables
    segments = []
    for name, parent, _group in SEGMENTS:
        origin = origins[name] - (origins[parent] if parent else 0.0)
        entry = {"name": name, "parent": parent, "origin": _r(origin),
                 "mass": round(mass[name], 4), "com": _r(com[name])}  # fmt: skip
        if not parent:
            entry.pop("parent")
        segments.append(entry)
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
    return doc, segments, E, L, variables, human.mass, errors


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("measurements", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="ellipsoid body file to write")
    ap.add_argument("--ellipsoids", choices=("volume", "outline"), default="volume",
                    help="volume-matched stretches (default) or fitted to the stadium solids' outline")  # fmt: skip
    args = ap.parse_args(argv)
    doc, segments, E, L, variables, total, errors = derive(args.measurements, args.ellipsoids)
    name = doc.get("subject", {}).get("name", args.out.stem)
    source = args.measurements.resolve()  # shipped files are named as resolve_path finds them
    scenes = scenes_dir().resolve()
    ref = f"scenes/{source.relative_to(scenes).as_posix()}" if source.is_relative_to(scenes) else args.measurements.as_posix()
    header = (
        f"# Generated by tools/derive_body.py from {ref}; do not edit by\n"
        "# hand, re-run the tool. Format: docs/formats.md. Units: metres, kilograms, degrees.\n"
        "# Frames: x forward, y left, z up; segment frames parallel to the lab at the zero pose.\n"
    )
    base = {"name": name, "mass": round(total, 3), "measurements": ref}
    described = "Tracking model: 18 segments, 33 ellipsoids (Yeadon et al. 2004)."
    if args.ellipsoids == "outline":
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
    atomic_write_text(args.out, header + tomli_w.dumps(track))
    smooth_path = args.out.with_name(args.out.stem + "-smooth.toml")
    atomic_write_text(smooth_path, header + tomli_w.dumps(smooth))
    print(f"{args.ellipsoids} ellipsoids, RMS outline error against the stadium solids (mm, depth / width):")
    for chain, (d, w) in errors.items():
        print(f"  {chain:10s} {1000 * d:5.1f} / {1000 * w:5.1f}")
    print(f"wrote {args.out} ({len(segments)} segments, {len(E)} ellipsoids, "
          f"{len(variables)} variables, {total:.2f} kg) and {smooth_path}")  # fmt: skip


if __name__ == "__main__":
    main()
