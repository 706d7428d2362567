"""Tracked against known values: the paper's Table 1 for every tracked variable.

``track.csv`` and ``truth.csv`` share their columns (``frame``, ``time_s``, ``NAME_m`` or
``NAME_deg``); errors are tracked minus truth, reported in millimetres and degrees. Both
files must hold the same frames with the same times (up to one constant offset: a dataset
cut from a longer motion counts time from its own first frame) and finite numbers; a
comparison on the frames in common must be asked for (``common_frames``).
"""

from __future__ import annotations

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


#: Largest disagreement of two files' frame times (seconds, after removing a constant offset).
TIME_TOLERANCE_S = 1e-6


class _Table:
    """A ``track.csv``-like file: frame numbers, times and the text of every cell, checked.

    ``frame`` must hold strictly increasing integers and ``time_s`` finite numbers; the
    pose columns are turned into numbers (finite, no text) by :meth:`column` when compared.
    """

    def __init__(self, path: Path):
        from ..io.files import read_csv_rows
        from ..io.validate import parse_integer, parse_number

        self.path = Path(path)
        self.header, self.rows = read_csv_rows(self.path)
        for key in ("frame", "time_s"):
            if key not in self.header:
                raise InputError(f"{self.path}: missing column {key!r} (header: {', '.join(self.header)})")
        if not self.rows:
            raise InputError(f"{self.path}: no rows")
        self.frames = [parse_integer(r["frame"], f"{self.path}: row {line}: frame") for line, r in self.rows]
        self.times = [parse_number(r["time_s"], f"{self.path}: row {line}: time_s") for line, r in self.rows]
        for i in range(1, len(self.frames)):
            if self.frames[i] <= self.frames[i - 1]:
                raise InputError(f"{self.path}: row {self.rows[i][0]}: frame {self.frames[i]} does not "
                                 f"follow frame {self.frames[i - 1]}")  # fmt: skip
        self.index = {f: i for i, f in enumerate(self.frames)}

    def column(self, col: str, frames: list[int]) -> np.ndarray:
        """Values of ``col`` at ``frames`` (each a finite number, else an InputError)."""
        from ..io.validate import parse_number

        out = []
        for f in frames:
            line, row = self.rows[self.index[f]]
            out.append(parse_number(row[col], f"{self.path}: row {line}: {col}"))
        return np.array(out)


def _common_frames(track: _Table, truth: _Table, common_frames: bool) -> list[int]:
    """Frames both files hold, refusing different frame sets (unless ``common_frames``) and
    frame times that do not agree up to one constant offset."""
    frames = [f for f in track.frames if f in truth.index]
    if not frames:
        raise InputError(f"{track.path}: no frame in common with {truth.path}")
    if not common_frames and (len(frames) != len(track.frames) or len(frames) != len(truth.frames)):
        only_track = [f for f in track.frames if f not in truth.index]
        only_truth = [f for f in truth.frames if f not in track.index]
        extra = (f"frames {_span(only_track)} only in {track.path}" if only_track
                 else f"frames {_span(only_truth)} only in {truth.path}")  # fmt: skip
        raise InputError(f"{track.path}: frame: {len(track.frames)} frames, {truth.path} has "
                         f"{len(truth.frames)} ({extra}); --common-frames compares the "
                         f"{len(frames)} in common")  # fmt: skip
    t_run = np.array([track.times[track.index[f]] for f in frames])
    t_true = np.array([truth.times[truth.index[f]] for f in frames])
    off = (t_run - t_run[0]) - (t_true - t_true[0])
    bad = np.flatnonzero(np.abs(off) > TIME_TOLERANCE_S + 1e-6 * np.abs(t_true - t_true[0]))
    if bad.size:
        k = int(bad[0])
        line = track.rows[track.index[frames[k]]][0]
        raise InputError(f"{track.path}: row {line}: time_s {t_run[k]:.9g} of frame {frames[k]} does not match "
                         f"{truth.path} ({t_true[k]:.9g}, relative to frame {frames[0]}): "
                         "a truth of another dataset?")  # fmt: skip
    return frames


