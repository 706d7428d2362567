"""The movement suite: synthesise, track and measure a list of cases.

A case is a movement (a preset of :mod:`mitrack.data.presets`, or a motion CSV of the
body's variables, such as the motions of real performers converted from motion capture in
``configs/motions/``), a studio scene, a field rate and a frame range. Each case is rendered with the
smooth truth body (:func:`mitrack.data.synth.synthesise`), with the stage plan ``synth``
writes (every moving variable tracked), and tracked with the default
:class:`~mitrack.track.run.TrackConfig` (or a given one); then measured against its truth:
per-variable range, RMS and max error (:func:`mitrack.report.evaluate.evaluate`),
joint-centre errors, lost and flagged fields and the pass/fail targets
(:mod:`mitrack.report.joints`), seconds and renders per field.

The case lists are TOML (:func:`load_cases`; the shipped one is ``configs/suite.toml``, with
a ``full`` and a ``quick`` list). Datasets and runs live in a work folder: a rerun reuses a
dataset (the synth resumes or finds it complete), resumes a killed run and only measures
again a case whose result is written (so its figures follow the current measures), so a
killed suite loses at most the field in progress.

(The measures themselves are in :mod:`mitrack.report.joints`; resampling a motion to a
case's rate in :func:`mitrack.data.motion.resample`.)
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..io.toml import InputError, Table, load_toml, resolve_path
from .joints import (
    direction_summary,
    field_summary,
    joint_centre_errors,
    joint_summary,
    judge,
    limb_direction_errors,
    variable_class,
)
from .machine import machine

#: The dataset settings of a case unless its table gives others (as ``tools/bench_track.py``).
DEFAULT_SPP, DEFAULT_SCALE = 32, 0.5
CASE_KEYS = ("name", "movement", "scene", "rate_hz", "frames", "spp", "scale", "table1")


def default_cases_path() -> Path:
    """The shipped case list, package data of :mod:`mitrack` (``configs/suite.toml``)."""
    from importlib.resources import files

    return Path(str(files("mitrack") / "configs" / "suite.toml"))


@dataclass(frozen=True)
class Case:
    """One case of the suite.

    Attributes
    ----------
    name : str
        Unique within a list; names the dataset and run folders.
    movement : str
        A preset name, or the path of a motion CSV (absolute, or relative to the case file).
    scene : str
        Scene file (``scenes/NAME.toml`` for the shipped studios).
    rate_hz : float
        Field rate the motion is resampled to (0: the motion's own rate).
    frames : tuple of (int, int) or None
        Half-open range of frame numbers after resampling (None: all).
    spp, scale : int, float
        Samples per pixel and image scale of the dataset (:class:`~mitrack.data.synth.SynthSettings`).
    table1 : bool
        Judge the variables against the paper's Table 1 RMS (the native half-twist).
    """

    name: str
    movement: str
    scene: str
    rate_hz: float = 0.0
    frames: tuple | None = None
    spp: int = DEFAULT_SPP
    scale: float = DEFAULT_SCALE
    table1: bool = False


def load_cases(path: str | os.PathLike | None = None, which: str = "full") -> list[Case]:
    """Read a case list: ``[[full]]`` and ``[[quick]]`` tables of the keys of :class:`Case`.

    Raises
    ------
    InputError
        Naming the file and table: an unknown key, a movement that is neither a preset nor
        an existing ``.csv`` file, a missing scene, a bad rate or frame range, a name used
        twice, an empty list.
    """
    from ..data.presets import PRESETS

    path = Path(path) if path is not None else default_cases_path()
    top = Table(load_toml(path), path)
    top.check_keys(("full", "quick"))
    if which not in ("full", "quick"):
        raise InputError(f"load_cases(): which must be full or quick, got {which!r}")
    cases, seen = [], set()
    for t in top.subs(which):
        t.check_keys(CASE_KEYS, ("name", "movement", "scene"))
        name, movement = t.str("name"), t.str("movement")
        if not name.replace("-", "").replace("_", "").isalnum():
            raise t.error("name", f"{name!r}: use letters, digits, - and _ only (it names folders)")
        if name in seen:
            raise t.error("name", f"{name!r} names an earlier case too")
        seen.add(name)
        if movement not in PRESETS:
            csv = resolve_path(movement, path)
            if csv.suffix.lower() != ".csv" or not csv.is_file():
                raise t.error("movement", f"unknown movement {movement!r}: neither a preset "
                                          f"({', '.join(PRESETS)}) nor an existing motion .csv file")  # fmt: skip
            movement = str(csv)
        scene = resolve_path(t.str("scene"), path)
        if not scene.is_file():
            raise t.error("scene", f"{scene}: file does not exist")
        frames = None
        if t.has("frames"):
            fr = t.get("frames")
            if not (isinstance(fr, list) and len(fr) == 2 and all(type(x) is int for x in fr) and fr[0] < fr[1]):
                raise t.error("frames", f"expected [FIRST, STOP] (integers, FIRST < STOP), got {fr!r}")
            frames = (fr[0], fr[1])
        cases.append(Case(name, movement, str(scene), t.num("rate_hz", 0.0, minimum=0.0), frames,
                          t.int("spp", DEFAULT_SPP, minimum=1), t.num("scale", DEFAULT_SCALE, positive=True),
                          t.bool("table1", False)))  # fmt: skip
    if not cases:
        raise InputError(f"{path}: {which}: no [[{which}]] case")
    return cases


# ---------------------------------------------------------------------------- motions
def case_motion(case: Case, body):
    """The truth motion of a case: the movement at the case's rate and frames."""
    from ..data.motion import generate, read_motion_csv, resample
    from ..data.presets import PRESETS

    if case.movement in PRESETS:
        spec = PRESETS[case.movement]()
        motion = resample(generate(spec, body), case.rate_hz, body, spec)
    else:
        motion = resample(read_motion_csv(case.movement, body), case.rate_hz, body)
    if case.frames is not None:
        keep = np.flatnonzero((motion.frames >= case.frames[0]) & (motion.frames < case.frames[1]))
        if keep.size < 1:
            raise InputError(f"suite case {case.name!r}: frames {case.frames} select no frame of "
                             f"{motion.frames[0]}..{motion.frames[-1]}")  # fmt: skip
        motion = motion.select(keep)
    return motion


# ---------------------------------------------------------------------------- one case
def tracked_poses(track_csv: Path, var) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames (F,), poses (F, n_variables; metres, radians) and flags (F,) of a ``track.csv``."""
    from ..io.files import read_csv_rows
    from ..io.validate import parse_integer, parse_number

    header, rows = read_csv_rows(track_csv)
    cols = [f"{v.name}_{v.display_unit}" for v in var]
    missing = [c for c in cols + ["flag"] if c not in header]
    if missing:
        raise InputError(f"{track_csv}: missing columns {', '.join(missing[:4])}")
    frames = np.array([parse_integer(r["frame"], f"{track_csv}: row {n}: frame") for n, r in rows])
    disp = np.array([[parse_number(r[c], f"{track_csv}: row {n}: {c}") for c in cols] for n, r in rows])
    flags = np.array([parse_integer(r["flag"], f"{track_csv}: row {n}: flag") != 0 for n, r in rows])
    return frames, var.from_display(disp), flags


def measure(run_dir: str | os.PathLike, dataset, body_truth, body_track, truth_csv=None,
            common_frames: bool = False) -> dict:  # fmt: skip
    """The suite's figures of one tracked run against its dataset's truth (or ``truth_csv``:
    a truth motion the dataset does not name, e.g. imported footage's; ``common_frames``:
    compare the frames both hold, :func:`mitrack.report.evaluate.evaluate`).

    Returns
    -------
    dict
        ``frames``, ``tracked``, ``variables`` (evaluate's figures plus ``class`` and
        ``judged``), ``joint_centres`` (:func:`~mitrack.report.joints.joint_summary`),
        ``limb_directions`` (:func:`~mitrack.report.joints.direction_summary`),
        ``fields`` (:func:`~mitrack.report.joints.field_summary`), ``seconds_per_field``,
        ``renders_per_field``, ``backend`` (as ``run.json`` records it) and ``targets``
        (:func:`~mitrack.report.joints.judge`).
    """
    from ..data.motion import read_motion_csv
    from .evaluate import evaluate

    run_dir = Path(run_dir)
    truth_csv = Path(truth_csv) if truth_csv is not None else dataset.root / dataset.truth_file
    ev = evaluate(run_dir, truth_csv, common_frames=common_frames)
    backend = json.loads((run_dir / "run.json").read_text()).get("backend")
    var = body_track.variables
    classes = {n: variable_class(var[n]) for n in ev["variables"]}
    for n, v in ev["variables"].items():
        v["class"] = classes[n]
        v["judged"] = classes[n] in ("orientation", "pelvis", "limb_angle")
    frames, q_track, flags = tracked_poses(run_dir / "track.csv", var)
    truth = read_motion_csv(truth_csv, body_truth)
    row = {int(f): i for i, f in enumerate(truth.frames)}
    q_truth = truth.q[[row[int(f)] for f in frames]]
    errors = joint_centre_errors(q_truth, q_track, body_truth, body_track)
    joints = joint_summary(errors, [s.name for s in body_track.segments])
    fields = field_summary(errors, flags, frames)
    directions = direction_summary(limb_direction_errors(q_truth, q_track, body_truth, body_track))
    return {"frames": ev["frames"], "tracked": list(ev["variables"]), "variables": ev["variables"],
            "joint_centres": joints, "limb_directions": directions, "fields": fields,
            "seconds_per_field": ev["seconds_per_frame"],
            "renders_per_field": ev["renders_per_frame"], "backend": backend,
            "targets": judge(ev["variables"], classes, joints, fields, directions)}  # fmt: skip


def table1_check(variables: dict) -> dict:
    """Each variable's RMS error as a fraction of the paper's Table 1 RMS, and whether all are within."""
    from .evaluate import PAPER_TABLE1

    ratio = {n: round(v["rms_error"] / PAPER_TABLE1[n][2], 3) for n, v in variables.items() if n in PAPER_TABLE1}
    return {"rms_ratio": ratio, "within": bool(ratio) and all(r <= 1.0 for r in ratio.values())}


def run_case(case: Case, work: str | os.PathLike, seed: int = 0, config=None, progress: bool = False) -> dict:
    """Synthesise (or reuse) a case's dataset, track it (or resume) and measure it; a case
    already tracked with the same case and config is only measured again (or, its dataset
    removed, returned as stored).

    Parameters
    ----------
    case : Case
    work : str or Path
        Work folder: ``motions/NAME.csv``, ``datasets/NAME/`` and ``runs/NAME/seedK/``
        (with ``suite-case.json``, the result, written last).
    seed : int
        Added to the config's render seed (as ``tools/bench_track.py --seeds``).
    config : TrackConfig, optional
        Default: ``TrackConfig()``; ``save_images`` is switched off.

    Returns
    -------
    dict
        :func:`measure`'s figures plus ``case``, ``seed``, ``dataset``, ``synth_seconds_per_frame``
        (None when nothing was rendered now), ``wall_s`` (seconds this call took to synthesise,
        track and measure; a resumed case counts only what it did) and, for a ``table1`` case,
        ``table1`` (:func:`table1_check`).
    """
    from dataclasses import replace

    from ..body.model import default_body_path, load_body
    from ..data.dataset import Dataset
    from ..data.synth import SynthSettings, synthesise
    from ..io.files import atomic_write_text
    from ..track.run import TrackConfig, track

    work = Path(work)
    base = config or TrackConfig()
    cfg = replace(base, save_images=False, seed=base.seed + seed)
    run_dir = work / "runs" / case.name / f"seed{seed}"
    done = run_dir / "suite-case.json"
    body_truth = load_body(default_body_path(smooth=True))
    if done.is_file():
        old = json.loads(done.read_text())
        if old.get("case") == _case_record(case) and old.get("config") == cfg.to_dict():
            if not (work / "datasets" / case.name / "dataset.toml").is_file():
                return old  # its dataset removed: the stored figures are all there is
            # measured again (cheap): a finished run gets the figures of the current measures
            ds = Dataset.load(work / "datasets" / case.name)
            fresh = json.loads(json.dumps({**old, **measure(run_dir, ds, body_truth, ds.load_body())}))
            if case.table1:
                fresh["table1"] = table1_check(fresh["variables"])
            if fresh != old:
                atomic_write_text(done, json.dumps(fresh, indent=1))
            return fresh
    t_start = time.perf_counter()
    motion = case_motion(case, body_truth)
    motion.write_csv(work / "motions" / f"{case.name}.csv")
    rep = synthesise(motion, case.scene, work / "datasets" / case.name,
                     settings=SynthSettings(spp=case.spp, scale=case.scale), progress=progress)  # fmt: skip
    ds = Dataset.load(work / "datasets" / case.name)
    track(ds, run_dir, cfg, resume=(run_dir / "state.json").is_file(), progress=progress)
    result = {"case": _case_record(case), "seed": seed, "config": cfg.to_dict(), "dataset": str(ds.root),
              "synth_seconds_per_frame": rep.seconds_per_frame if rep.rendered else None,
              **measure(run_dir, ds, body_truth, ds.load_body())}  # fmt: skip
    result["wall_s"] = time.perf_counter() - t_start  # synthesis, tracking and measures in this call
    if case.table1:
        result["table1"] = table1_check(result["variables"])
    atomic_write_text(done, json.dumps(result, indent=1))
    return result


def _case_record(case: Case) -> dict:
    rec = asdict(case)
    rec["frames"] = list(case.frames) if case.frames else None
    return rec


# ---------------------------------------------------------------------------- the suite
def summarise(results: dict) -> dict:
    """Per target, the cases that fail it; pooled field counts; ``all_pass``.

    ``results`` maps case keys to :func:`run_case` results. A target a case cannot judge
    (None: no lost field for the recall, no variable of a class) counts as passed.
    """
    keys = (
        "orientation",
        "pelvis",
        "limb_angles",
        "limb_directions",
        "joint_centres",
        "no_field_lost",
        "flag_recall",
        "false_flags",
    )
    failing = {k: [c for c, r in results.items() if r["targets"][k] is False] for k in keys}
    tables = [c for c, r in results.items() if "table1" in r and not r["table1"]["within"]]
    lost = sum(len(r["fields"]["lost"]) for r in results.values())
    fields = sum(r["frames"] for r in results.values())
    flagged_lost = sum(len(set(r["fields"]["lost"]) & set(r["fields"]["flagged"])) for r in results.values())
    flagged_good = sum(len(set(r["fields"]["flagged"]) - set(r["fields"]["lost"])) for r in results.values())
    return {"cases": len(results), "fields": fields, "lost_fields": lost,
            "wall_s": sum(r.get("wall_s") or 0.0 for r in results.values()),
            "flag_recall": flagged_lost / lost if lost else None,
            "false_flag_rate": flagged_good / (fields - lost) if fields > lost else None,
            "failing": failing, "table1_failing": tables,
            "all_pass": not any(failing.values()) and not tables}  # fmt: skip


def run_suite(cases: list[Case], out: str | os.PathLike, work: str | os.PathLike, seeds=(0,), config=None,
              progress: bool = False, echo=None, backend: dict | None = None) -> dict:  # fmt: skip
    """Run every case with every seed, writing ``out`` (JSON) after each.

    Parameters
    ----------
    cases : list of Case
    out : str or Path
        The JSON: ``machine`` (:func:`machine`), ``backend``, ``config``, ``cases`` (case key
        ``NAME-seedK`` -> :func:`run_case` result) and ``summary`` (:func:`summarise`).
    work : str or Path
        Work folder of :func:`run_case` (reused by a rerun).
    seeds : sequence of int
    config : TrackConfig, optional
    echo : callable, optional
        Called with one line per finished case.
    backend : dict, optional
        ``mitrack.render.backend.describe()`` of the caller, which chose the variant (this
        layer does not import the renderer); default: the first case's ``run.json`` record.

    Returns
    -------
    dict
        What was written to ``out``.
    """
    from ..io.files import atomic_write_text
    from ..track.run import TrackConfig

    out, work = Path(out), Path(work)
    doc = {"machine": machine(), "backend": backend, "config": (config or TrackConfig()).to_dict(),
           "seeds": list(seeds), "cases": {}, "summary": None}  # fmt: skip
    for case in cases:
        for seed in seeds:
            key = f"{case.name}-seed{seed}"
            r = run_case(case, work, seed, config, progress)
            doc["cases"][key] = r
            doc["backend"] = doc["backend"] or r["backend"]
            doc["summary"] = summarise(doc["cases"])
            atomic_write_text(out, json.dumps(doc, indent=1))
            if echo is not None:
                echo(_line(key, r))
    return doc


def _line(key: str, r: dict) -> str:
    """One line per finished case for the console."""
    j, f, w = r["joint_centres"], r["fields"], r["targets"]["worst"]
    spf, dw = r["seconds_per_field"], (r.get("limb_directions") or {}).get("worst_rms_deg")
    return (f"{key}: {r['frames']} fields, {len(r['tracked'])} variables; joint centres RMS {j['rms_mm']:.1f} "
            f"max {j['max_mm']:.1f} mm; lost {len(f['lost'])}, flagged {len(f['flagged'])}; worst RMS "
            + ", ".join(f"{c} {x:.2f}" for c, x in w.items())
            + (f", limb direction {dw:.2f}" if dw is not None else "")
            + (f"; {spf:.1f} s/field" if spf is not None else ""))  # fmt: skip
