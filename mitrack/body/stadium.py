"""Stadium sections along a body chain, and the ellipsoids that stand in for them.

Yeadon's (1990) model builds each segment from stadium solids: cross-sections with a
radius ``r`` and a straight part ``t`` (half-extents ``r + t`` along one axis, ``r`` along
the other). A :class:`StadiumProfile` interpolates those sections along a chain (trunk and
head, an arm, a leg; chain coordinate ``s`` in metres). The tracking body replaces each
stretch of a chain with an ellipsoid: :func:`volume_chain` matches each stretch's volume,
:func:`fit_chain` fits a chain's ellipsoids together to the sections' outline. Ellipsoids
are ``(mid, a, b, c)``: centre on the chain and semi-axes (depth x, width y, along the
chain), metres.
"""

from __future__ import annotations

import numpy as np


class StadiumProfile:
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
    profile : StadiumProfile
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
    stretches : list of (StadiumProfile, float, float, float)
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
