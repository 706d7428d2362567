#!/usr/bin/env python3
"""Render timings per view on this machine, written as JSON.

Forward colour render (the scene's ``path`` integrator, max_depth 3, and mitrack's low-noise
``studio`` integrator), the mask (pixel-centre
ray cast), the pose update (vertex write + BVH rebuild) and one AD pass (forward + backward
through ``direct_projective``) of the default body in ``synthetic-3view``.

    python tools/bench_render.py --out bench_render.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def timed(fn, repeat=5):
    fn()  # warm-up: JIT compilation (kernels are cached on disk afterwards)
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_render.json")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    import drjit as dr

    from mitrack.body.model import default_body_path, load_body
    from mitrack.io.toml import scenes_dir
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene, load_scene
    from mitrack.score.objective import Objective

    spec = load_scene(scenes_dir() / "synthetic-3view.toml")
    body = load_body(default_body_path())
    V = body.variables
    q = V.pack({"pelvis_ap": 0.5, "pelvis_vertical": 1.6, "l_arm_abduction": 80}, display=True)
    results = {"machine": {"cores": __import__("os").cpu_count()}, "backend": backend.describe(), "views": []}
    for scale, label in ((0.25, "192x144"), (0.5, "384x288")):
        scene = Scene(spec, body, scale=scale)
        scene.set_pose(q)
        r = Renderer(scene)
        row = {"resolution": label}
        for spp in (4, 16):
            row[f"path_spp{spp}_ms"] = 1e3 * timed(lambda r=r, spp=spp: r.image(0, spp=spp, seed=1))
            row[f"studio_spp{spp}_ms"] = 1e3 * timed(
                lambda r=r, spp=spp: r.image(0, spp=spp, seed=1, integrator="studio")
            )
        row["mask_ms"] = 1e3 * timed(lambda r=r: r.mask(0))
        row["pose_update_ms"] = 1e3 * timed(lambda scene=scene: scene.set_pose(q))
        targets = [r.image(c, spp=16) for c in range(3)]
        obj = Objective(scene, targets, spp=16, cameras=[0], renderer=r)
        row["ad_fwd_bwd_spp16_ms"] = 1e3 * timed(lambda obj=obj: obj.gradient_ad(q, [0, 2], seed=1), repeat=3)
        dr.sync_thread()
        results["views"].append(row)
        print(row)
    with open(args.out, "w") as f:
        json.dump(results, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
