#!/usr/bin/env python3
"""Profile where a field's time goes (mitrack.report.profile) and write it as JSON.

    python tools/profile_track.py --dataset DIR --out profile.json [--fields 3] [--config TRACK.toml]

Without --dataset the 11-field half-twist is synthesised first (as tools/bench_track.py does).
The first field includes the kernels' compilation when Dr.Jit's kernel cache is cold; the
mean is over the fields after it.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from dataclasses import replace
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="profile.json")
    ap.add_argument("--dataset", default=None, help="dataset folder (default: synthesise the half-twist)")
    ap.add_argument("--fields", type=int, default=3, help="fields to profile, from the first")
    ap.add_argument("--config", default=None, help="a TOML with [track] tables over the defaults")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    from mitrack.body.model import default_body_path
    from mitrack.data.dataset import Dataset
    from mitrack.data.synth import SynthSettings, synthesise
    from mitrack.io.toml import scenes_dir
    from mitrack.report.profile import profile_fields
    from mitrack.track.config import TrackConfig

    data = Path(args.dataset) if args.dataset else Path(tempfile.mkdtemp(prefix="mitrack-profile-")) / "dataset"
    if not args.dataset:
        synthesise("half-twist", scenes_dir() / "synthetic-3view.toml", data, body_track=default_body_path(),
                   settings=SynthSettings(spp=32, scale=0.5), frames=(0, 11), progress=False)  # fmt: skip
    config = TrackConfig.from_file(args.config) if args.config else TrackConfig()
    out = {"dataset": str(data), "backend": backend.describe(),
           **profile_fields(Dataset.load(data), replace(config, save_images=False), args.fields)}  # fmt: skip
    Path(args.out).write_text(json.dumps(out, indent=1))
    m = out["mean"]
    print(f"mean over fields 2-{args.fields}: {m['wall_s']:.1f} s, {m['renders']:.0f} renders")
    for group in ("phases_s", "operations_s", "drjit_s"):
        print(" ", group, {k: round(v, 2) for k, v in m[group].items()})
    print(f"  python_s {m['python_s']:.2f}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