def _span(frames: list[int]) -> str:
    return f"{frames[0]}..{frames[-1]}" if len(frames) > 1 else str(frames[0])


def evaluate(run: str | Path, truth: str | Path, variables: list[str] | None = None,
             common_frames: bool = False) -> dict:  # fmt: skip
    """Range, max and RMS error of every tracked variable.

    Parameters
    ----------
    run : str or Path
        Run folder (with ``track.csv`` and ``run.json``) or a ``track.csv``.
    truth : str or Path
        ``truth.csv`` of the dataset.
    variables : list of str, optional
        Variables to report (default: the run's tracked variables).
    common_frames : bool
        Compare the frames both files hold. Without it the two files must hold the same
        frames (a run of part of a dataset, or a truth of another one, is refused).

    Returns
    -------
    dict
        ``{"frames": N, "variables": {NAME: {"unit", "range", "max_error", "rms_error"}},
        "seconds_per_frame": x, "renders_per_frame": x}`` (mm or deg). ``frames`` is the
        number compared; with ``common_frames`` also ``"frames_in": {"track": n, "truth":
        n}``. When the run folder has a flight fit (``run.json`` ``flight_fit``), also
        ``"flight_fit": {"file", "residual_rms_mm", "variables": {NAME: ...}}`` for the
        translations it moved.

    Raises
    ------
    InputError
        Naming the file, row and column: a value that is not a finite number, frame numbers
        that are not increasing integers, different frames (without ``common_frames``),
        frame times that disagree, a variable missing from either file.
    """
    run = Path(run)
    track_csv = run / "track.csv" if run.is_dir() else run
    run_json = track_csv.parent / "run.json"
    info = {}
    if run_json.is_file():
        try:
            info = json.loads(run_json.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{run_json}: malformed JSON: {exc}") from None
    true = _Table(Path(truth))
    tracked = _Table(track_csv)
    if variables is None:
        variables = info.get("tracked") or [c.rsplit("_se_", 1)[0] for c in tracked.header
                                             if c.endswith(("_se_m", "_se_deg"))]  # fmt: skip
    frames = _common_frames(tracked, true, common_frames)
    result = {
        "frames": len(frames),
        "variables": _errors(tracked, true, frames, variables),
        "seconds_per_frame": info.get("seconds_per_field"),
        "renders_per_frame": info.get("renders_per_field"),
    }
    if common_frames:
        result["frames_in"] = {"track": len(tracked.frames), "truth": len(true.frames)}
    fit = info.get("flight_fit")
    if run.is_dir() and fit and (run / fit["file"]).is_file():
        fitted = _Table(run / fit["file"])
        moved = [n for n in variables if f"{n}_m" in tracked.header]  # the fit moves translations only
        fit_frames = _common_frames(fitted, true, True)
        errors = _errors(fitted, true, fit_frames, moved)
        result["flight_fit"] = {"file": fit["file"], "residual_rms_mm": fit["residual_rms_mm"], "variables": errors}
    return result


def _errors(tracked: _Table, true: _Table, frames: list[int], variables) -> dict:
    """Range, max and RMS error (mm, deg) of ``variables`` at ``frames``."""
    out = {}
    for name in variables:
        col = next((c for c in (f"{name}_m", f"{name}_deg") if c in tracked.header and c in true.header), None)
        if col is None:
            raise InputError(f"{tracked.path}: variable {name!r} missing here or in {true.path}")
        unit, scale = ("mm", 1000.0) if col.endswith("_m") else ("deg", 1.0)
        tr = tracked.column(col, frames) * scale
        tv = true.column(col, frames) * scale
        e = tr - tv
        out[name] = {"unit": unit, "range": float(np.ptp(tv)), "max_error": float(np.abs(e).max()),
                     "rms_error": float(math.sqrt(np.mean(e**2)))}  # fmt: skip
    return out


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
