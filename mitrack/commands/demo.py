"""``mitrack demo``: the main job on the shipped defaults.

Until the tracker lands this renders the default studio (``synthetic-3view``) with the
default tracking body at a mid-flight pose, and writes the model images, masks and a
contact sheet.
"""

from __future__ import annotations

import time
from pathlib import Path

DEMO_POSE = {  # metres and degrees
    "pelvis_ap": 0.5, "pelvis_vertical": 1.5, "somersault": 30.0, "twist": 20.0,
    "l_arm_abduction": 100.0, "r_arm_abduction": 60.0, "l_thigh_elevation": 30.0,
    "r_thigh_elevation": 20.0, "l_foot_elevation": 10.0, "r_foot_elevation": 10.0,
}  # fmt: skip


def add_parser(sub):
    p = sub.add_parser("demo", help="run the main job on the shipped defaults")
    p.add_argument("--out", default="demo-out", help="output folder (default: demo-out)")
    return p


def run(args) -> int:
    import numpy as np

    from .. import backend
    from ..body import default_body_path, load_body
    from ..config import scenes_dir
    from ..io import encode_srgb8, write_png
    from ..render import Renderer
    from ..scene import Scene, load_scene

    backend.init(args.variant)
    t0 = time.perf_counter()
    spec = load_scene(scenes_dir() / "synthetic-3view.toml")
    body = load_body(default_body_path())
    scene = Scene(spec, body)
    scene.set_pose(body.variables.pack(DEMO_POSE, display=True))
    r = Renderer(scene)
    out = Path(args.out)
    tiles = []
    for c, cam in enumerate(scene.cameras):
        img = encode_srgb8(r.image(c))
        mask = r.mask(c)
        write_png(out / f"model_{cam.name}.png", img)
        write_png(out / f"mask_{cam.name}.png", (mask * 255).astype(np.uint8))
        tiles.append(np.vstack([img, np.repeat((mask * 255).astype(np.uint8)[..., None], 3, 2)]))
    write_png(out / "contact_sheet.png", np.hstack(tiles))
    print(f"mitrack demo: rendered {len(tiles)} views of {body.name} in {spec.name} "
          f"({time.perf_counter() - t0:.1f} s) -> {out}/contact_sheet.png")  # fmt: skip
    return 0
