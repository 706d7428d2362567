"""Tracked against known values: the paper's Table 1 for every tracked variable.

``track.csv`` and ``truth.csv`` share their columns (``frame``, ``time_s``, ``NAME_m`` or
``NAME_deg``); errors are tracked minus truth at the frames both contain, reported in
millimetres and degrees.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from ..io.toml import InputError

#: Yeadon, Trewartha & Knight (2004), Table 1: range, max error, RMS error (mm or deg).
PAPER_TABLE1 = {
    "pelvis_vertical": (790, 8, 4), "pelvis_ap": (980, 9, 5), "pelvis_lateral": (10, 5, 2),
    "somersault": (282, 0.7, 0.4), "tilt": (6, 1.4, 0.5), "twist": (175, 1.0, 0.4),
    "l_arm_abduction": (130, 1.1, 0.7), "r_arm_abduction": (130, 0.9, 0.4),
    "l_thigh_elevation": (40, 2.9, 1.1), "r_thigh_elevation": (40, 2.5, 1.0),
}  # fmt: skip


def _read(path: Path) -> tuple[list[str], list[dict]]:
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        rows = list(r)
        if not r.fieldnames or "frame" not in r.fieldnames:
            raise InputError(f"{path}: no 'frame' column")
        return list(r.fieldnames), rows


def evaluate(run: str | Path, truth: str | Path, variables: list[str] | None = None) -> dict:
    """Range, max and RMS error of every tracked variable.

    Parameters
    ----------
    run : str or Path
        Run folder (with ``track.csv`` and ``run.json``) or a ``track.csv``.
    truth : str or Path
        ``truth.csv`` of the dataset.
    variables : list of str, optional
        Variables to report (default: the run's tracked variables).

    Returns
    -------
    dict
        ``{"frames": N, "variables": {NAME: {"unit", "range", "max_error", "rms_error"}},
        "seconds_per_frame": x, "renders_per_frame": x}`` (mm or deg). When the run folder
        has a flight fit (``run.json`` ``flight_fit``), also ``"flight_fit": {"file",
        "residual_rms_mm", "variables": {NAME: ...}}`` for the translations it moved.
    """
    run = Path(run)
    track_csv = run / "track.csv" if run.is_dir() else run
    run_json = track_csv.parent / "run.json"
    info = json.loads(run_json.read_text()) if run_json.is_file() else {}
    th, trows = _read(Path(truth))
    rh, rrows = _read(track_csv)
    if variables is None:
        variables = info.get("tracked") or [c[:-3] for c in rh if c.endswith("_se_m") or c.endswith("_se_deg")]
    errors, n = _errors(track_csv, rh, rrows, truth, th, trows, variables)
    result = {
        "frames": n,
        "variables": errors,
        "seconds_per_frame": info.get("seconds_per_field"),
        "renders_per_frame": info.get("renders_per_field"),
    }
    fit = info.get("flight_fit")
    if run.is_dir() and fit and (run / fit["file"]).is_file():
        fh, frows = _read(run / fit["file"])
        moved = [n for n in variables if f"{n}_m" in rh]  # the fit moves translations only
        errors, _ = _errors(run / fit["file"], fh, frows, truth, th, trows, moved)
        result["flight_fit"] = {"file": fit["file"], "residual_rms_mm": fit["residual_rms_mm"], "variables": errors}
    return result


def _errors(track_csv, rh, rrows, truth, th, trows, variables) -> tuple[dict, int]:
    """Range, max and RMS error (mm, deg) of ``variables``, and the number of frames compared."""
    tmap = {int(r["frame"]): r for r in trows}
    frames = [int(r["frame"]) for r in rrows if int(r["frame"]) in tmap]
    if not frames:
        raise InputError(f"{track_csv}: no frame in common with {truth}")
    out = {}
    for name in variables:
        col = next((c for c in (f"{name}_m", f"{name}_deg") if c in rh and c in th), None)
        if col is None:
            raise InputError(f"{track_csv}: variable {name!r} missing here or in {truth}")
        unit, scale = ("mm", 1000.0) if col.endswith("_m") else ("deg", 1.0)
        tr = np.array([float(r[col]) for r in rrows if int(r["frame"]) in tmap]) * scale
        tv = np.array([float(tmap[f][col]) for f in frames]) * scale
        e = tr - tv
        out[name] = {"unit": unit, "range": float(np.ptp(tv)), "max_error": float(np.abs(e).max()),
                     "rms_error": float(math.sqrt(np.mean(e**2)))}  # fmt: skip
    return out, len(frames)


def table(result: dict, paper: bool = True) -> str:
    """The evaluation as a text table, beside the paper's Table 1 where it has the variable."""
    fit = result.get("flight_fit", {}).get("variables", {})
    head = f"{'variable':20s} {'unit':4s} {'range':>8s} {'max err':>8s} {'RMS err':>8s}"
    if fit:
        head += f" {'flight fit':>11s}"
    if paper:
        head += f"  | paper: {'range':>6s} {'max':>5s} {'RMS':>5s}"
    lines = [head, "-" * len(head)]
    for name, v in result["variables"].items():
        line = f"{name:20s} {v['unit']:4s} {v['range']:8.1f} {v['max_error']:8.2f} {v['rms_error']:8.2f}"
        if fit:
            f = fit.get(name)
            line += f" {f['max_error']:5.2f}/{f['rms_error']:5.2f}" if f else " " * 12
        if paper and name in PAPER_TABLE1:
            r, m, s = PAPER_TABLE1[name]
            line += f"  |        {r:6g} {m:5g} {s:5g}"
        lines.append(line)
    spf, rpf = result.get("seconds_per_frame"), result.get("renders_per_frame")
    if spf is not None:
        lines.append(f"{result['frames']} frames; {spf:.1f} s and {rpf:.0f} renders (one camera each) per frame")
    if fit:
        r = result["flight_fit"]["residual_rms_mm"]
        lines.append(
            f"flight fit (max/RMS error, {result['flight_fit']['file']}): the airborne fields moved onto "
            f"one mass-centre parabola; its residuals {r[0]:.1f} / {r[1]:.1f} / {r[2]:.1f} mm (x / y / z)"
        )
    return "\n".join(lines)
