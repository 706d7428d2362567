"""``studio``: a low-noise Mitsuba integrator for the score's forward renders.

Mitsuba's ``path`` and ``direct`` integrators pick *one* emitter per sample at random. With
two spotlights and an ambient environment, each pixel then sees either a lamp's full
contribution (times three) or nothing, and at the 4-16 spp a tracker can afford the score
of a pose is dominated by that noise (at 192x144 and 8 spp the noise floor of the score was
larger than the change that a 5 cm shift of the body makes).

``studio`` computes, at the first hit of every camera ray, the contribution of *every* delta
lamp (spot or point) with its shadow ray, which is exact and noise-free for a lamp, plus the
ambient light as ``albedo * ambient`` (a uniform white environment without occlusion), plus
optionally one path-traced bounce of indirect light (``indirect = true``; noisy, but about a
tenth of the direct light in the studios here). The only noise left is pixel antialiasing.
It is meant for forward scores and masks of the tracking model; targets are rendered with
``path`` at high spp. Where a mesh carries ``INDIRECT_ATTRIBUTE`` (the body's indirect light
baked per vertex by :mod:`mitrack.render.indirect`), both integrators add ``albedo x`` that light
(:func:`baked`); a scene without it renders as before, bit for bit.

``studio_projective`` is its differentiable twin: Mitsuba's ``direct_projective`` (projective
sampling of the body's silhouette edges, so that the outline's motion has a derivative) with
the same shading, every lamp and the ambient term, in place of one sampled emitter. Its
primal image equals ``studio``'s (without ``indirect``), so the AD gradient is the
derivative of the forward score the tracker uses. Not differentiated: the motion of cast
shadows (``sppi = 0``: indirect visibility of delta lamps is not sampled); the tracker's
coarse windows leave the shadows out.

Area lights (``rectangle`` shapes with an ``area`` emitter, :class:`mitrack.render.lighting.AreaLight`)
are not delta lamps: both integrators sample each at ``area_grid`` x ``area_grid`` stratified
points per hit, one shadow ray each (:func:`area_lights`), the grid shifted by one 2-D sample
per camera sample (an unbiased estimate whose noise falls with the spp and the grid), and add
the radiance of a panel a camera ray sees. The ambient term may be coloured (``ambient_rgb``).
A scene with neither renders as before, bit for bit: no sample is drawn and no kernel changes.

``edge_spp`` (default 0: the render's ``spp``) sets the silhouette samples per pixel of the
projective (outline) term on its own. Mitsuba draws ``pixels x spp`` of them, although the
outline is a curve whose length grows with the resolution, not its area. It was the
costliest part of a gradient: one outline sample per pixel instead of four takes well
under half the time per gradient at the same cosine against central differences
(measured: docs/history/, ``tools/check_gradients.py``).

Registered with Mitsuba by :func:`register` (called by :class:`mitrack.render.scene.Scene`).
"""

from __future__ import annotations

_registered = False
_EDGE = object()  # marks studio_projective's sppp: the outline term's spp is edge_spp
INDIRECT_ATTRIBUTE = "vertex_indirect"  # per-vertex baked indirect light (mitrack.render.indirect)


def lamps(scene, si, bsdf, ctx, active):
    """Light from every delta lamp of ``scene`` leaving ``si`` towards ``si.wi``, each lamp
    with its shadow ray (``mi.Spectrum``, radiance).

    No shadow ray is traced where the lamp and the viewer are on opposite sides of the
    shading frame: the scenes' BSDFs (``diffuse``, ``twosided`` diffuse) reflect nothing
    there, so the image is the same bit for bit, with fewer rays (the body's far sides).
    """
    import drjit as dr
    import mitsuba as mi

    out = mi.Spectrum(0.0)
    cos_i = mi.Frame3f.cos_theta(si.wi)
    for em in scene.emitters():
        if not mi.has_flag(em.flags(), mi.EmitterFlags.Delta):
            continue
        ds, weight = em.sample_direction(si, mi.Point2f(0.5, 0.5), active)
        wo = si.to_local(ds.d)
        lit = active & (ds.pdf > 0) & (cos_i * mi.Frame3f.cos_theta(wo) > 0)
        lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
        f = bsdf.eval(ctx, si, wo, lit)
        out += dr.select(lit, f * weight, 0.0)
    return out


