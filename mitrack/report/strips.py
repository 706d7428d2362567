"""The images of a report's strips: video, model and video through the model's mask per field.

A run tracked with ``[track] save_images`` holds ``images/<camera>/<frame>_model.png`` and
``<frame>_through_mask.png``; those are used as they are. For a run without them the model
is rendered at the tracked pose by the tracker's own image writer
(:meth:`mitrack.track.tracker.Tracker.save_images`) at the run's render scale, into the
report folder's ``images/``, so the strips show what the tracker saw. The video image is the
dataset's image at the same size (decoded, resized with area averaging, encoded as sRGB).
All three are cropped to the body (the model's mask, with a margin: :func:`crop_box`).
Rendering needs the backend initialised (:func:`mitrack.render.backend.init`) by the caller.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["strip_frames", "strip_images", "render_scale", "crop_box"]

#: Render scale of a run whose ``run.json`` records none (the tracker's default).
DEFAULT_SCALE = 0.5


def strip_frames(frames, n: int) -> list[int]:
    """``n`` frames evenly spaced over ``frames`` (first and last included), in order."""
    frames = [int(f) for f in frames]
    if n <= 0 or not frames:
        return []
    idx = np.unique(np.round(np.linspace(0, len(frames) - 1, min(n, len(frames)))).astype(int))
    return [frames[i] for i in idx]


def render_scale(info: dict) -> float:
    """The render scale a run's ``run.json`` records (``config.render.scale``, or the flat
    ``config.scale`` of older runs), else :data:`DEFAULT_SCALE`."""
    config = info.get("config") or {}
    render = config.get("render") if isinstance(config.get("render"), dict) else config
    scale = render.get("scale", DEFAULT_SCALE)
    return float(scale) if isinstance(scale, (int, float)) and scale > 0 else DEFAULT_SCALE


def crop_box(mask: np.ndarray, margin: float = 0.25, aspect: float = 0.75) -> tuple[int, int, int, int]:
    """``(y0, y1, x0, x1)``: the bounding box of ``mask`` (H, W) grown by ``margin`` of its size
    and widened to ``aspect`` (width / height) at least, within the image; the whole image
    when the mask is empty."""
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    if not ys.size:
        return 0, h, 0, w
    cy, cx = (ys.min() + ys.max() + 1) / 2, (xs.min() + xs.max() + 1) / 2
    bh = (ys.max() - ys.min() + 1) * (1 + 2 * margin)
    bw = (xs.max() - xs.min() + 1) * (1 + 2 * margin)
    bh, bw = max(bh, bw / aspect, 16), max(bw, bh * aspect, 12)
    y0, x0 = int(max(0, round(cy - bh / 2))), int(max(0, round(cx - bw / 2)))
    return y0, int(min(h, round(cy + bh / 2))), x0, int(min(w, round(cx + bw / 2)))


def _saved(folder: Path, cam: str, frame: int) -> tuple[Path, Path]:
    d = folder / "images" / cam
    return d / f"{frame:04d}_model.png", d / f"{frame:04d}_through_mask.png"


def _render(run, frames: list[int], out: Path) -> None:
    """Model and through-mask images of ``frames`` at the run's render scale, into ``out/images``."""
    from ..track.config import RenderSettings, TrackConfig
    from ..track.tracker import FieldResult, Tracker

    config = TrackConfig(render=RenderSettings(scale=render_scale(run.info)))
    tracker = Tracker(run.dataset, config, log=lambda line: None)
    for f in frames:
        q = run.q[list(run.frames).index(f)]
        tracker.save_images(out, FieldResult(f, [float(x) for x in q], 0.0, {}, 0.0, 0, 0))


def strip_images(run, frames: list[int], out: Path, render: bool = True) -> tuple[dict, str]:
    """The strips' images per camera, and where the model images came from.

    Parameters
    ----------
    run : mitrack.report.compare.RunData
    frames : list of int
        Fields to show (:func:`strip_frames`).
    out : Path
        The report folder (rendered images go to ``out/images``).
    render : bool
        Render the fields the run saved no images of (else those strips are left out).

    Returns
    -------
    strips : dict
        ``{camera: [(frame, flagged, {"video", "model", "through_mask"}), ...]}``, 8-bit
        RGB images (H, W, 3); empty when there is nothing to show.
    note : str
        Where the images came from, or why there are none.
    """
    from ..io.files import encode_srgb8, read_image

    ds = run.dataset
    if not frames:
        return {}, "no strips asked for (--strip-fields 0)"
    have_video = all(ds.image_path(f, c).is_file() for f in frames for c in range(len(ds.cameras)))
    saved = all(p.is_file() for f in frames for cam in ds.cameras for p in _saved(run.folder, cam, f))
    if saved:
        source, note = run.folder, f"model images saved by the run ({run.folder / 'images'})"
    elif not have_video:
        return {}, f"no strips: the run saved no images and the dataset's images are missing ({ds.root})"
    elif not render:
        return {}, "no strips: the run saved no images (rendering them was not asked for)"
    else:
        _render(run, frames, out)
        source = out
        note = f"model rendered at the tracked poses, render scale {render_scale(run.info):g} ({out / 'images'})"
    flagged = {int(f) for f, g in zip(run.frames, run.flags) if g}
    strips = {}
    for c, cam in enumerate(ds.cameras):
        row = []
        for f in frames:
            model_p, mask_p = _saved(source, cam, f)
            model = read_image(model_p)
            video = None
            if have_video:
                video = encode_srgb8(ds.target(f, c, size=(model.shape[1], model.shape[0])))
            through = read_image(mask_p)
            y0, y1, x0, x1 = crop_box(through.max(axis=2) > 0)
            images = {"video": video, "model": model, "through_mask": through}
            images = {k: None if im is None else im[y0:y1, x0:x1] for k, im in images.items()}
            row.append((f, f in flagged, images))
        strips[cam] = row
    return strips, note
