"""Colour transfer curves: encoded camera values <-> linear RGB.

Used on both sides of the score: by the datasets that decode their images and by the
synthesis that encodes its renders, so they live below both.
"""

from __future__ import annotations

import numpy as np

TRANSFERS = ("sRGB", "BT.709", "linear")


def decode(image: np.ndarray, transfer: str = "sRGB") -> np.ndarray:
    """Encoded camera image -> linear RGB float32 (H, W, 3) in [0, 1].

    Parameters
    ----------
    image : ndarray, uint8 / uint16 / float
        Integer images are scaled to [0, 1] first.
    transfer : str
        ``sRGB`` (IEC 61966-2-1), ``BT.709`` (camera OETF of PAL/HD video) or ``linear``.
    """
    import colour

    img = np.asarray(image)
    if img.dtype == np.uint8:
        v = img.astype(np.float64) / 255.0
    elif img.dtype == np.uint16:
        v = img.astype(np.float64) / 65535.0
    else:
        v = img.astype(np.float64)
    if transfer == "sRGB":
        v = colour.cctf_decoding(v, function="sRGB")
    elif transfer == "BT.709":
        v = colour.oetf_inverse(v, function="ITU-R BT.709")
    elif transfer != "linear":
        raise ValueError(f"decode(): transfer must be one of {TRANSFERS}, got {transfer!r}")
    return np.asarray(v, np.float32)


def encode(linear: np.ndarray, transfer: str = "sRGB") -> np.ndarray:
    """Linear RGB -> encoded values in [0, 1] (inverse of :func:`decode`), float64."""
    import colour

    v = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    if transfer == "sRGB":
        return colour.cctf_encoding(v, function="sRGB")
    if transfer == "BT.709":
        return colour.oetf(v, function="ITU-R BT.709")
    if transfer == "linear":
        return v
    raise ValueError(f"encode(): transfer must be one of {TRANSFERS}, got {transfer!r}")
