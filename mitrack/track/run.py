"""A tracking run: every field in order, checkpointed, resumable (:func:`track`).

Each field is tracked by :class:`mitrack.track.tracker.Tracker` (start estimate, hierarchy,
colour passes; docs/tracking.md). The field's result, score, per-variable standard errors
(from the refinement's curvature), timings and render counts are written at once:
``state.json`` (checkpoint) and ``track.csv`` are replaced atomically, so a killed run
loses no finished field and ``--resume`` continues to the same result as an uninterrupted
run. After the last field, if the dataset says which frames are airborne, ``track-flight.csv``
holds the same poses moved onto one mass-centre parabola (:mod:`mitrack.track.flight`).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ..io.files import atomic_write_text, write_table_csv
from ..io.toml import InputError
from .config import TrackConfig
from .inputs import first_change, input_fingerprints
from .tracker import FieldResult, Tracker, check_scales

__all__ = ["TrackConfig", "FieldResult", "Tracker", "failure_flags", "track", "write_flight_fit"]

STATE_FILE = "state.json"
#: The airborne fields moved onto one mass-centre parabola (:func:`mitrack.track.flight.fit_flight`).
FLIGHT_CSV = "track-flight.csv"


# ---------------------------------------------------------------------------- a whole run
def _csv(tracker: Tracker, results: list, path: Path) -> None:
    """Write ``track.csv``: truth.csv's columns, the score, a failure flag, SEs and the flag's reason."""
    V = tracker.V
    tracked = [V.variables[i] for i in tracker.tracked]
    names = [v.name for v in tracked]
    header = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in V], "score", "flag",
              *[f"{v.name}_se_{v.display_unit}" for v in tracked], "flag_reason"]  # fmt: skip
    jumps = failure_flags(np.array([r.score for r in results]))
    rows = []
    for k, r in enumerate(results):
        disp = V.to_display(np.array(r.q))
        reasons = [r.check["reason"]] if r.check.get("lost") else []
        if jumps[k]:
            reasons.append("score jumps against the neighbouring fields'")
        rows.append([r.frame, float(tracker.dataset.time(r.frame)), *[float(x) for x in disp],
                     float(r.score), int(bool(reasons)),
                     *[float(r.se.get(n, float("nan"))) for n in names], "; ".join(reasons)])  # fmt: skip
    write_table_csv(path, header, rows)


def write_flight_fit(tracker: Tracker, results: list, out: Path, log) -> dict | None:
    """Write ``track-flight.csv``: the airborne fields moved onto one mass-centre parabola.

    Only with ``TrackConfig.ballistic``, a ``flight`` in the dataset and at least three
    tracked fields in flight; ``track.csv`` stays the tracker's own result.
    """
    from .flight import fit_flight

    ds = tracker.dataset
    idx = [k for k, r in enumerate(results) if ds.in_flight(r.frame)]
    if tracker.kin is None or len(idx) < 3:
        return None
    moving = [i for i in tracker.tracked if tracker.kinds[i] == "translation"]
    poses, resid = fit_flight(tracker.kin, np.array([results[k].q for k in idx]),
                              np.array([ds.time(results[k].frame) for k in idx]), moving)  # fmt: skip
    moved = list(results)
    for k, q in zip(idx, poses):
        moved[k] = replace(results[k], q=[float(x) for x in q])
    _csv(tracker, moved, out / FLIGHT_CSV)
    resid_mm = [round(1000 * float(x), 3) for x in resid]
    log(f"flight fit: {len(idx)} fields, mass-centre residuals {resid_mm} mm (x, y, z) -> {FLIGHT_CSV}")
    return {"file": FLIGHT_CSV, "frames": [results[idx[0]].frame, results[idx[-1]].frame],
            "residual_rms_mm": resid_mm}  # fmt: skip


def failure_flags(scores: np.ndarray, factor: float = 1.6, window: int = 2) -> np.ndarray:
    """1 where a field's score exceeds ``factor`` x the median of its neighbours' scores.

    A tracking failure shows as a score that jumps against the fields around it.
    """
    s = np.asarray(scores, float)
    out = np.zeros(len(s), int)
    for k in range(len(s)):
        nb = np.r_[s[max(0, k - window) : k], s[k + 1 : k + 1 + window]]
        if len(nb) and s[k] > factor * np.median(nb):
            out[k] = 1
    return out


def _open_run(out: Path, snapshot: dict, inputs: list, resume: bool) -> list:
    """Make the run folder ``out`` (it must be writable) and return the fields a ``--resume``
    continues from (none for a new run); a run with another ``snapshot`` or other input
    files (:mod:`mitrack.track.inputs`) is an error naming what differs."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{out}: output folder is not writable ({exc.strerror})") from None
    state_path = out / STATE_FILE
    if not state_path.exists():
        return []
    if not resume:
        raise InputError(f"{state_path}: a run exists in this folder; use --resume or another --out")
    try:
        state = json.loads(state_path.read_text())
        recorded, fields = state["snapshot"], state["fields"]
    except (ValueError, KeyError, TypeError):
        raise InputError(f"{state_path}: not a mitrack checkpoint; use another --out") from None
    for key, what in (("dataset", "dataset folder"), ("config", "config"), ("stages", "stage plan")):
        if recorded.get(key) != snapshot[key]:
            raise InputError(f"{state_path}: --resume with a different {what} than the run's")
    if "inputs" not in state:
        raise InputError(f"{state_path}: the run records no input fingerprints (an older mitrack); "
                         "use another --out")  # fmt: skip
    if (change := first_change(state["inputs"], inputs)) is not None:
        raise InputError(f"{state_path}: --resume refused: {change} since the run started")
    return [FieldResult(**r) for r in fields]


