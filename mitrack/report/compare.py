"""The numbers of a comparison report: a run against digitised data (the paper's Table 2).

Differences are *tracked minus digitised* on the frames both hold. A variable's difference
is taken in its display unit (metres -> reported in millimetres, degrees in degrees; angles
wrapped into [-180, 180) deg, so 179 against -179 is 2 deg). Joint centres (the segment
origins of :data:`mitrack.body.points.JOINT_CENTRES`) are the tracking body posed at the
tracked poses against the digitised points (landmark input) or the tracking body posed at
the digitised poses (pose-variable input); distances in the lab frame, millimetres.

The digitising *precision* is the difference of a second digitisation of the same footage
(``--repeat``) from the first, on the frames both hold: its RMS and max, per variable and
per joint centre, in the same units. (If the two digitisations' errors are independent and
alike, one digitisation's own RMS error is that RMS divided by sqrt(2); the report gives the
difference itself, as the paper's Table 2 does.)
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import InputError

__all__ = ["RunData", "load_run", "compare"]


@dataclass(frozen=True)
class RunData:
    """A tracked run as the report reads it.

    Attributes
    ----------
    folder : Path
        The run folder.
    info : dict
        ``run.json`` (empty when the folder has none).
    dataset : mitrack.data.dataset.Dataset
    body : BodyModel
        The dataset's tracking body.
    frames : ndarray of int, shape (F,)
    times : ndarray, shape (F,)
        Seconds.
    q : ndarray, shape (F, n_variables)
        Tracked poses, metres and radians.
    flags : ndarray of bool, shape (F,)
        ``track.csv``'s failure flags.
    scores : ndarray, shape (F,)
    tracked : tuple of str
        The variables the run tracked.
    reasons : tuple of str
        ``track.csv``'s ``flag_reason`` per field (empty strings where it has none).
    """

    folder: Path
    info: dict
    dataset: object
    body: object
    frames: np.ndarray
    times: np.ndarray
    q: np.ndarray
    flags: np.ndarray
    scores: np.ndarray
    tracked: tuple
    reasons: tuple = ()


def _read_info(run_json: Path) -> dict:
    if not run_json.is_file():
        return {}
    try:
        info = json.loads(run_json.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{run_json}: malformed JSON: {exc}") from None
    if not isinstance(info, dict):
        raise InputError(f"{run_json}: expected a JSON object")
    return info


def _dataset_path(run_json: Path, info: dict, dataset) -> Path:
    """The dataset folder: ``dataset`` when given, else the one ``run.json`` names."""
    if dataset is not None:
        return Path(dataset)
    ref = info.get("dataset")
    if not isinstance(ref, str) or not ref:
        raise InputError(f"{run_json}: dataset: missing; give the dataset folder with --dataset")
    path = Path(ref)
    if not path.is_absolute() and not path.exists():
        path = run_json.parent / path  # a run folder moved together with its dataset
    if not path.exists():
        raise InputError(f"{run_json}: dataset: {ref} does not exist; give the dataset folder with --dataset")
    return path


def load_run(run, dataset=None) -> RunData:
    """Read a run folder (``track.csv``, ``run.json``) and its dataset.

    Parameters
    ----------
    run : str or Path
        The run folder.
    dataset : str or Path, optional
        The dataset folder (default: the one ``run.json`` names; a moved run needs it).

    Raises
    ------
    InputError
        A missing or bad ``track.csv``, ``run.json`` or dataset, naming the file and field.
    """
    from ..data.dataset import Dataset
    from ..io.files import read_csv_rows
    from ..io.validate import parse_integer, parse_number
    from .export import _poses

    folder = Path(run)
    track_csv = folder / "track.csv"
    if not track_csv.is_file():
        raise InputError(f"{track_csv}: file does not exist (not a mitrack run folder?)")
    info = _read_info(folder / "run.json")
    ds = Dataset.load(_dataset_path(folder / "run.json", info, dataset), check_images=False)
    body = ds.load_body()
    frames, times, q = _poses(track_csv, body.variables)
    outside = [int(f) for f in frames if not ds.first_frame <= int(f) < ds.first_frame + ds.n_frames]
    if outside:
        last = ds.first_frame + ds.n_frames - 1
        raise InputError(f"{track_csv}: frame {outside[0]} is not a frame of the dataset {ds.root} (frames "
                         f"{ds.first_frame}..{last}): a run of another dataset?")  # fmt: skip
    header, rows = read_csv_rows(track_csv)
    flags = np.array([bool(parse_integer(r["flag"], f"{track_csv}: row {n}: flag")) if "flag" in header else False
                      for n, r in rows])  # fmt: skip
    scores = np.array([parse_number(r["score"], f"{track_csv}: row {n}: score") if "score" in header else math.nan
                       for n, r in rows])  # fmt: skip
    tracked = info.get("tracked") or [c.rsplit("_se_", 1)[0] for c in header if c.endswith(("_se_m", "_se_deg"))]
    unknown = [n for n in tracked if n not in body.variables.index]
    if unknown:
        raise InputError(f"{folder / 'run.json'}: tracked: {unknown[0]!r} is not a variable of body {body.name!r}")
    if not tracked:
        raise InputError(f"{folder / 'run.json'}: tracked: the run names no tracked variable")
    reasons = tuple(r.get("flag_reason", "") or "" for _, r in rows)
    return RunData(folder, info, ds, body, frames, times, q, flags, scores, tuple(tracked), reasons)


# ---------------------------------------------------------------------------- frames
def _pairs(frames_a, times_a, frames_b, times_b, name_b: str, fps: float,
           name_a: str = "the run") -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Rows of ``a`` and ``b`` holding the same frames; the times must agree to half a frame
    (after one constant offset). None in common, or other times, is an error naming ``b``."""
    pos = {int(f): i for i, f in enumerate(frames_b)}
    ra = np.array([i for i, f in enumerate(frames_a) if int(f) in pos], int)
    if not ra.size:
        raise InputError(f"{name_b}: frame: no frame in common with {name_a} (its frames {int(frames_b[0])}.."
                         f"{int(frames_b[-1])}, {name_a}'s {int(frames_a[0])}..{int(frames_a[-1])})")  # fmt: skip
    rb = np.array([pos[int(frames_a[i])] for i in ra], int)
    ta, tb = np.asarray(times_a, float)[ra], np.asarray(times_b, float)[rb]
    off = (ta - ta[0]) - (tb - tb[0])
    bad = np.flatnonzero(np.abs(off) > 0.5 / fps)
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"{name_b}: time_s: {tb[k]:.6g} s at frame {int(frames_b[rb[k]])} does not match "
            f"{name_a}'s {ta[k]:.6g} s (relative to frame {int(frames_b[rb[0]])}): data of other frames?"
        )
    return ra, rb


