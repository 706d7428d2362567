"""Dr.Jit gradients of a window score from the window's pixels and the body's outline.

``mi.render`` differentiates an image through a film: its kernels take the film's size as a
constant, so every new window size compiles them again (seconds per camera for a
``studio_projective`` gradient: a large share of a run whose window sizes are new to
Dr.Jit's kernel cache), and they trace every pixel of the box around a
window. :func:`window_loss_dr` differentiates the
same score without a film, in two terms that together are the projective estimator of
Mitsuba's ``direct_projective`` (Zhang et al. 2023):

* the *interior*: ``spp`` rays through each of the window's pixels (listed, in the full
  image's sensor, as :meth:`mitrack.render.renderer.Renderer.list_samples`), shaded by the
  integrator's ``sample`` in AD mode (the derivative of the shading at fixed visibility);
* the *outline*: ``n_edge`` points sampled on the silhouette edges the camera sees
  (``ProjectiveDetail`` of the integrator), each the radiance step across the edge times
  the edge's normal motion, mapped to the pixel it projects into and weighted there by the
  score's derivative with respect to that pixel's colour (zero outside the window).

Pixel positions enter the kernels as data, so one compiled kernel serves every window of a
run. The estimator is Mitsuba's (its outline term splats the same samples into an image
that the backward pass weights by the same per-pixel derivatives); the test suite compares
the two.
"""

from __future__ import annotations

import numpy as np


def window_loss_dr(renderer, pixels, target, weights, settings, integrator, spp: int, seed: int, n_edges):
    """Window scores of several cameras, weighted and summed, with Dr.Jit derivatives
    attached to the scene's parameters; the interior of every camera in one trace.

    Parameters
    ----------
    renderer : mitrack.render.renderer.Renderer
        Of the scene, posed with :meth:`~mitrack.render.scene.Scene.set_pose_dr`; its crops give
        the pixel coordinates.
    pixels : mitrack.render.renderer.PixelList
        The windows' pixels (:meth:`~mitrack.render.renderer.Renderer.pixel_list`).
    target : mi.Color3f, shape (n,)
        The target's colour at those pixels (image units).
    weights : sequence of float
        Per camera of ``pixels``, the weight of each of its pixels in the score (e.g. 1 /
        (its window's pixel count x the cameras' number)).
    settings : mitrack.score.difference.ScoreSettings
    integrator : mi.ad.integrators.direct_projective.DirectProjectiveIntegrator
        A projective integrator (``studio_projective``).
    spp : int
        Interior samples per pixel.
    seed : int
    n_edges : sequence of int
        Outline samples per camera (0: no outline term).

    Returns
    -------
    mi.Float, width 1
        The score's value at the interior samples; its derivatives are those of the score.
    """
    import drjit as dr
    import mitsuba as mi

    from ..render.renderer import pixel_means
    from .difference import colour_difference_dr

    scene = renderer.scene
    # numbers that change from window to window enter the kernels as data
    weight = dr.gather(mi.Float, mi.Float(np.asarray(weights, np.float32)), pixels.camera)
    spp = int(spp)
    with dr.suspend_grad():
        sampler, ray, ray_weight = renderer.list_rays(pixels, spp, seed)  # gains included
        L, _, _, _ = integrator.sample(dr.ADMode.Backward, scene.mi_scene, sampler, ray, 0, None, None,
                                       mi.Bool(True), False, None)  # fmt: skip
    samples = L * ray_weight
    dr.eval(samples)  # one kernel: unevaluated, each channel's mean would trace the samples again
    means = pixel_means(samples, spp)
    loss = dr.sum(colour_difference_dr(means, target, settings) * weight)
    if not any(n_edges):
        return loss
    # d score / d pixel colour at the interior samples' colours, scattered into each image
    m0 = mi.Color3f(dr.detach(means))
    dr.enable_grad(m0)
    dr.backward(dr.sum(colour_difference_dr(m0, target, settings) * weight))
    dmean = dr.detach(dr.grad(m0))
    for j, (cam, n_edge) in enumerate(zip(pixels.cameras, n_edges)):
        if not n_edge:
            continue
        W, H = (int(v) for v in scene.cameras[cam].size)
        dscore = [dr.zeros(mi.Float, W * H) for _ in range(3)]
        index = pixels.ys * dr.opaque(mi.UInt32, W) + pixels.xs  # whole-image coordinates
        mine = pixels.camera == dr.opaque(mi.UInt32, j)
        for ch in range(3):
            dr.scatter(dscore[ch], dmean[ch], index, mine)
        sampler = renderer.sampler(0xFFFFFFFF ^ int(seed), int(n_edge), 1)
        loss = loss + _outline_term(scene, scene.sensors[cam], integrator, dscore, W, H, renderer.gain_dr(cam),
                                    sampler, int(n_edge))  # fmt: skip
    return loss


def _outline_term(scene, sensor, integrator, dscore, W: int, H: int, gain, sampler, n: int):
    """The outline's contribution: ``(W H / n) sum_s dscore[pixel(s)] . dL_s``, where
    ``dL_s`` is sample ``s``'s radiance step times its normal motion over its density,
    in the film's ``[0, 1]^2`` coordinates (Mitsuba's ``render_primarily_visible_silhouette``
    splats the same values, divided by the samples per pixel, into an image of ``W x H``)."""
    import drjit as dr
    import mitsuba as mi

    ms = scene.mi_scene
    detail = integrator.proj_detail
    with dr.suspend_grad():
        detail.init_primarily_visible_silhouette(ms, sensor)
        centre = sensor.world_transform() @ mi.Point3f(0)
        ss = detail.sample_primarily_visible_silhouette(ms, centre, sampler.next_2d(), True)
        active = ss.is_valid() & (ss.pdf > 0)
        J = detail.sensor_jacobian(sensor, ss)
        dL, _ = detail.eval_primary_silhouette_radiance_difference(ms, sampler, ss, sensor, active=active)
        active &= dr.any(dL != 0)
        it = dr.zeros(mi.Interaction3f)
        it.p = ss.p
        ds, _ = sensor.sample_direction(it, mi.Point2f(0))
        px = mi.Int32(dr.floor(ds.uv.x))
        py = mi.Int32(dr.floor(ds.uv.y))
        w, h = dr.opaque(mi.Int32, W), dr.opaque(mi.Int32, H)  # one kernel for every image size
        active &= (px >= 0) & (px < w) & (py >= 0) & (py < h)
        pix = mi.UInt32(dr.select(active, py * w + px, 0))
        d = [dr.gather(mi.Float, dscore[ch], pix, active) for ch in range(3)]
        w = (dL * gain) * J * dr.rcp(ss.pdf) * dr.opaque(mi.Float, float(W * H) / n)
        w = dr.select(active, w, 0.0)
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.p = ss.p
    si.prim_index = ss.prim_index
    si.uv = ss.uv
    motion = dr.dot(ss.shape.differential_motion(dr.detach(si), active), ss.n)
    return dr.sum((d[0] * w[0] + d[1] * w[1] + d[2] * w[2]) * motion)


def edge_samples(n: int) -> int:
    """Outline samples for ``n`` asked: the next of ``256 * 2**(k / 2)`` (at most 41 % more).

    The outline kernel's sampler takes its sample count as a constant, so each new count
    compiles it again (about 1 s per camera); from this ladder a run meets a handful.
    """
    k = max(int(np.ceil(2 * np.log2(max(int(n), 1) / 256))), 0)
    return int(256 * np.ceil(2 ** (k / 2)))