def track(
    dataset,
    out,
    config: TrackConfig | None = None,
    plan=None,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
) -> list:
    """Track every field of ``dataset`` into the folder ``out``.

    Parameters
    ----------
    dataset : mitrack.data.dataset.Dataset
    out : str or Path
        Run folder: ``track.csv``, ``run.json``, ``state.json`` (checkpoint) and
        ``images/<camera>/<frame>_{model,through_mask}.png``.
    config : TrackConfig, optional
        Default: ``TrackConfig()``.
    plan : mitrack.data.dataset.StagePlan, optional
        Overrides the dataset's stage plan.
    resume : bool
        Continue a run whose ``state.json`` exists: its dataset folder, config, stage plan
        and the content of every input file must match. Without a ``state.json`` a new run
        starts.
    stop_after : int, optional
        Stop after this many fields in total (for tests).

    Returns
    -------
    list of FieldResult
    """
    from tqdm import tqdm

    config = config or TrackConfig()
    out = Path(out)
    snapshot = {"dataset": str(dataset.root), "config": config.to_dict(),
                "stages": plan.to_toml() if plan else dataset.stages.to_toml()}  # fmt: skip
    state_path = out / STATE_FILE
    inputs = input_fingerprints(dataset)
    check_scales(dataset, config)
    results = _open_run(out, snapshot, inputs, resume)
    log_path = out / "track.log"

    def log(line: str) -> None:  # the per-stage scores, appended as they come
        with open(log_path, "a") as f:
            f.write(line + "\n")

    tracker = Tracker(dataset, config, plan, log=log)
    frames = [int(f) for f in dataset.frames]
    bar = tqdm(total=len(frames), initial=len(results), disable=not progress, unit="field",
               desc="track")  # fmt: skip
    t_run = time.perf_counter()
    for k in range(len(results), len(frames)):
        if stop_after is not None and k >= stop_after:
            break
        log(f"field {frames[k]}")
        res = tracker.track_field(k, frames[k], results)
        results.append(res)
        state = {"snapshot": snapshot, "inputs": inputs, "fields": [asdict(r) for r in results]}
        atomic_write_text(state_path, json.dumps(state))
        _csv(tracker, results, out / "track.csv")
        if config.save_images:
            tracker.save_images(out, res)
        bar.set_postfix(field=res.frame, stage=res.history[-1]["stage"] if res.history else "",
                        score=f"{res.score:.4f}")  # fmt: skip
        bar.update(1)
    bar.close()
    if tracker.colours.enabled:
        tracker.colours.apply(results)
        written = tracker.colours.write_colours(out, f"(colours of mitrack track's online update, {out.name})")
        log(f"track: the last colours written to {written}" if written else "track: no field sampled its colours")
    flight = write_flight_fit(tracker, results, out, log)
    run = _run_record(tracker, snapshot, results, time.perf_counter() - t_run)
    if flight is not None:
        run["flight_fit"] = flight
    atomic_write_text(out / "run.json", json.dumps(run, indent=1))
    return results


def _run_record(tracker: Tracker, snapshot: dict, results: list, wall_s: float) -> dict:
    """The content of ``run.json``: settings, backend, per-field figures and their means."""
    from ..render import backend

    config = tracker.config
    return {
        "dataset": snapshot["dataset"],
        "config": config.to_dict(),
        "stages": snapshot["stages"],
        "tracked": [tracker.V.variables[i].name for i in tracker.tracked],
        "backend": backend.describe(),
        "seed": config.seed,
        "fields": [
            {
                "frame": r.frame,
                "seconds": r.seconds,
                "renders": r.renders,
                "evaluations": r.evaluations,
                "score": r.score,
                "check": r.check,
                "history": r.history,
            }
            for r in results
        ],  # fmt: skip
        "seconds_per_field": float(np.mean([r.seconds for r in results])) if results else None,
        "renders_per_field": float(np.mean([r.renders for r in results])) if results else None,
        "wall_seconds_this_session": wall_s,
    }
