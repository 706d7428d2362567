#!/usr/bin/env python3
"""Where one forward score's time goes, and whether Dr.Jit's frozen functions may replay it.

    python tools/profile_forward.py --dataset DIR --out forward.json [--field 3] [--poses 30] [--config TRACK.toml]

For the tracker's window objectives of one field (pass 0's coarse scale and the fine scale),
``--poses`` poses near the field's truth (or its initial pose) are scored one after the other,
as the passes do. Per scale: milliseconds per evaluation, split into posing the body with the
scene's update (the acceleration structure rebuilt), Dr.Jit's kernel execution and IR
generation, and the rest (tracing the Python integrator, launching, numpy).

Then the same evaluations through ``drjit.freeze`` (the render and the score recorded once,
replayed for later poses, every input passed as an argument): how often it recorded again,
and how far the replayed scores are from the traced ones. A frozen score that differs from
the traced one at the same pose and seed is wrong, not noise: both are deterministic.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def window_inputs(obj) -> tuple:
    """Everything :func:`window_scores` needs of objective ``obj`` but the seed: ``(scene,
    sensors, integrator, sampler, xs, ys, which, target, sizes, gains, spp, settings)``."""
    pixels, target = obj._window_list()
    r, sc = obj.renderer, obj.scene
    sizes = tuple(tuple(sc.cameras[c].size) for c in pixels.cameras)
    gains = tuple(tuple(np.broadcast_to(np.asarray(sc.gains[c], float), 3).tolist()) for c in pixels.cameras)
    return (sc.mi_scene, [sc.sensors[c] for c in pixels.cameras], sc.integrator(obj.integrator),
            r.sampler(0, 1, 1), pixels.xs, pixels.ys, pixels.camera, target, sizes, gains, obj.spp,
            obj.settings)  # fmt: skip


def window_scores(inputs: tuple, seed):
    """Per-pixel colour differences of an objective's window pixels (:func:`window_inputs`),
    as ``Objective._window_values`` computes them, with every Dr.Jit input in ``inputs`` so
    that ``drjit.freeze`` sees it (``seed``: an int, or a ``mi.UInt32`` for a frozen call)."""
    import drjit as dr
    import mitsuba as mi

    from mitrack.render.renderer import pixel_means
    from mitrack.score.difference import colour_difference_dr

    scene, sensors, integrator, sampler, xs, ys, which, target, sizes, gains, spp, settings = inputs

    n = dr.width(xs)
    s = sampler.clone()
    s.set_sample_count(spp)
    s.set_samples_per_wavefront(spp)
    s.seed(seed, n * spp)
    k = dr.arange(mi.UInt32, n * spp) // dr.opaque(mi.UInt32, spp)
    pix = mi.Point2f(mi.Float(dr.gather(mi.UInt32, xs, k)), mi.Float(dr.gather(mi.UInt32, ys, k))) + s.next_2d()
    cam = dr.gather(mi.UInt32, which, k)
    ray = weight = None
    for j, sensor in enumerate(sensors):
        W, H = sizes[j]
        pos = pix * mi.Point2f(dr.opaque(mi.Float, 1.0 / W), dr.opaque(mi.Float, 1.0 / H))
        r, w = sensor.sample_ray(sensor.shutter_open(), 0.0, pos, mi.Point2f(0.5))
        w = w * mi.Color3f(*(dr.opaque(mi.Float, g) for g in gains[j]))
        ray, weight = (r, w) if ray is None else (dr.select(cam == j, r, ray), dr.select(cam == j, w, weight))
    L, _, _ = integrator.sample(scene, s, ray, None, mi.Bool(True))
    samples = L * weight
    dr.eval(samples)
    return colour_difference_dr(pixel_means(samples, spp), target, settings)


def _split(obj, poses) -> dict:
    """Milliseconds per forward evaluation of ``obj`` at ``poses``, split (see the module)."""
    import drjit as dr

    from mitrack.report.profile import kernel_times

    obj.value(poses[0], seed=0)  # kernels compiled before timing
    pose_s, t0 = 0.0, time.perf_counter()
    dr.kernel_history_clear()
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        for i, q in enumerate(poses[1:], 1):
            t = time.perf_counter()
            obj.scene.set_pose(q, obj.segments)
            pose_s += time.perf_counter() - t
            obj.value(q, seed=i)
        k = kernel_times(dr.kernel_history())
    n, wall = len(poses) - 1, time.perf_counter() - t0
    rest = wall - pose_s - k["execution"] - k["codegen"] - k["backend"]
    return {"evaluations": n, "pixels": int(sum(obj._window_list()[0].counts)), "ms_per_evaluation": 1e3 * wall / n,
            "pose_and_scene_update_ms": 1e3 * pose_s / n, "kernels_ms": 1e3 * k["execution"] / n,
            "ir_generation_ms": 1e3 * k["codegen"] / n, "compilation_ms": 1e3 * k["backend"] / n,
            "kernels_compiled": k["compiled"], "rest_ms": 1e3 * rest / n}  # fmt: skip


def _frozen(obj, poses) -> dict:
    """Scores of ``poses`` traced and through ``drjit.freeze``, compared."""
    import drjit as dr
    import mitsuba as mi

    inputs = window_inputs(obj)
    # the pixel count is a Python integer inside (the sampler's seeding): a new count records anew
    frozen = dr.freeze(window_scores, state_fn=lambda inputs, seed: (dr.width(inputs[4]),), warn_after=10**6)
    traced, replayed, t = [], [], 0.0
    for q in poses:
        obj.scene.set_pose(q, obj.segments)
        traced.append(np.array(window_scores(inputs, 0), np.float64).mean())
        t0 = time.perf_counter()
        replayed.append(np.array(frozen(inputs, mi.UInt32(0)), np.float64).mean())
        t += time.perf_counter() - t0
    a, b = np.array(traced), np.array(replayed)
    rel = np.where(np.isfinite(b), np.abs(b - a) / np.abs(a), np.inf)
    return {"poses": len(poses), "recordings": int(frozen.n_recordings), "ms_per_call": 1e3 * t / len(poses),
            "replays_wrong": int(np.sum(rel > 1e-6)), "max_relative_difference": float(np.max(rel)),
            "traced": a.tolist(), "frozen": b.tolist()}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True, help="a dataset folder (synthetic: poses near its truth)")
    ap.add_argument("--out", default="forward.json")
    ap.add_argument("--field", type=int, default=3, help="which field of the dataset (its position)")
    ap.add_argument("--poses", type=int, default=30, help="poses scored per scale")
    ap.add_argument("--config", default=None, help="a TOML with [track] tables over the defaults")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    from mitrack.data.dataset import Dataset
    from mitrack.report.machine import machine
    from mitrack.track.config import TrackConfig
    from mitrack.track.tracker import Tracker

    ds = Dataset.load(args.dataset)
    config = TrackConfig.from_file(args.config) if args.config else TrackConfig()
    tracker = Tracker(ds, config, log=lambda line: None)
    frame = int(ds.frames[args.field])
    q = ds.truth(tracker.body).q[args.field] if ds.has_truth else ds.initial_q(tracker.body)
    rng = np.random.default_rng(0)
    moving = np.isin(np.arange(q.size), tracker.tracked)  # 0.01 m or rad of noise on the tracked variables
    poses = [q + rng.normal(0.0, 0.01, q.size) * moving for _ in range(args.poses)]
    out = {"machine": machine(), "backend": backend.describe(), "dataset": str(ds.root), "frame": frame,
           "triangles": int(len(tracker.scene(config.render.scale).mesh.faces)), "scales": {}}  # fmt: skip
    for scale in dict.fromkeys((config.first_scale, config.render.scale)):
        obj = tracker.objective(frame, scale, None, q)
        out["scales"][str(scale)] = _split(obj, poses)
        print(f"scale {scale}:", {k: round(v, 1) for k, v in out["scales"][str(scale)].items()})
    out["frozen"] = _frozen(tracker.objective(frame, config.first_scale, None, q), poses[: min(len(poses), 10)])
    f = out["frozen"]
    print(f"frozen: {f['recordings']} recordings for {f['poses']} poses; {f['replays_wrong']} replays wrong "
          f"(max relative difference {f['max_relative_difference']:.3g})")  # fmt: skip
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
