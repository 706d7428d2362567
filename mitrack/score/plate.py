"""Real backgrounds: the target put into the rendered room through a background plate.

The scene renders the room only as far as it is modelled (floor, lights, ambient): a real
room's clutter, posters and cupboards are not in it. Where a camera has a *plate* (a photo
of the room without the performer, :attr:`mitrack.data.dataset.Dataset.plates`), the target
is compared with renders after differential compositing (Debevec 1998) done on the target's
side. Per pixel, with ``T`` the target, ``P`` the real plate and ``E`` the render of the
modelled room without the body (the tracker's empty-studio render)::

    T' = T                 on the performer's pixels (the target's foreground, shadows left out)
    T' = T * E / P         elsewhere: the room's pixels, and the body's cast shadows

Off the body, ``T / P`` is the ratio by which the performer changes the room (1 on the bare
room, below 1 in a cast shadow); ``T'`` carries that ratio onto the rendered room, so the
real shadow darkens the rendered floor and the clutter is gone. This is the usual composite
``C = R * P / E`` of a render ``R`` with the body into the plate, seen from the other side:
on every room pixel ``|C - T| = (P / E) |R - T'|``, the same comparison up to a fixed weight.
It is done on the target because ``T'`` does not depend on the pose: every part of the score
(the windows, the AD boxes, the loss check, the part silhouettes) takes ``T'`` and ``E`` as
it takes a synthetic target and its plate, and no render of the room is needed per pose.
The two differ only where the target's body mask and the model's disagree (a model pixel
on a room pixel is compared with the rendered room instead of the clutter: either way a
miss that costs).

Without a plate the score assumes that the scene renders the room as the cameras see it
(synthetic datasets, or a studio modelled wall by wall).
"""

from __future__ import annotations

import numpy as np

from .difference import foreground

#: Plate pixels darker than this (linear) carry no ratio: the black corners that
#: undistortion leaves, or a lamp's unlit wall. There ``T'`` is the rendered room.
DARK = 2e-3
#: Largest ratio ``T / P`` off the body: above it is noise on a dark plate pixel (the body's
#: own pixels, brighter than the plate, are in the mask).
MAX_RATIO = 2.0
#: Closing radius (pixels) of the performer's mask: fills single pixels of the body that
#: happen to match the clutter behind them.
CLOSE_PX = 1


def body_mask(target: np.ndarray, plate: np.ndarray, close_px: int = CLOSE_PX) -> np.ndarray:
    """The performer's pixels (H, W) bool: the target's foreground against the real plate
    without its cast shadows (:func:`mitrack.score.difference.foreground`), closed by
    ``close_px`` pixels."""
    import cv2

    fg = foreground(target, plate, shadows=False).astype(np.uint8)
    if close_px > 0 and fg.any():
        k = 2 * int(close_px) + 1
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return fg.astype(bool)


def into_rendered_room(target: np.ndarray, plate: np.ndarray, rendered_plate: np.ndarray,
                       mask: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """The target with its room replaced by the rendered room (module notes), (H, W, 3) float32.

    Parameters
    ----------
    target, plate : ndarray, (H, W, 3)
        Linear RGB: the target image and the camera's real background plate, the same size.
    rendered_plate : ndarray, (H, W, 3)
        Linear RGB render of the modelled room without the body, through the same camera.
    mask : ndarray, (H, W) bool, optional
        The performer's pixels (default: :func:`body_mask`).

    Raises
    ------
    ValueError
        The images differ in size, or hold a value that is not finite.
    """
    t, p, e = (np.asarray(a, np.float32) for a in (target, plate, rendered_plate))
    if not (t.shape == p.shape == e.shape) or t.ndim != 3:
        raise ValueError(f"into_rendered_room(): shapes differ: {t.shape}, {p.shape}, {e.shape}")
    for name, a in (("target", t), ("plate", p), ("rendered plate", e)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"into_rendered_room(): the {name} holds values that are not finite")
    mask = body_mask(t, p) if mask is None else np.asarray(mask, bool)
    lit = p > DARK
    ratio = np.where(lit, np.clip(t / np.where(lit, p, 1.0), 0.0, MAX_RATIO), 1.0)
    out = np.where(mask[..., None], t, e * ratio)
    return np.ascontiguousarray(out, dtype=np.float32)
