"""Photometric calibration from the images: camera gains and the body's colours.

Two estimates the score needs before real footage can be tracked, both made on the first
field(s) at the initial pose (``docs/room.md``):

* :func:`fit_gains`: a linear gain per camera and colour channel (exposure and white balance
  together) that maps the model's rendered radiance to the target's linear RGB, fitted
  through the body's mask by least squares with outlier rejection, where the body's colours
  are known; :func:`fit_photometry` fits gains and colours together where they are not.
  Recorded as the scene's
  per-camera ``channel_gains`` (:meth:`mitrack.render.scene.SceneSpec.with_channel_gains`,
  :func:`mitrack.render.scene_file.write_channel_gains`).
* :func:`sample_colours`: the reflectance of every body part (ellipsoid or loft), sampled
  through the part's label mask with the shading divided out (the target over a render of
  a body with white reflectance under the scene's lights), a robust median per camera and
  over all cameras, and the cameras' disagreement as CIEDE2000.

The shading divided out is the light a surface of the body's shape receives, so the body
that renders it should have the performer's surface normals. The tracking body's stacked
ellipsoids do not: between two ellipsoids of the trunk, a limb or the head, their surfaces
turn towards and away from the ceiling lights in bands a smooth body does not have, and a
part's shading is off by tens of per cent (docs/results.md, *The lab-shaped case*). So
``sample_colours`` can take the shading from a second renderer of a smooth body with the
same segments and variables (the tracking body's smooth twin, ``shading_body`` of a
dataset), posed alike, while the pixels are still assigned to the tracking body's parts.

All images are linear RGB (H, W, 3); masks and label maps are those of
:class:`mitrack.render.renderer.Renderer` at the same resolution.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np


def fit_gains(models, targets, masks, clip: float = 3.0, iterations: int = 4, min_pixels: int = 10) -> np.ndarray:
    """Per-camera, per-channel gains ``g`` with ``target ~ g * model`` inside the body's mask.

    Each channel's gain is the least-squares slope through the origin over the mask's
    pixels, ``sum(t m) / sum(m^2)``, refitted ``iterations`` times without the pixels whose
    residual exceeds ``clip`` robust standard deviations (1.4826 x the median absolute
    residual): specular highlights, a wrong part of the outline, a stray object in front.

    Parameters
    ----------
    models, targets : sequence of ndarray, each (H, W, 3)
        Per camera, the rendered model image and the target, linear RGB, the same size.
    masks : sequence of ndarray, each (H, W) bool
        Per camera, the pixels to fit (the body's mask, e.g. eroded by a pixel).
    clip, iterations, min_pixels : float, int, int
        Rejection threshold (robust standard deviations), refits, fewest pixels per camera.

    Returns
    -------
    ndarray, shape (n_cameras, 3)
        The gains; multiply the model (the camera's rendered images) by them.

    Raises
    ------
    ValueError
        When the lists differ in length or shape, or a camera has fewer than ``min_pixels``
        lit pixels in its mask.
    """
    if not (len(models) == len(targets) == len(masks)):
        raise ValueError(f"fit_gains(): {len(models)} models, {len(targets)} targets and {len(masks)} masks")
    gains = np.ones((len(models), 3))
    for c, (m, t, k) in enumerate(zip(models, targets, masks)):
        m, t, k = np.asarray(m, float), np.asarray(t, float), np.asarray(k, bool)
        if m.shape != t.shape or m.shape[:2] != k.shape or m.shape[-1] != 3:
            raise ValueError(f"fit_gains(): camera {c}: model {m.shape}, target {t.shape}, mask {k.shape}")
        for ch in range(3):
            mc, tc = m[..., ch][k], t[..., ch][k]
            keep = mc > 1e-6 * max(float(mc.max(initial=0.0)), 1e-30)
            if keep.sum() < min_pixels:
                raise ValueError(f"fit_gains(): camera {c} has {int(keep.sum())} lit mask pixels, "
                                 f"fewer than {min_pixels}")  # fmt: skip
            for _ in range(iterations + 1):
                g = float(np.dot(tc[keep], mc[keep]) / np.dot(mc[keep], mc[keep]))
                res = tc - g * mc
                sigma = 1.4826 * np.median(np.abs(res[keep])) + 1e-12
                new = keep & (np.abs(res) <= clip * sigma)
                if new.sum() < min_pixels or np.array_equal(new, keep):
                    break
                keep = new
            gains[c, ch] = g
    return gains


def linear_to_lab(rgb) -> np.ndarray:
    """CIE L*a*b* (D65) of linear sRGB / Rec.709 colours (..., 3), via colour-science."""
    import colour

    XYZ = colour.sRGB_to_XYZ(np.clip(np.asarray(rgb, float), 0.0, None), apply_cctf_decoding=False)
    return colour.XYZ_to_Lab(XYZ, colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])


def delta_e_2000(rgb_a, rgb_b) -> np.ndarray:
    """CIEDE2000 colour difference between linear sRGB colours (..., 3) (colour-science)."""
    import colour

    return np.asarray(colour.delta_E(linear_to_lab(rgb_a), linear_to_lab(rgb_b), method="CIE 2000"))


@dataclass(frozen=True)
class ColourSample:
    """Body part reflectances sampled from images (:func:`sample_colours`).

    Attributes
    ----------
    part_names : list of str
        The body mesh's parts (ellipsoids or lofts), in the body file's order.
    reflectance : ndarray, shape (n_parts, 3)
        Linear RGB reflectance: the median over every sampled pixel of every camera; NaN
        for a part no camera saw.
    per_camera : ndarray, shape (n_cameras, n_parts, 3)
        The median of each camera alone; NaN where the camera saw too little of the part.
    pixels : ndarray of int, shape (n_cameras, n_parts)
        Pixels sampled per camera and part, over all fields.
    delta_e : ndarray, shape (n_parts,)
        The largest CIEDE2000 difference between two cameras' medians (0 for a part seen by
        one camera, NaN for one seen by none).
    """

    part_names: list
    reflectance: np.ndarray
    per_camera: np.ndarray
    pixels: np.ndarray
    delta_e: np.ndarray

    def seen(self, min_pixels: int = 1) -> np.ndarray:
        """Parts with at least ``min_pixels`` pixels over all cameras, (n_parts,) bool."""
        return self.pixels.sum(0) >= min_pixels


def shading(renderer, cam: int, spp: int, seed: int, integrator: str = "path") -> np.ndarray:
    """Camera ``cam``'s render of the posed body with white reflectance (H, W, 3): the light
    that reaches the camera per unit reflectance, camera gains applied. The body's own
    colours are restored afterwards."""
    scene = renderer.scene
    scene.set_colours(np.ones((scene.mesh.n_vertices, 3)))
    try:
        return renderer.image(cam, spp=spp, seed=seed, integrator=integrator)
    finally:
        scene.set_colours(None)


def _part_ratios(target, white, labels, n_parts: int, erode: int, min_shading: float, covered=None) -> list:
    """Per part, the (n, 3) ratios target / white at its label pixels, eroded by ``erode``
    pixels (mixed pixels on the part's outline left out) where the shading is lit and, given
    ``covered`` (H, W) bool (the shading body's pixels, the target's foreground), within it,
    eroded alike."""
    from scipy.ndimage import binary_erosion

    lit = white.min(-1) > min_shading
    if covered is not None:
        lit &= binary_erosion(covered, iterations=max(int(erode), 1))
    ratio = np.asarray(target, float) / np.where(white > 0, white, 1.0)
    out = []
    for p in range(n_parts):
        mask = labels == p
        if erode and mask.any():
            mask = binary_erosion(mask, iterations=erode)
        out.append(ratio[mask & lit])
    return out


def sample_colours(renderer, fields, spp: int = 64, seed: int = 0, integrator: str = "path", erode: int = 1,
                   min_pixels: int = 5, min_shading: float = 1e-4, gains=None,
                   shading_renderer=None, foreground=None) -> ColourSample:  # fmt: skip
    """Reflectance of every body part from target images at known poses.

    For each field's pose and each camera, the shading (:func:`shading`) is rendered and
    the target divided by it, pixel by pixel, inside each part's label mask (eroded by
    ``erode`` pixels). The median of those ratios, per channel, is the part's reflectance.
    With ``shading_renderer`` the shading is that renderer's body's (module notes) and only
    pixels that both bodies cover are sampled; with ``foreground``, only the performer's
    pixels of each target (a limb of the initial pose a few pixels beside the performer's
    would otherwise sample the room behind it).

    Parameters
    ----------
    renderer : mitrack.render.renderer.Renderer
        Renders the scene with the body (at the targets' resolution).
    fields : sequence of (q, targets)
        Per field, the pose (n_variables,), metres and radians, and the targets of every
        camera, linear RGB (H, W, 3) each.
    spp, seed, integrator : int, int, str
        Of the shading renders (``path``: the targets' light, interreflections included).
    erode, min_pixels, min_shading : int, int, float
        Outline pixels left out; fewest pixels for a camera's own median; darkest shading
        (image units) divided by.
    gains : ndarray, shape (n_cameras, 3), optional
        Fitted gains (:func:`fit_gains`) the targets are divided by first.
    shading_renderer : mitrack.render.renderer.Renderer, optional
        The same cameras and lights with the body whose shading is divided out: a body of
        the same variables (posed at each field's ``q`` too); default ``renderer``.
    foreground : sequence of sequences of ndarray, optional
        Per field, per camera, the target's performer pixels (H, W) bool
        (:func:`mitrack.score.plate.body_mask`) or None (every pixel).

    Returns
    -------
    ColourSample

    Raises
    ------
    ValueError
        A field without a target (or a foreground) per camera; a shading renderer of other
        cameras or of a body with other variables.
    """
    scene = renderer.scene
    n_cams, n_parts = len(scene.cameras), len(scene.mesh.part_names)
    shader = _check_shader(renderer, shading_renderer)
    pooled = [[[] for _ in range(n_parts)] for _ in range(n_cams)]
    for f, (q, targets) in enumerate(fields):
        if len(targets) != n_cams or (foreground is not None and len(foreground[f]) != n_cams):
            raise ValueError(f"sample_colours(): field {f} needs a target (and a foreground) for each of the "
                             f"{n_cams} cameras")  # fmt: skip
        scene.set_pose(q)
        if shader is not renderer:
            shader.scene.set_pose(q)
        for c in range(n_cams):
            t = np.asarray(targets[c], float) / (1.0 if gains is None else np.asarray(gains, float)[c])
            white = shading(shader, c, spp, seed + 7 * f + c, integrator)
            covered = _covered(None if shader is renderer else shader.mask(c),
                               None if foreground is None else foreground[f][c])  # fmt: skip
            ratios = _part_ratios(t, white, renderer.labels(c), n_parts, erode, min_shading, covered)
            for p, r in enumerate(ratios):
                pooled[c][p].append(r)
    pixels = np.zeros((n_cams, n_parts), int)
    per_camera = np.full((n_cams, n_parts, 3), np.nan)
    reflectance = np.full((n_parts, 3), np.nan)
    for p in range(n_parts):
        every = []
        for c in range(n_cams):
            r = np.concatenate(pooled[c][p]) if pooled[c][p] else np.zeros((0, 3))
            pixels[c, p] = len(r)
            every.append(r)
            if len(r) >= min_pixels:
                per_camera[c, p] = np.median(r, 0)
        every = np.concatenate(every)
        if len(every):
            reflectance[p] = np.median(every, 0)
    return ColourSample(list(scene.mesh.part_names), reflectance, per_camera, pixels, _camera_spread(per_camera))


def _covered(*masks):
    """The pixels every given (H, W) bool mask holds (None: no mask given)."""
    given = [np.asarray(m, bool) for m in masks if m is not None]
    return np.logical_and.reduce(given) if given else None


def _check_shader(renderer, shading_renderer):
    """``shading_renderer`` (or ``renderer``), checked to render the same views of a body
    posed by the same variables."""
    if shading_renderer is None or shading_renderer is renderer:
        return renderer
    a, b = renderer.scene, shading_renderer.scene
    if [c.size for c in a.cameras] != [c.size for c in b.cameras]:
        raise ValueError("sample_colours(): the shading renderer's cameras differ from the renderer's "
                         f"({[c.size for c in b.cameras]} against {[c.size for c in a.cameras]})")  # fmt: skip
    if b.body is None or list(b.body.variables.names) != list(a.body.variables.names):
        raise ValueError("sample_colours(): the shading body's variables differ from the tracking body's")
    return shading_renderer


def _camera_spread(per_camera: np.ndarray) -> np.ndarray:
    """Per part, the largest CIEDE2000 between two cameras' colours (n_parts,)."""
    n_cams, n_parts = per_camera.shape[:2]
    out = np.full(n_parts, np.nan)
    for p in range(n_parts):
        seen = [c for c in range(n_cams) if np.all(np.isfinite(per_camera[c, p]))]
        if len(seen) == 1:
            out[p] = 0.0
        elif seen:
            out[p] = max(float(delta_e_2000(per_camera[a, p], per_camera[b, p]))
                         for i, a in enumerate(seen) for b in seen[i + 1 :])  # fmt: skip
    return out


def log_gains(log_m, iterations: int, across_cameras=np.nanmedian) -> np.ndarray:
    """Per-camera log gains from ``log_m`` (n_cameras, n_items, 3), NaN where a camera does not
    see an item: ``log m[c, k] = log g[c] + log L[k]`` solved by alternating an item's value
    over its cameras (``across_cameras``, a NaN-skipping reduction) with a camera's median over
    its items, ``iterations`` rounds at most; scaled to a mean of 0 per channel over the
    cameras. A camera that sees no item keeps log gain 0. Returns (n_cameras, 3)."""
    log_m = np.asarray(log_m, float)
    log_g = np.zeros((log_m.shape[0], 3))
    for _ in range(iterations):
        with warnings.catch_warnings():  # items or cameras without a value give NaN, quietly
            warnings.simplefilter("ignore", RuntimeWarning)
            log_l = across_cameras(log_m - log_g[:, None], axis=0)  # (n_items, 3)
            new = np.nanmedian(log_m - log_l[None], axis=1)
        new = np.where(np.isfinite(new), new, 0.0)
        new = new - new.mean(0)
        if np.allclose(new, log_g, rtol=0.0, atol=1e-9):
            return new
        log_g = new
    return log_g


@dataclass(frozen=True)
class Photometry:
    """What :func:`fit_photometry` found.

    Attributes
    ----------
    gains : ndarray, shape (n_cameras, 3)
        Per-camera, per-channel gains relative to the scene's (geometric mean 1 per channel
        over the cameras): multiply the scene's ``channel_gains`` by them.
    before, after : ColourSample
        The colours sampled without and with the gains (``after`` is the result).
    """

    gains: np.ndarray
    before: ColourSample
    after: ColourSample


def fit_photometry(renderer, fields, spp: int = 64, seed: int = 0, integrator: str = "path",
                   min_pixels: int = 20, iterations: int = 20, shading_renderer=None,
                   foreground=None) -> Photometry:  # fmt: skip
    """Gains and colours together, for footage whose body colours are unknown.

    Colours and gains are only known up to a common factor per channel: a brighter camera and
    a lighter shirt look the same. So the colours are sampled with no gains
    (:func:`sample_colours`), and each camera's gain is what its part colours share against
    the other cameras': with ``r[c, p]`` camera ``c``'s median of part ``p`` (parts with at
    least ``min_pixels`` pixels in the camera), ``log r[c, p] = log g[c] + log rho[p]`` is
    solved robustly by alternating medians (``iterations`` rounds), the gains scaled to a
    geometric mean of 1 per channel (the scene's exposures keep the absolute level). The
    colours are then sampled again with the gains divided out. (A render with the consensus
    colours and :func:`fit_gains` through the whole mask was biased by the parts one camera
    sees alone, whose colour is that camera's.)

    Parameters are those of :func:`sample_colours`; the renderer's body keeps its colours.
    """
    kw = dict(min_pixels=min_pixels, shading_renderer=shading_renderer, foreground=foreground)
    before = sample_colours(renderer, fields, spp, seed, integrator, **kw)
    log_r = np.log(np.clip(before.per_camera, 1e-9, None))  # (n_cameras, n_parts, 3), NaN: unseen
    gains = np.exp(log_gains(log_r, iterations, np.nanmean))
    after = sample_colours(renderer, fields, spp, seed, integrator, gains=gains, **kw)
    return Photometry(gains, before, after)


def write_body_colours(body_path, reflectance, out, note: str = ""):
    """Write the body file ``body_path`` to ``out`` with its parts' colours replaced.

    Parameters
    ----------
    body_path, out : str or Path
    reflectance : ndarray, shape (n_parts, 3)
        Linear RGB per part in the body file's order (ellipsoids, then lofts); NaN rows
        keep the file's colour. Clipped to [0, 1].
    note : str
        Appended to the body's description.
    """
    import tomllib
    from pathlib import Path

    import tomli_w

    from ..io.files import atomic_write_text

    body_path, out = Path(body_path), Path(out)
    with open(body_path, "rb") as f:
        doc = tomllib.load(f)
    rows = doc.get("ellipsoid", []) + doc.get("loft", [])
    reflectance = np.asarray(reflectance, float)
    if len(rows) != len(reflectance):
        raise ValueError(f"write_body_colours(): {body_path} has {len(rows)} parts, {len(reflectance)} colours given")
    for row, rgb in zip(rows, reflectance):
        if np.all(np.isfinite(rgb)):
            row["colour"] = [round(float(v), 6) for v in np.clip(rgb, 0.0, 1.0)]
    body = doc.setdefault("body", {})
    body["description"] = (body.get("description", "") + " " + note).strip()
    header = (f"# Written by mitrack colours (mitrack.score.photometric) from {body_path.as_posix()}: part colours\n"
              "# sampled from images (linear RGB reflectances). Format: docs/formats.md.\n")  # fmt: skip
    atomic_write_text(out, header + tomli_w.dumps(doc))
    return out