def _rms(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(math.sqrt(np.mean(x**2))) if x.size else math.nan


def _max(x) -> float:
    x = np.abs(np.asarray(x, float))
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _var_diff(var, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` of one variable in report units (mm, deg), angles wrapped; a, b internal units."""
    if var.is_angle:
        return (np.degrees(a - b) + 180.0) % 360.0 - 180.0
    return 1000.0 * (a - b)


# ---------------------------------------------------------------------------- variables
def _variables(run: RunData, dig, repeat, names, fps) -> tuple[dict, dict]:
    """Table 2 per variable and the time histories (display units: m, deg)."""
    V = run.body.variables
    ra, rb = _pairs(run.frames, run.times, dig.frames, dig.times, dig.source, fps)
    ok = np.isfinite(dig.q[rb]).all(axis=1)
    ra, rb = ra[ok], rb[ok]
    if not ra.size:
        raise InputError(f"{dig.source}: frame: no frame in common with the run has a pose (inverse kinematics "
                         "solved none of them)")  # fmt: skip
    if repeat is not None:
        pa, pb = _pairs(dig.frames, dig.times, repeat.frames, repeat.times, repeat.source, fps, "the digitised data")
    table, series = {}, {}
    for name in names:
        i, v = V.index[name], V.variables[V.index[name]]
        d = _var_diff(v, run.q[ra, i], dig.q[rb, i])
        disp = V.to_display(dig.q)[:, i]
        row = {"unit": "mm" if v.display_unit == "m" else "deg", "frames": int(len(d)),
               "range": float(np.ptp(disp[rb]) * (1000.0 if v.display_unit == "m" else 1.0)),
               "rms": _rms(d), "max": _max(d), "rms_unflagged": _rms(d[~run.flags[ra]]),
               "mean": float(np.mean(d))}  # fmt: skip
        if repeat is not None:
            p = _var_diff(v, dig.q[pa, i], repeat.q[pb, i])
            row.update(precision_rms=_rms(p), precision_max=_max(p), precision_frames=int(np.isfinite(p).sum()))
        table[name] = row
        series[name] = _series(run, dig, repeat, i, V)
    return table, series


def _series(run, dig, repeat, i, V) -> dict:
    """One variable's time history over the run's frames (m or deg; None where absent)."""
    out = {"unit": V.variables[i].display_unit, "frames": [int(f) for f in run.frames],
           "tracked": [float(x) for x in V.to_display(run.q)[:, i]]}  # fmt: skip
    for key, d in (("digitised", dig), ("repeat", repeat)):
        if d is None:
            continue
        pos = {int(f): k for k, f in enumerate(d.frames)}
        disp = V.to_display(d.q)[:, i]
        out[key] = [float(disp[pos[int(f)]]) if int(f) in pos and np.isfinite(disp[pos[int(f)]]) else None
                    for f in run.frames]  # fmt: skip
    return out


# ---------------------------------------------------------------------------- joint centres
def _centres(body, dig) -> tuple[tuple, np.ndarray]:
    """Joint-centre names and positions (F, J, 3; m, NaN where missing) of a digitisation."""
    from ..body.points import JOINT_CENTRES, body_points

    if dig.landmarks is not None:
        names = tuple(n for n in JOINT_CENTRES if n in dig.landmarks.names)
        xyz = np.asarray(dig.landmarks.xyz, float)[:, [dig.landmarks.names.index(n) for n in names]]
        return names, xyz
    names = tuple(JOINT_CENTRES)
    ok = np.isfinite(dig.q).all(axis=1)
    xyz = np.full((len(dig.frames), len(names), 3), np.nan)
    if ok.any():
        xyz[ok] = np.asarray(body_points(body, dig.q[ok], names), float).reshape(int(ok.sum()), len(names), 3)
    return names, xyz


def _joints(run: RunData, dig, repeat, fps) -> tuple[dict, dict, np.ndarray]:
    """Per joint centre: RMS, max (mm) and precision; overall; per-field RMS (mm, run order)."""
    from ..body.points import body_points

    names, dxyz = _centres(run.body, dig)
    ra, rb = _pairs(run.frames, run.times, dig.frames, dig.times, dig.source, fps)
    txyz = np.asarray(body_points(run.body, run.q, names), float).reshape(len(run.frames), len(names), 3)
    d = 1000.0 * np.linalg.norm(txyz[ra] - dxyz[rb], axis=2)  # (F, J)
    if repeat is not None:
        pnames, pxyz = _centres(run.body, repeat)
        pa, pb = _pairs(dig.frames, dig.times, repeat.frames, repeat.times, repeat.source, fps, "the digitised data")
        common = [n for n in names if n in pnames]
        p = np.full((len(pa), len(names)), np.nan)
        for j, n in enumerate(names):
            if n in common:
                p[:, j] = 1000.0 * np.linalg.norm(dxyz[pa, j] - pxyz[pb, pnames.index(n)], axis=1)
    joints = {}
    for j, n in enumerate(names):
        if not np.isfinite(d[:, j]).any():
            continue
        row = {"rms_mm": _rms(d[:, j]), "max_mm": _max(d[:, j]), "frames": int(np.isfinite(d[:, j]).sum())}
        if repeat is not None:
            row.update(precision_rms_mm=_rms(p[:, j]), precision_max_mm=_max(p[:, j]))
        joints[n] = row
    overall = {"rms_mm": _rms(d), "max_mm": _max(d)}
    if repeat is not None:
        overall.update(precision_rms_mm=_rms(p), precision_max_mm=_max(p))
    field_rms = np.full(len(run.frames), np.nan)
    for k, r in enumerate(ra):
        field_rms[r] = _rms(d[k])
    return joints, overall, field_rms


def _left_right(table: dict, key: str) -> list:
    """Pairs ``l_X``/``r_X`` of a table: the left and right RMS (and precision) side by side."""
    out = []
    for name, row in table.items():
        if name.startswith("l_") and "r_" + name[2:] in table:
            right = table["r_" + name[2:]]
            pair = {"name": name[2:], "left": row[key], "right": right[key]}
            pk = key.replace("rms", "precision_rms") if key.startswith("rms") else "precision_" + key
            if pk in row:
                pair.update(left_precision=row[pk], right_precision=right[pk])
            out.append(pair)
    return out


def compare(run: RunData, dig, repeat=None, variables=None) -> dict:
    """Every number of a comparison report.

    Parameters
    ----------
    run : RunData
    dig : mitrack.report.digitised.Digitised
    repeat : Digitised, optional
        A second digitisation of the same footage (the precision).
    variables : sequence of str, optional
        The variables to compare (default: the run's tracked ones that ``dig`` gives).

    Returns
    -------
    dict
        ``frames`` (compared), ``flagged`` (frames), ``variables`` (per variable: ``unit``
        mm or deg, ``range``, ``rms``, ``max``, ``mean``, ``rms_unflagged``, with a repeat
        ``precision_rms``, ``precision_max``), ``joints`` and ``joints_overall`` (``rms_mm``,
        ``max_mm``, precision), ``left_right`` (``variables`` and ``joints`` pairs),
        ``fields`` (per run frame: time, flag, score, joint-centre RMS mm) and ``series``
        (time histories, m or deg).

    Raises
    ------
    InputError
        No frame in common, frame times that disagree, no tracked variable in ``dig``.
    """
    names = list(variables) if variables is not None else [n for n in run.tracked if n in dig.variables]
    if not names and dig.kind != "landmarks":
        raise InputError(
            f"{dig.source}: no variable the run tracked ({', '.join(run.tracked)}) among its "
            f"variables ({', '.join(dig.variables[:6])}{' ...' if len(dig.variables) > 6 else ''})"
        )
    absent = [n for n in names if n not in dig.variables]
    if absent:
        raise InputError(f"{dig.source}: variable {absent[0]!r}: not in the digitised data")
    fps = float(run.dataset.fps)
    table, series = _variables(run, dig, repeat, names, fps) if names else ({}, {})
    joints, overall, field_rms = _joints(run, dig, repeat, fps)
    reasons = run.reasons or ("",) * len(run.frames)
    fields = [{"frame": int(f), "time_s": float(t), "flag": bool(g), "reason": why, "score": float(s),
               "joint_rms_mm": None if not np.isfinite(e) else float(e)}
              for f, t, g, why, s, e in zip(run.frames, run.times, run.flags, reasons, run.scores,
                                            field_rms)]  # fmt: skip
    return {
        "frames": next(iter(table.values()))["frames"] if table else int(np.isfinite(field_rms).sum()),
        "frames_run": int(len(run.frames)),
        "flagged": [int(f) for f, g in zip(run.frames, run.flags) if g],
        "variables": table,
        "joints": joints,
        "joints_overall": overall,
        "left_right": {"variables": _left_right(table, "rms"), "joints": _left_right(joints, "rms_mm")},
        "fields": fields,
        "series": series,
    }