def area_lights(scene, si, bsdf, ctx, active, grid: int, shift=None):
    """Light from every area emitter of ``scene`` leaving ``si`` towards ``si.wi``
    (``mi.Spectrum``, radiance), each sampled at ``grid`` x ``grid`` stratified points of its
    shape with a shadow ray each.

    ``shift`` (``mi.Point2f`` in [0, 1)^2) places the point in every cell (a random one:
    unbiased); None puts the points at the cells' centres (deterministic, as the bake wants).
    """
    import drjit as dr
    import mitsuba as mi

    out = mi.Spectrum(0.0)
    cos_i = mi.Frame3f.cos_theta(si.wi)
    shift = mi.Point2f(0.5, 0.5) if shift is None else shift
    for em in scene.emitters():
        if not mi.has_flag(em.flags(), mi.EmitterFlags.Surface):
            continue
        for i in range(grid):
            for j in range(grid):
                cell = mi.Point2f((i + shift.x) / grid, (j + shift.y) / grid)
                ds, weight = em.sample_direction(si, cell, active)
                wo = si.to_local(ds.d)
                lit = active & (ds.pdf > 0) & (cos_i * mi.Frame3f.cos_theta(wo) > 0)
                lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
                f = bsdf.eval(ctx, si, wo, lit)
                out += dr.select(lit, f * weight, 0.0)
    return out / (grid * grid)


def room_lights(L, scene, si, bsdf, sampler, grid: int, active):
    """``L`` plus the area lights at ``si`` (:func:`area_lights`, the grid shifted by one sample
    of ``sampler``) and the radiance of an area light that ``si`` lies on; ``grid`` 0 (a scene
    without area lights) returns ``L`` untouched and draws no sample."""
    if not grid:
        return L
    import mitsuba as mi

    shift = sampler.next_2d(active)
    L += area_lights(scene, si, bsdf, mi.BSDFContext(), active, grid, shift)
    L += si.emitter(scene, active).eval(si, active)
    return L


def ambient_value(props):
    """The ``ambient`` of a ``studio`` integrator's properties: a float (white), or a
    ``mi.Color3f`` where ``ambient_rgb`` gives its colour."""
    level = float(props.get("ambient", 0.0))  # read in any case: Mitsuba refuses unread properties
    rgb = props.get("ambient_rgb", None)
    if rgb is None:
        return level
    import mitsuba as mi

    return mi.Color3f(*[float(v) for v in rgb])


def add_diffuse_light(L, scene, si, bsdf, ambient, active):
    """``L`` plus albedo times the light that needs no ray: the ambient term (``ambient``,
    unoccluded), then the baked indirect light (``INDIRECT_ATTRIBUTE``, see
    :mod:`mitrack.render.indirect`) of every mesh that carries it, added in that order. The albedo
    is evaluated once for both: a BSDF call per hit is a virtual call over the scene's
    BSDFs, and a second one cost 4-6 % of a forward evaluation with the bake on."""
    import drjit as dr
    import mitsuba as mi

    carriers = [sh for sh in scene.shapes() if sh.has_attribute(INDIRECT_ATTRIBUTE)]
    lit = not isinstance(ambient, float) or ambient > 0  # a colour (ambient_value) is never zero
    if not (lit or carriers):
        return L
    albedo = bsdf.eval_diffuse_reflectance(si, active)
    if lit:
        L += dr.select(active, albedo * ambient, 0.0)
    if carriers:
        baked = mi.Spectrum(0.0)
        for shape in carriers:
            on = active & (si.shape == mi.ShapePtr(shape))
            light = mi.Spectrum(shape.eval_attribute_3(INDIRECT_ATTRIBUTE, si, on))
            baked += dr.select(on, albedo * light, 0.0)
        L += baked
    return L


