"""The figures of a comparison report (matplotlib, Agg backend; PNG and SVG files).

- time histories of every compared variable: tracked (line), digitised (dots), repeat
  (crosses), the flagged fields shaded (the paper's Figures 8-10); metres and degrees;
- joint-centre differences: RMS per joint centre (mm), with the digitising precision beside;
- image strips per camera: for a few fields, the video image, the model and the video
  through the model's mask (the paper's Figures 5-7); a flagged field's title is red.

Matplotlib is used through its object API on an Agg canvas (``matplotlib.figure.Figure``),
so importing this module sets no global backend.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["time_histories", "joint_bars", "image_strip"]

#: Colours of tracked, digitised and repeat data, and of flagged fields.
TRACKED, DIGITISED, REPEAT, FLAGGED = "#1f4e9c", "#d2691e", "#2e8b57", "#c0392b"


def _figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, stem: Path, svg: bool = True) -> list[Path]:
    """Write ``stem.png`` (and ``stem.svg``); the paths written."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png")]
    fig.savefig(paths[0], dpi=100)
    if svg:
        paths.append(stem.with_suffix(".svg"))
        fig.savefig(paths[1])
    return paths


def _shade_flags(ax, frames, flagged) -> None:
    for f in flagged:
        ax.axvspan(f - 0.5, f + 0.5, color=FLAGGED, alpha=0.15, lw=0)


def time_histories(series: dict, flagged, stem: Path, ncols: int = 3) -> list[Path]:
    """One panel per variable: tracked and digitised (and repeat) against the frame number.

    Parameters
    ----------
    series : dict
        ``{NAME: {"unit", "frames", "tracked", "digitised"[, "repeat"]}}`` as
        :func:`mitrack.report.compare.compare` gives (m or deg, None where absent).
    flagged : list of int
        Frames the run flagged (shaded).
    stem : Path
        Files ``stem.png`` and ``stem.svg``.
    """
    from matplotlib.ticker import MaxNLocator

    names = list(series)
    nrows = max(1, math.ceil(len(names) / ncols))
    fig = _figure(4.0 * ncols, 2.4 * nrows)
    for k, name in enumerate(names):
        s = series[name]
        ax = fig.add_subplot(nrows, ncols, k + 1)
        f = np.asarray(s["frames"])
        ax.plot(f, s["tracked"], "-", color=TRACKED, lw=1.5, label="tracked")
        for key, style, colour in (("digitised", "o", DIGITISED), ("repeat", "x", REPEAT)):
            if key in s:
                y = np.array([np.nan if v is None else v for v in s[key]], float)
                ax.plot(f, y, style, color=colour, ms=4, label=key)
        _shade_flags(ax, f, flagged)
        ax.set_title(f"{name} ({s['unit']})", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best")
        if k >= len(names) - ncols:
            ax.set_xlabel("frame", fontsize=8)
    fig.tight_layout()
    return _save(fig, stem)


def joint_bars(joints: dict, stem: Path) -> list[Path]:
    """RMS difference per joint centre (mm), the digitising precision beside it when known."""
    names = list(joints)
    fig = _figure(7.0, 0.28 * len(names) + 1.2)
    ax = fig.add_subplot(1, 1, 1)
    y = np.arange(len(names))
    has_p = any("precision_rms_mm" in v for v in joints.values())
    h = 0.4 if has_p else 0.7
    ax.barh(y - (h / 2 if has_p else 0), [joints[n]["rms_mm"] for n in names], h, color=TRACKED,
            label="tracked - digitised")  # fmt: skip
    if has_p:
        ax.barh(y + h / 2, [joints[n].get("precision_rms_mm", np.nan) for n in names], h, color=REPEAT,
                label="repeat - digitised (precision)")  # fmt: skip
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("RMS distance (mm)", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return _save(fig, stem)


def image_strip(camera: str, fields: list, stem: Path) -> list[Path]:
    """A camera's strip: a column per field, rows video, model, video through the model's mask.

    Parameters
    ----------
    camera : str
    fields : list of (int, bool, dict)
        ``(frame, flagged, {"video", "model", "through_mask"})`` with 8-bit RGB images
        (H, W, 3); a missing image is None.
    stem : Path
        File ``stem.png`` (no SVG: these are photographs).
    """
    rows = ("video", "model", "through_mask")
    h, w = next(im.shape[:2] for _, _, ims in fields for im in ims.values() if im is not None)
    width = 1.9 * len(fields)
    fig = _figure(width + 0.6, 3 * 1.9 * h / w + 0.5)
    for c, (frame, flagged, images) in enumerate(fields):
        for r, key in enumerate(rows):
            ax = fig.add_subplot(3, len(fields), r * len(fields) + c + 1)
            im = images.get(key)
            if im is not None:
                ax.imshow(im, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"field {frame}" + (" (flagged)" if flagged else ""), fontsize=8,
                             color=FLAGGED if flagged else "black")  # fmt: skip
            if c == 0:
                ax.set_ylabel(key.replace("_", " "), fontsize=8)
    fig.suptitle(f"camera {camera}", fontsize=9)
    fig.tight_layout()
    return _save(fig, stem, svg=False)
