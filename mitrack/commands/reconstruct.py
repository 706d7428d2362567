"""``mitrack reconstruct``: 3D points from 2D points in two or more calibrated views.

Example::

    mitrack reconstruct --cameras Calib.toml --image cam1=cam1.csv --image cam2=cam2.csv \\
        --out points3d.csv

Each ``POINTS.csv`` has ``name,u,v`` or ``frame,name,u,v`` (pixels, origin top-left,
v down; ``--v-up`` when v was measured upward). A point is triangulated in each frame where
at least two views saw it (linear DLT triangulation; lens distortion removed first). The
output has ``frame,name,x,y,z,residual_px,n_views`` (metres, lab frame; residual = RMS
reprojection error over the views).
"""

from __future__ import annotations

import sys

import numpy as np

from ..io.toml import InputError


def add_parser(sub):
    p = sub.add_parser(
        "reconstruct",
        help="triangulate named 2D points seen by two or more calibrated cameras",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--cameras",
        required=True,
        metavar="CAMERAS.toml",
        help="cameras: Calib.toml, OpenCV .yml, or .dlt (with --size)",
    )
    p.add_argument(
        "--image",
        action="append",
        required=True,
        metavar="NAME=POINTS.csv",
        help="a camera's 2D points: [frame,]name,u,v in pixels (repeat)",
    )
    p.add_argument("--out", required=True, metavar="POINTS3D.csv")
    p.add_argument(
        "--v-up", action="store_true", help="v was measured upward from the bottom row (v_opencv = H - 1 - v)"
    )
    p.add_argument("--size", default=None, metavar="WxH", help="image size, for camera files that lack it (DLT files)")
    return p


def run(args) -> int:
    from ..calibration import files as calib_io
    from ..calibration import points
    from ..calibration.triangulate import triangulate_named
    from ..io.files import write_table_csv

    size = points.parse_size(args.size) if args.size else None
    cameras = {c.name: c for c in calib_io.read_cameras(args.cameras, size=size)}
    images = points.parse_named_paths(args.image)
    views = []
    for name, path in images:
        if name not in cameras:
            raise InputError(
                f"--image {name}={path}: no camera {name!r} in {args.cameras} (cameras: {', '.join(cameras)})"
            )
        views.append((cameras[name], points.read_points_csv(path, cameras[name].size, v_up=args.v_up, frames=True)))
    if len(views) < 2:
        raise InputError("--image: triangulation needs points from at least two cameras")
    order, result = triangulate_named(views)
    rows, skipped = [], {}
    for j, (frame, point) in enumerate(order):
        if result.reasons[j]:
            skipped.setdefault(result.reasons[j], []).append(f"{point}@{frame}")
            continue
        x, y, z = (float(v) for v in result.points[j])
        rows.append([frame, point, x, y, z, float(result.residual_px[j]), int(result.n_views[j])])
    if not rows:
        reasons = "; ".join(f"{len(which)} point(s) {reason}" for reason, which in skipped.items())
        raise InputError(f"--image: no point could be triangulated ({reasons}; point names must match)")
    for reason, which in skipped.items():
        print(
            f"mitrack reconstruct: skipped {len(which)} point(s), {reason}: "
            f"{', '.join(which[:5])}{' ...' if len(which) > 5 else ''}",
            file=sys.stderr,
        )
    write_table_csv(args.out, ["frame", "name", "x", "y", "z", "residual_px", "n_views"], rows)
    res = np.array([r[5] for r in rows])
    print(f"wrote {len(rows)} point(s) to {args.out}; residual median {np.median(res):.3f} px, max {res.max():.3f} px")
    return 0
