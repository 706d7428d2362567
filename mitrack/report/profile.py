"""Where a field's time goes: the tracker's phases, its renders and Dr.Jit's kernels.

:func:`profile_fields` tracks the first fields of a dataset under :mod:`cProfile` with Dr.Jit's
kernel history on, and splits each field's wall time three ways:

* by **phase** of the tracker (start estimate, pass 0, joint passes, final score, the loss
  check; a recovery's passes count as joint passes) and by the **operations** inside them
  (forward scores, AD gradients, posing the body and rebuilding the scene's acceleration
  structure, the baked indirect light, the part silhouettes, the outline-motion metric,
  background plates, field views, the coarse pass's checks and the loss check's whole-frame
  renders), each the cumulative time of the functions named in :data:`OPERATIONS`;
* by what **Dr.Jit** did: executing kernels, generating their IR (``codegen``, every launch)
  and compiling them with LLVM (``backend``, only kernels missing from the in-memory and disk
  caches), from :func:`drjit.kernel_history`;
* the rest, ``python``: the wall time that no kernel accounts for (tracing, numpy, the
  optimisers' bookkeeping and the interpreter).

The operations overlap (an AD gradient poses the body too), so they do not sum to the wall
time; the Dr.Jit split and ``python`` do.
"""

from __future__ import annotations

import cProfile
import pstats
import time

__all__ = ["OPERATIONS", "PHASES", "profile_fields", "kernel_times", "cumulative_seconds"]

#: Phases of :meth:`mitrack.track.tracker.Tracker.track_field`: label -> (file suffix, function).
PHASES = {
    "start estimate": ("track/phases.py", "start_estimate"),
    "pass 0 (hierarchy)": ("track/hierarchy.py", "run"),
    "joint passes": ("track/phases.py", "joint_passes"),
    "final score": ("track/phases.py", "final_score"),
    "loss check": ("track/loss.py", "check"),
}

#: Operations: label -> (file suffix, function) whose cumulative time is reported.
OPERATIONS = {
    "forward scores": ("score/objective.py", "value"),
    "AD gradients": ("score/objective.py", "gradient_ad"),
    "finite differences": ("optimise/finite_differences.py", "fd_gradient"),
    "pose and scene update (BVH)": ("render/scene.py", "set_pose"),
    "pose and scene update, AD": ("render/scene.py", "set_pose_dr"),
    "indirect light bake": ("render/indirect.py", "bake_indirect"),
    "part silhouettes": ("score/fieldview.py", "f"),
    "outline-motion metric": ("score/metric.py", "motion_metric"),
    "background plates": ("track/tracker.py", "plate"),
    "field views (targets, windows)": ("score/fieldview.py", "__init__"),
    "quadratic refinement": ("optimise/refine.py", "quadratic_refine"),
    "valley step": ("track/valley.py", "valley_search"),
    "coarse checks (retry, vetting, limb scan)": ("track/checks.py", "after_coarse"),
    "whole-frame renders (loss check)": ("render/renderer.py", "image"),
}


def cumulative_seconds(stats: pstats.Stats, table: dict) -> dict:
    """Cumulative seconds of each ``table`` entry's function in ``stats`` (0 if never called).

    A function matches by its name and the end of its file's path (``/`` separated), so
    that ``("score/objective.py", "value")`` is :meth:`Objective.value` and no other
    ``value``. Recursive calls are counted once (cProfile's cumulative time).
    """
    out = {}
    for label, (suffix, name) in table.items():
        total = 0.0
        for (file, _, func), (_, _, _, cum, _) in stats.stats.items():
            if func == name and file.replace("\\", "/").endswith(suffix):
                total += cum
        out[label] = total
    return out


def kernel_times(history: list) -> dict:
    """Seconds of Dr.Jit's work in a :func:`drjit.kernel_history` list.

    Returns ``execution`` (every operation's run time), ``codegen`` (IR generation of JIT
    kernels), ``backend`` (LLVM compilation of kernels that missed both caches), the number
    of JIT ``kernels`` launched and how many were ``compiled``.
    """
    import drjit as dr

    ms = {"execution": 0.0, "codegen": 0.0, "backend": 0.0}
    kernels = compiled = 0
    for h in history:
        ms["execution"] += float(h.get("execution_time", 0.0))
        if h.get("type") == dr.KernelType.JIT:
            kernels += 1
            ms["codegen"] += float(h.get("codegen_time", 0.0))
            if not h.get("cache_hit", True) and not h.get("cache_disk", True):
                compiled += 1
                ms["backend"] += float(h.get("backend_time", 0.0))
    return {**{k: v / 1000.0 for k, v in ms.items()}, "kernels": kernels, "compiled": compiled}


def profile_fields(dataset, config=None, fields: int = 3, log=None) -> dict:
    """Track the first ``fields`` fields of ``dataset`` and profile each (see the module).

    Parameters
    ----------
    dataset : mitrack.data.dataset.Dataset
    config : mitrack.track.config.TrackConfig, optional
        Default settings if None (images are never saved here).
    fields : int
        How many fields, from the first (the first includes the kernels' compilation when
        the cache is cold).

    Returns
    -------
    dict
        ``fields``: per field ``frame``, ``wall_s``, ``renders``, ``phases_s``,
        ``operations_s``, ``drjit_s`` (:func:`kernel_times`) and ``python_s``; ``mean``: the
        same averaged over the fields after the first (all fields if there is one).
    """
    import drjit as dr

    from ..track.tracker import Tracker

    tracker = Tracker(dataset, config, log=log or (lambda line: None))
    frames = [int(f) for f in dataset.frames][:fields]
    results, rows = [], []
    for k, frame in enumerate(frames):
        prof = cProfile.Profile()
        dr.kernel_history_clear()
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            t0 = time.perf_counter()
            prof.enable()
            res = tracker.track_field(k, frame, results)
            prof.disable()
            wall = time.perf_counter() - t0
            drjit = kernel_times(dr.kernel_history())
        results.append(res)
        stats = pstats.Stats(prof)
        busy = drjit["execution"] + drjit["codegen"] + drjit["backend"]
        rows.append({
            "frame": frame, "wall_s": wall, "renders": res.renders,
            "phases_s": cumulative_seconds(stats, PHASES),
            "operations_s": cumulative_seconds(stats, OPERATIONS),
            "drjit_s": drjit, "python_s": max(wall - busy, 0.0),
        })  # fmt: skip
    return {"fields": rows, "mean": _mean(rows[1:] or rows)}


def _mean(rows: list) -> dict:
    """The per-field figures of ``rows`` averaged (nested dicts of numbers)."""

    def avg(values):
        if isinstance(values[0], dict):
            return {key: avg([v[key] for v in values]) for key in values[0]}
        return float(sum(values) / len(values))

    keys = [k for k in rows[0] if k != "frame"]
    return {k: avg([r[k] for r in rows]) for k in keys}
