"""Synthetic accuracy of the camera calibration, for two control-object geometries.

Usage::

    python tools/bench_calibration.py --out bench_calibration.json [--seeds 20]

For each geometry (a cube-shaped control volume viewed by a 768x576 camera) and each seed,
40 control points with 0.5 px Gaussian noise are calibrated by the DLT back-computation, the
restricted 7-parameter fit and the full model, and the camera errors against the true camera
are summarised (median and 90th percentile over the seeds). Also the exact-data (no noise)
errors. The geometry comes from :mod:`mitrack.calibration.synthetic`; this is also the tool
to plan a control object: try ``--side``/``--distance`` values before building one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

_ROOT = str(Path(__file__).resolve().parents[1])
if _ROOT not in sys.path:  # run as a script from a checkout without installing mitrack
    sys.path.insert(0, _ROOT)

from mitrack.calibration.dlt import calibrate_camera, camera_from_projection  # noqa: E402
from mitrack.calibration.refine import fit_restricted  # noqa: E402
from mitrack.calibration.synthetic import camera_errors, simulate_control  # noqa: E402

#: The two geometries reported in docs/calibration.md.
GEOMETRIES = {
    "3m_frame_at_5m": {"side": 3.0, "distance": 5.0, "focal_px": 700.0, "layout": "frame"},
    "2m_frame_at_7m": {"side": 2.0, "distance": 7.0, "focal_px": 700.0, "layout": "frame"},
    "3m_uniform_at_5m": {"side": 3.0, "distance": 5.0, "focal_px": 700.0, "layout": "uniform"},
    "2m_uniform_at_7m": {"side": 2.0, "distance": 7.0, "focal_px": 700.0, "layout": "uniform"},
}


def _summary(values: list[dict]) -> dict:
    out = {}
    for key in values[0]:
        v = np.array([d[key] for d in values])
        out[key] = {"median": float(np.median(v)), "p90": float(np.percentile(v, 90))}
    return out


def bench_geometry(geometry: dict, seeds: int, noise_px: float, anneal_maxiter: int) -> dict:
    rows: dict[str, list] = {"dlt": [], "restricted": [], "full": []}
    rms_ratio = []
    for seed in range(seeds):
        X, x, truth = simulate_control(**geometry, noise_px=noise_px, seed=seed)
        for model in rows:
            r = calibrate_camera(X, x, truth.size, model=model, anneal_maxiter=anneal_maxiter, seed=seed)
            rows[model].append({**camera_errors(r.camera, truth), "rms_px": r.rms_px})
            if model == "restricted":
                ref, _ = fit_restricted(X, x, truth.size, truth, anneal_maxiter=0)
                ref_rms = np.sqrt(np.mean(np.sum((ref.project(X) - x) ** 2, axis=1)))
                rms_ratio.append(float(r.rms_px / ref_rms))
    X, x, truth = simulate_control(**geometry, noise_px=0.0, seed=0)
    exact = calibrate_camera(X, x, truth.size, model="dlt")
    back = camera_from_projection(exact.dlt.P, truth.size, points=X)
    return {
        "geometry": geometry,
        "noise_px": noise_px,
        "seeds": seeds,
        "models": {m: _summary(v) for m, v in rows.items()},
        "restricted_rms_over_true_start_rms": {"max": max(rms_ratio), "min": min(rms_ratio)},
        "exact_data": {"dlt_rms_px": exact.dlt.rms_px, **camera_errors(back, truth)},
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="JSON file to write")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--noise", type=float, default=0.5, help="image noise (px, per coordinate)")
    p.add_argument("--anneal-maxiter", type=int, default=100)
    p.add_argument("--side", type=float, help="extra geometry: control cube edge (m)")
    p.add_argument("--distance", type=float, help="extra geometry: camera distance (m)")
    p.add_argument("--focal", type=float, default=700.0, help="extra geometry: focal (px)")
    p.add_argument(
        "--layout",
        choices=("frame", "uniform"),
        default="frame",
        help="extra geometry: control points on the cube edges or inside it",
    )
    args = p.parse_args(argv)
    geometries = dict(GEOMETRIES)
    if args.side and args.distance:
        geometries["custom"] = {
            "side": args.side,
            "distance": args.distance,
            "focal_px": args.focal,
            "layout": args.layout,
        }
    t0 = time.perf_counter()
    report = {name: bench_geometry(g, args.seeds, args.noise, args.anneal_maxiter) for name, g in geometries.items()}
    report["seconds"] = time.perf_counter() - t0
    from mitrack.io.files import atomic_write_text

    atomic_write_text(args.out, json.dumps(report, indent=2) + "\n")
    for name, r in report.items():
        if name == "seconds":
            continue
        m = r["models"]["restricted"]
        print(
            f"{name}: restricted median centre {m['centre_mm']['median']:.2f} mm, focal "
            f"{m['focal_pct']['median']:.3f} %, orientation "
            f"{m['orientation_deg']['median']:.4f} deg, RMS {m['rms_px']['median']:.3f} px"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
