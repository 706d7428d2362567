"""``mitrack demo``: synthesise the half-twist, track it, evaluate it against the truth.

The main job on the shipped defaults: the half-twisting forward somersault of Yeadon,
Trewartha & Knight (2004) rendered with the smooth truth body in ``synthetic-3view``, then
tracked with the ellipsoid body, with the paper's Table 1 printed beside ours and a contact
sheet of target / model / target-through-mask images. Each step resumes if interrupted.

By default the first 5 of the 11 frames are tracked, to keep the run to a few minutes on
2 cores; ``--frames 11`` tracks the whole flight, inverted and twisting phase included
(measured times and errors: docs/results.md).
"""

from __future__ import annotations

import time
from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("demo", help="synthesise, track and evaluate the half-twist")
    p.add_argument("--out", default="demo-out", help="output folder (default: demo-out)")
    p.add_argument(
        "--frames",
        type=int,
        default=5,
        help="frames of the 11-frame half-twist to track (default 5, 3-4 min on 2 cores; 11: 6-8 min)",
    )
    p.add_argument("--optimizer", choices=("gradient", "stepping"), default="gradient")
    p.add_argument("--no-progress", action="store_true")
    return p


def contact_sheet(dataset, run: Path, path: Path, cameras=("front", "side")) -> None:
    """Rows per camera: target, model, target-through-mask; one column per frame."""
    import cv2
    import numpy as np

    from ..io.files import read_image, write_png

    rows = []
    for cam in cameras:
        tiles = {"target": [], "model": [], "through_mask": []}
        for f in dataset.frames:
            model = read_image(run / "images" / cam / f"{int(f):04d}_model.png")
            h, w = model.shape[:2]
            tgt = cv2.resize(read_image(dataset.image_path(int(f), cam)), (w, h), interpolation=cv2.INTER_AREA)
            tiles["target"].append(tgt)
            tiles["model"].append(model)
            tiles["through_mask"].append(read_image(run / "images" / cam / f"{int(f):04d}_through_mask.png"))
        rows += [np.hstack(tiles[k]) for k in ("target", "model", "through_mask")]
    write_png(path, np.vstack(rows).astype(np.uint8))


def run(args) -> int:
    import json

    from ..body.model import default_body_path
    from ..data.dataset import Dataset
    from ..data.synth import SynthSettings, synthesise
    from ..io.files import atomic_write_text
    from ..io.toml import scenes_dir
    from ..render import backend
    from ..report.evaluate import evaluate, table
    from ..track.run import TrackConfig, track

    backend.init(args.variant)
    out = Path(args.out)
    t0 = time.perf_counter()
    data = out / "dataset"
    print(f"mitrack demo: 1/3 synthesising the half-twist (truth body, 3 views) -> {data}")
    synthesise("half-twist", scenes_dir() / "synthetic-3view.toml", data,
               body_track=default_body_path(), settings=SynthSettings(spp=32, scale=0.5),
               frames=(0, args.frames), progress=not args.no_progress)  # fmt: skip
    ds = Dataset.load(data)
    t1 = time.perf_counter()
    run_dir = out / "run"
    print(f"mitrack demo: 2/3 tracking {len(ds.frames)} fields with the ellipsoid body -> {run_dir}")
    cfg = TrackConfig(optimizer=args.optimizer)
    track(ds, run_dir, cfg, resume=(run_dir / "state.json").exists(), progress=not args.no_progress)
    t2 = time.perf_counter()
    print("mitrack demo: 3/3 evaluating against the truth (paper: Yeadon et al. 2004, Table 1)")
    result = evaluate(run_dir, data / "truth.csv")
    atomic_write_text(out / "evaluation.json", json.dumps(result, indent=2))
    print(table(result))
    contact_sheet(ds, run_dir, out / "contact_sheet.png")
    print(f"mitrack demo: synth {t1 - t0:.0f} s, tracking {t2 - t1:.0f} s; "
          f"{out}/contact_sheet.png, {out}/evaluation.json")  # fmt: skip
    return 0
