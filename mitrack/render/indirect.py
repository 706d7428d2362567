"""The body's indirect light, baked per vertex: one bounce of the lamps' light off the
studio (and off the body itself) onto every vertex of the posed body mesh.

The target images are path traced and carry this light; the tracker's ``studio`` score
does not, and on the synthetic half-twist its minimum lay a millimetre or two from the
truth pose because of it (measured: docs/history/, ``tools/score_bias.py``). Tracing the
bounce in every forward render (``studio_indirect``) removes that bias, but its noise
does not cancel between nearby poses under common random numbers, and tracking got
worse. Baked once per field at the start pose, the light is a fixed per-vertex colour
that moves with the body: no noise between poses, no extra rays per pixel.

:func:`bake_indirect` estimates, for each vertex ``v`` with normal ``n``, the change of
its incident light against the ``studio`` integrator's model (uniform unoccluded ambient
``a``): with cosine-weighted directions ``w_k`` (``k < samples``),

    I(v) = 1/S  sum_k  [ray hits at x_k] * (L_lamps(x_k -> v) + rho(x_k) a - a),

``L_lamps`` including the area lights (sampled at the centres of the ``area_grid`` cells) and
``a`` the ambient light's colour where it has one,

so that a diffuse point of albedo ``rho(v)`` gains ``rho(v) I(v)`` of radiance. The
``studio`` integrators add it where a mesh carries the attribute
:data:`mitrack.render.integrator.INDIRECT_ATTRIBUTE` (:func:`mitrack.render.integrator.baked`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["bake_indirect"]


def bake_indirect(scene, samples: int = 64, seed: int = 0, offset_m: float = 1e-4,
                  occlude_ambient: bool = True) -> np.ndarray:  # fmt: skip
    """One-bounce indirect light at the body's vertices in ``scene``'s current pose.

    Parameters
    ----------
    scene : mitrack.render.scene.Scene
        A scene with a body, posed (:meth:`~mitrack.render.scene.Scene.set_pose`).
    samples : int
        Cosine-weighted directions per vertex: a square grid of the unit square, shifted
        per vertex (Cranley-Patterson, from ``seed``), through Mitsuba's
        ``warp.square_to_cosine_hemisphere`` about the vertex normal.
    seed : int
        Seed of the shifts: the same seed gives the same light.
    offset_m : float
        Ray origins lie this far out along the vertex normal (m).
    occlude_ambient : bool
        Include ``rho(x_k) a - a``: the ambient light that the studio and the body hide,
        and give back once reflected (the ``path`` targets have it). Without it the bake
        is the bounce that ``studio_indirect`` traces per pixel.

    Returns
    -------
    ndarray, shape (n_vertices, 3), float32
        ``I(v)`` in linear RGB radiance per unit albedo (may be negative where the body
        or the studio hides more ambient light than the lamps give back).
    """
    import drjit as dr
    import mitsuba as mi

    from .integrator import area_lights, lamps

    if scene.body is None:
        raise ValueError("bake_indirect(): the scene has no body")
    if samples < 1:
        raise ValueError(f"bake_indirect(): samples must be >= 1, got {samples}")
    v = np.array(scene.params[scene.vertex_key], np.float32).reshape(-1, 3)
    n = np.array(scene.params[scene.normal_key], np.float64).reshape(-1, 3)
    n = (n / np.linalg.norm(n, axis=1, keepdims=True).clip(1e-12)).astype(np.float32)
    nv = len(v)
    side = int(np.ceil(np.sqrt(samples)))
    k = np.arange(side * side)[:samples]
    grid = np.stack([(k % side + 0.5) / side, (k // side + 0.5) / side], 1)  # (S, 2)
    u = ((grid[None] + np.random.default_rng(seed).random((nv, 1, 2))) % 1.0).reshape(-1, 2)
    normal = mi.Vector3f(*[mi.Float(np.repeat(n[:, i], samples)) for i in range(3)])
    origin = mi.Point3f(*[mi.Float(np.repeat(v[:, i], samples)) for i in range(3)]) + offset_m * normal
    local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(mi.Float(u[:, 0].astype(np.float32)),
                                                           mi.Float(u[:, 1].astype(np.float32))))  # fmt: skip
    ray = mi.Ray3f(origin, mi.Frame3f(normal).to_world(local))
    mis = scene.mi_scene
    si = mis.ray_intersect(ray)
    hit = si.is_valid()
    bsdf = si.bsdf(ray)
    spec = scene.spec
    ambient = float(spec.ambient) if spec.ambient_colour is None else mi.Color3f(*spec.ambient_rgb.tolist())
    light = lamps(mis, si, bsdf, mi.BSDFContext(), hit)
    if spec.area_lights:  # the panels' light at x_k, at the grid's cell centres
        light += area_lights(mis, si, bsdf, mi.BSDFContext(), hit, spec.render.area_grid)
    if spec.ambient > 0 and occlude_ambient:
        light += (bsdf.eval_diffuse_reflectance(si, hit) - 1.0) * ambient
    light = dr.select(hit, light, 0.0)
    dr.eval(light)  # one kernel for the three channels (converted one by one, each traced them again)
    out = np.stack([np.array(light[i], np.float64) for i in range(3)], 1)
    return out.reshape(nv, samples, 3).mean(1).astype(np.float32)
