"""A tracking run: every field in order, checkpointed, resumable (:func:`track`).

Each field is tracked by :class:`mitrack.tracker.Tracker` (start estimate, hierarchy,
colour passes; docs/tracking.md). The field's result, score, per-variable standard errors
(from the refinement's curvature), timings and render counts are written at once:
``state.json`` (checkpoint) and ``track.csv`` are replaced atomically, so a killed run
loses no finished field and ``--resume`` continues to the same result as an uninterrupted
run.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .config import InputError
from .io import atomic_write_text, write_table_csv
from .track_config import TrackConfig
from .tracker import FieldResult, Tracker

__all__ = ["TrackConfig", "FieldResult", "Tracker", "failure_flags", "track"]

STATE_FILE = "state.json"


# ---------------------------------------------------------------------------- a whole run
def _csv(tracker: Tracker, results: list, path: Path) -> None:
    """Write ``track.csv``: truth.csv's columns, the score, a failure flag and SEs."""
    V = tracker.V
    tracked = [V.variables[i] for i in tracker.tracked]
    names = [v.name for v in tracked]
    header = ["frame", "time_s", *[f"{v.name}_{v.display_unit}" for v in V], "score", "flag",
              *[f"{v.name}_se_{v.display_unit}" for v in tracked]]  # fmt: skip
    flags = failure_flags(np.array([r.score for r in results]))
    rows = []
    for k, r in enumerate(results):
        disp = V.to_display(np.array(r.q))
        rows.append([r.frame, float(tracker.dataset.time(r.frame)), *[float(x) for x in disp],
                     float(r.score), int(flags[k]),
                     *[float(r.se.get(n, float("nan"))) for n in names]])  # fmt: skip
    write_table_csv(path, header, rows)


def failure_flags(scores: np.ndarray, factor: float = 1.6, window: int = 2) -> np.ndarray:
    """1 where a field's score exceeds ``factor`` x the median of its neighbours' scores.

    A tracking failure shows as a score that jumps against the fields around it.
    """
    s = np.asarray(scores, float)
    out = np.zeros(len(s), int)
    for k in range(len(s)):
        nb = np.r_[s[max(0, k - window):k], s[k + 1:k + 1 + window]]
        if len(nb) and s[k] > factor * np.median(nb):
            out[k] = 1
    return out


def track(dataset, out, config: TrackConfig | None = None, plan=None, resume: bool = False,
          progress: bool = True, stop_after: int | None = None) -> list:
    """Track every field of ``dataset`` into the folder ``out``.

    Parameters
    ----------
    dataset : mitrack.dataset.Dataset
    out : str or Path
        Run folder: ``track.csv``, ``run.json``, ``state.json`` (checkpoint) and
        ``images/<camera>/<frame>_{model,through_mask}.png``.
    config : TrackConfig, optional
        Default: ``TrackConfig()``.
    plan : mitrack.dataset.StagePlan, optional
        Overrides the dataset's stage plan.
    resume : bool
        Continue a run whose ``state.json`` exists (its config must match).
    stop_after : int, optional
        Stop after this many fields in total (for tests).

    Returns
    -------
    list of FieldResult
    """
    from tqdm import tqdm

    from . import backend

    config = config or TrackConfig()
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{out}: output folder is not writable ({exc.strerror})") from None
    snapshot = {"dataset": str(dataset.root), "config": _jsonable(asdict(config)),
                "stages": plan.to_toml() if plan else dataset.stages.to_toml()}  # fmt: skip
    state_path = out / STATE_FILE
    results: list = []
    if state_path.exists():
        if not resume:
            raise InputError(f"{state_path}: a run exists in this folder; use --resume or another --out")
        state = json.loads(state_path.read_text())
        if state["snapshot"] != snapshot:
            raise InputError(f"{state_path}: --resume with a different dataset, config or stage plan")
        results = [FieldResult(**r) for r in state["fields"]]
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
        state = {"snapshot": snapshot, "fields": [asdict(r) for r in results]}
        atomic_write_text(state_path, json.dumps(state))
        _csv(tracker, results, out / "track.csv")
        if config.save_images:
            tracker.save_images(out, res)
        bar.set_postfix(field=res.frame, stage=res.history[-1]["stage"] if res.history else "",
                        score=f"{res.score:.4f}")  # fmt: skip
        bar.update(1)
    bar.close()
    run = {
        "dataset": str(dataset.root),
        "config": _jsonable(asdict(config)),
        "stages": snapshot["stages"],
        "tracked": [tracker.V.variables[i].name for i in tracker.tracked],
        "backend": backend.describe(),
        "seed": config.seed,
        "fields": [{"frame": r.frame, "seconds": r.seconds, "renders": r.renders,
                    "evaluations": r.evaluations, "score": r.score, "history": r.history}
                   for r in results],  # fmt: skip
        "seconds_per_field": float(np.mean([r.seconds for r in results])) if results else None,
        "renders_per_field": float(np.mean([r.renders for r in results])) if results else None,
        "wall_seconds_this_session": time.perf_counter() - t_run,
    }
    atomic_write_text(out / "run.json", json.dumps(run, indent=1))
    return results


def _jsonable(d: dict) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