def register() -> None:
    """Register the ``studio`` integrators with Mitsuba (idempotent)."""
    global _registered
    if _registered:
        return
    import drjit as dr
    import mitsuba as mi

    class StudioIntegrator(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            self.ambient = ambient_value(props)
            self.indirect = bool(props.get("indirect", False))
            self.area_grid = int(props.get("area_grid", 0))

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(ray, active)
            valid = active & si.is_valid()
            result = dr.select(active & ~valid, mi.Spectrum(self.ambient), mi.Spectrum(0.0))
            bsdf = si.bsdf(ray)
            ctx = mi.BSDFContext()
            # ---- every lamp, with its shadow ray (delta lights: no sampling noise)
            result += lamps(scene, si, bsdf, ctx, valid)
            # ---- area lights on a shifted grid of shadow rays, and a panel the ray sees
            result = room_lights(result, scene, si, bsdf, sampler, self.area_grid, valid)
            # ---- ambient (a uniform environment seen by a diffuse surface, unoccluded) and
            # the body's baked indirect light, where a mesh carries it
            result = add_diffuse_light(result, scene, si, bsdf, self.ambient, valid)
            # ---- optional single bounce of indirect light from the lamps
            if self.indirect:
                bs, bw = bsdf.sample(ctx, si, sampler.next_1d(valid), sampler.next_2d(valid), valid)
                ray2 = si.spawn_ray(si.to_world(bs.wo))
                si2 = scene.ray_intersect(ray2, valid)
                v2 = valid & si2.is_valid()
                result += bw * lamps(scene, si2, si2.bsdf(ray2), ctx, v2)
            return result, valid, []

        def aov_names(self):
            return []

        def to_string(self):
            return f"StudioIntegrator[ambient={self.ambient}, indirect={self.indirect}]"

    mi.register_integrator("studio", lambda props: StudioIntegrator(props))
    mi.register_integrator("studio_projective", _projective_class())
    _registered = True


def _projective_class():
    """``studio_projective``: ``direct_projective`` with the ``studio`` shading."""
    import drjit as dr
    import mitsuba as mi
    from mitsuba.python.ad.integrators.direct_projective import DirectProjectiveIntegrator

    class StudioProjective(DirectProjectiveIntegrator):
        def __init__(self, props):
            super().__init__(props)
            self.ambient = ambient_value(props)
            self.area_grid = int(props.get("area_grid", 0))
            self.edge_spp = int(props.get("edge_spp", 0))
            if self.edge_spp < 0:
                raise ValueError(f"studio_projective: edge_spp must be >= 0, got {self.edge_spp}")
            self.sppi = 0  # shadow (indirect) edges of delta lamps: not sampled
            self.sppp = _EDGE  # primary outline samples: see override_spp

        def override_spp(self, integrator_spp, runtime_spp, sampler_spp):
            # Mitsuba lets the render's spp override sppp; the outline term takes edge_spp
            if integrator_spp is _EDGE:
                spp = runtime_spp or sampler_spp
                return min(spp, self.edge_spp) if self.edge_spp else spp
            return super().override_spp(integrator_spp, runtime_spp, sampler_spp)

        def sample(self, mode, scene, sampler, ray, depth, δL, state_in, active,
                   project=False, si_shade=None, **kwargs):  # fmt: skip
            primal = mode == dr.ADMode.Primal
            active = mi.Bool(active)
            with dr.resume_grad(when=not primal):
                if si_shade is not None:
                    si = si_shade
                else:
                    si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True, active=active)
                valid = active & si.is_valid()
                bsdf = si.bsdf(ray)
                L = dr.select(active & ~valid, mi.Spectrum(self.ambient), mi.Spectrum(0.0))
                L += lamps(scene, si, bsdf, mi.BSDFContext(), valid)
                L = room_lights(L, scene, si, bsdf, sampler, self.area_grid, valid)
                L = add_diffuse_light(L, scene, si, bsdf, self.ambient, valid)
            seed = [dr.detach(ray), mi.Bool(False)] if project else None
            return L, active, [], seed

        def to_string(self):
            return f"StudioProjective[ambient={self.ambient}, edge_spp={self.edge_spp}]"

    return lambda props: StudioProjective(props)
