"""``mitrack calibrate``: cameras from a 3D control object (DLT, then the 7-parameter fit).

Example::

    mitrack calibrate --control control.csv --image cam1=cam1.csv --image cam2=cam2.csv \\
        --size 768x576 --out Calib.toml

``control.csv`` has columns ``name,x,y,z`` (metres, lab frame, z up); each ``POINTS.csv``
has ``name,u,v`` (pixels, origin top-left, v down; ``--v-up`` when v was measured upward).
Points are matched by name; control points a view did not see are skipped, while an image
point that is not in the control file is an error (a typo must not be ignored).
"""

from __future__ import annotations

import sys

import numpy as np

from ..io.toml import InputError


def add_parser(sub):
    from ..calibration.dlt import MODELS
    from ..calibration.refine import DEFAULT_BOUNDS

    p = sub.add_parser(
        "calibrate",
        help="calibrate cameras from a 3D control object",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--control", required=True, metavar="CONTROL.csv", help="control points: name,x,y,z in metres (lab frame, z up)"
    )
    p.add_argument(
        "--image",
        action="append",
        required=True,
        metavar="NAME=POINTS.csv",
        help="a camera's digitised control points: name,u,v in pixels (repeat)",
    )
    p.add_argument("--size", required=True, metavar="WxH", help="image size in pixels")
    p.add_argument(
        "--out",
        required=True,
        metavar="CAMERAS.toml",
        help="output cameras (.toml Calib.toml; .yml OpenCV; .dlt coefficients)",
    )
    p.add_argument(
        "--v-up", action="store_true", help="v was measured upward from the bottom row (v_opencv = H - 1 - v)"
    )
    p.add_argument(
        "--model",
        choices=MODELS,
        default="restricted",
        help="dlt: back-computed DLT camera; restricted (default): the 7 parameters "
        "centre, orientation, focal length; full: + principal point, k1, k2",
    )
    p.add_argument(
        "--anneal-maxiter",
        type=int,
        default=300,
        metavar="N",
        help="dual_annealing iterations of the restricted fit (0: local fit only)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the annealing")
    p.add_argument(
        "--centre-bound",
        type=float,
        default=DEFAULT_BOUNDS["centre"],
        metavar="FRACTION",
        help="annealing bound on the centre, fraction of the camera distance",
    )
    return p


def run(args) -> int:
    from ..calibration import files as calib_io
    from ..calibration import points
    from ..calibration.dlt import calibrate_camera

    size = points.parse_size(args.size)
    images = points.parse_named_paths(args.image)
    if args.anneal_maxiter < 0:
        raise InputError(f"--anneal-maxiter: must be >= 0, got {args.anneal_maxiter}")
    if not args.centre_bound > 0:
        raise InputError(f"--centre-bound: must be positive, got {args.centre_bound}")
    control_names, control = points.read_control_csv(args.control)
    index = {n: i for i, n in enumerate(control_names)}
    cameras = []
    for name, path in images:
        obs = points.read_points_csv(path, size, v_up=args.v_up)
        unknown = [n for _, n, _ in obs if n not in index]
        if unknown:
            raise InputError(f"{path}: point {unknown[0]!r} is not in the control file {args.control}")
        names = [n for _, n, _ in obs]
        world = control[[index[n] for n in names]]
        image = np.array([uv for _, _, uv in obs], dtype=np.float64).reshape(-1, 2)
        result = calibrate_camera(
            world,
            image,
            size,
            name=name,
            names=names,
            model=args.model,
            bounds={"centre": args.centre_bound},
            anneal_maxiter=args.anneal_maxiter,
            seed=args.seed,
        )
        if not result:
            raise InputError(f"{path}: camera {name!r}: calibration failed: {result.reason}")
        cameras.append(result.camera)
        print(summary(result, path))
        if result.at_bounds:
            print(
                f"mitrack calibrate: warning: camera {name!r} ended on the annealing bound "
                f"of {', '.join(result.at_bounds)}; check the control data",
                file=sys.stderr,
            )
    calib_io.write_cameras(cameras, args.out)
    print(f"wrote {len(cameras)} camera(s) to {args.out}")
    return 0


def summary(result, path="") -> str:
    """A few lines describing a :class:`mitrack.calibration.dlt.Calibration`."""
    cam = result.camera
    c = cam.center
    axis = cam.R[2]  # optical axis (camera +Z) in the world frame
    azimuth = np.degrees(np.arctan2(axis[1], axis[0]))
    elevation = np.degrees(np.arcsin(np.clip(axis[2], -1, 1)))
    K = cam.matrix
    worst, worst_px = result.worst
    lines = [
        f"camera {cam.name} ({path}): {len(result.residuals_px)} control points, model {result.model}",
        f"  centre [{c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}] m; optical axis azimuth "
        f"{azimuth:.2f} deg, elevation {elevation:.2f} deg",
        "  rotation (Rodrigues, world->camera) [" + ", ".join(f"{np.degrees(v):.3f}" for v in cam.rotation) + "] deg",
        f"  focal length {K[0, 0]:.2f} px"
        + (f" x {K[1, 1]:.2f} px" if K[0, 0] != K[1, 1] else "")
        + f"; principal point ({K[0, 2]:.2f}, {K[1, 2]:.2f}) px",
        f"  reprojection RMS {result.rms_px:.3f} px (DLT {result.dlt.rms_px:.3f} px); "
        f"worst point {worst} {worst_px:.3f} px",
    ]
    if np.any(cam.distortions != 0):
        lines.insert(4, f"  distortion k1 {cam.distortions[0]:.4g}, k2 {cam.distortions[1]:.4g}")
    return "\n".join(lines)
