#!/usr/bin/env python3
"""The loss check's noise floor and its reach: truth poses against single-variable errors.

For every frame of a synthetic dataset the silhouette check (:class:`mitrack.track.loss.LossCheck`,
the tracker's settings) is run at the truth pose, and for every ``--step``-th frame also at the
truth with one variable moved by a few degrees either way (the list ``--perturb``). The
joint-centre error of each pose against the truth body is beside it: a pose with a joint
centre over 50 mm off is *lost* by the movement suite's definition and should be flagged, the
truth pose never.

    python tools/bench_loss_check.py --dataset DIR [--out loss_check.json] [--step 2]
        [--config TRACK.toml] [--perturb l_arm_abduction:6,twist:6,...] [--run RUN]

With ``--run``, the poses of that run's ``track.csv`` are checked too (trial ``run``; every
frame): the false flags and the recall on a real tracker's results.

JSON: ``{"dataset", "trials": [{"frame", "trial", "joint_max_mm", "unexplained_cm2",
"outside_cm2", "lost", "reason"}], "summary": {"truth_flagged", "truth_fields", "lost_poses",
"lost_flagged", "good_poses", "good_flagged"}}``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

PERTURB = ("l_arm_abduction:6,r_arm_elevation:6,l_forearm_elevation:12,r_thigh_elevation:6,l_calf_elevation:10,"
           "twist:6,somersault:4,abdomen_flexion:8,head_flexion:15")  # fmt: skip


def trials(q0, variables, perturb: str):
    """The truth pose and its single-variable perturbations, ``(label, q)`` (degrees in ``perturb``)."""
    import numpy as np

    names = [v.name for v in variables]
    yield "truth", q0
    for item in perturb.split(","):
        name, deg = item.split(":")
        j = names.index(name)
        for sign in (1, -1):
            q = q0.copy()
            q[j] += sign * math.radians(float(deg))
            yield f"{name}{'+' if sign > 0 else '-'}{deg}", np.clip(q, variables.lower, variables.upper)


def run_poses(run: Path, variables) -> dict:
    """Frame -> pose (m, rad) of a run's ``track.csv``."""
    import numpy as np

    from mitrack.io.files import read_csv_rows

    _, rows = read_csv_rows(run / "track.csv")
    cols = [f"{v.name}_{v.display_unit}" for v in variables]
    return {int(r["frame"]): variables.from_display(np.array([[float(r[c]) for c in cols]]))[0] for _, r in rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--out", default="loss_check.json")
    ap.add_argument("--step", type=int, default=2, help="every STEP-th frame")
    ap.add_argument("--config", default=None, help="a TOML with [track] tables over the defaults")
    ap.add_argument("--perturb", default=PERTURB, help="NAME:DEG,... variables moved either way")
    ap.add_argument("--run", default=None, help="a tracking run of the dataset whose poses are checked too")
    args = ap.parse_args(argv)
    from mitrack.render import backend

    backend.init()
    from mitrack.body.model import load_body
    from mitrack.data.dataset import DATASET_FILE, Dataset
    from mitrack.io.toml import resolve_path
    from mitrack.report.joints import LOST_MM, joint_centre_errors
    from mitrack.track.run import TrackConfig, Tracker

    ds = Dataset.load(args.dataset)
    cfg = TrackConfig.from_file(args.config) if args.config else TrackConfig()
    tr = Tracker(ds, cfg, log=lambda s: None)
    ref = ds.synthesis.get("body_truth")
    body_truth = load_body(resolve_path(ref, ds.root / DATASET_FILE)) if ref else tr.body
    truth = ds.truth(tr.body)
    out = []
    tracked = run_poses(Path(args.run), tr.V) if args.run else {}
    for i, frame in enumerate(int(f) for f in ds.frames):
        poses = list(trials(truth.q[i], tr.V, args.perturb)) if i % args.step == 0 else [("truth", truth.q[i])]
        if frame in tracked:
            poses.append(("run", tracked[frame]))
        for label, q in poses:
            err = float(joint_centre_errors(truth.q[i], q, body_truth, tr.body)[0].max())
            c = tr.loss.check(frame, q, cfg.seed + 1009 * frame + 53)
            out.append({"frame": frame, "trial": label, "joint_max_mm": round(err, 1),
                        "unexplained_cm2": max(v["unexplained_cm2"] for v in c["views"]),
                        "outside_cm2": max(v["outside_cm2"] for v in c["views"]), "lost": c["lost"],
                        "reason": c["reason"]})  # fmt: skip
            print(json.dumps(out[-1]), flush=True)

    def counts(rows):
        lost = [t for t in rows if t["joint_max_mm"] > LOST_MM]
        good = [t for t in rows if t["joint_max_mm"] <= LOST_MM]
        return {"lost_poses": len(lost), "lost_flagged": sum(t["lost"] for t in lost),
                "good_poses": len(good), "good_flagged": sum(t["lost"] for t in good)}  # fmt: skip

    truth_rows = [t for t in out if t["trial"] == "truth"]
    summary = {"truth_fields": len(truth_rows), "truth_flagged": sum(t["lost"] for t in truth_rows),
               "perturbed": counts([t for t in out if t["trial"] not in ("truth", "run")]),
               "run": counts([t for t in out if t["trial"] == "run"])}  # fmt: skip
    Path(args.out).write_text(json.dumps({"dataset": str(ds.root), "trials": out, "summary": summary}, indent=1))
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
