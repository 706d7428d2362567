"""``mitrack report``: a run against digitised data, as report.html, report.json, CSVs and figures.

Example::

    mitrack report runs/ht --digitised digitised.trc --repeat digitised-2.trc --out report-ht

``--digitised`` is a motion CSV of pose variables, a 3D landmark file (TRC, C3D, CSV) or, given
as ``NAME=POINTS.csv`` once per camera, 2D points per camera (``[frame,]name,u,v`` pixels),
triangulated with the dataset's cameras (or ``--cameras``). Method and units: docs/report.md.
"""

from __future__ import annotations


def add_parser(sub):
    from ..report.comparison import DEFAULT_STRIP_FIELDS

    p = sub.add_parser("report", help="compare a run with digitised data: report.html, JSON, CSVs, figures",
                       description=__doc__.split("\n\n")[0])  # fmt: skip
    p.add_argument("run", help="run folder (track.csv, run.json)")
    p.add_argument("--digitised", required=True, action="append", metavar="FILE|CAMERA=POINTS.csv",
                   help="motion CSV, landmark file (.trc, .c3d, .csv), or 2D points per camera (repeat)")  # fmt: skip
    p.add_argument("--repeat", action="append", default=None, metavar="FILE|CAMERA=POINTS.csv",
                   help="a second digitisation of the same footage (the digitising precision)")  # fmt: skip
    p.add_argument("--dataset", default=None, help="the run's dataset folder (default: the one run.json names)")
    p.add_argument("--out", required=True, help="report folder to write")
    p.add_argument(
        "--map",
        default=None,
        help="name map of landmark or 2D point names: a built-in name "
        "(HALPE_26 ...) or a TOML file (default: none if they name body points, else the first that fits)",
    )
    p.add_argument("--up", choices=("y", "z"), default=None, help="up axis of TRC/C3D files (TRC y, C3D z)")
    p.add_argument("--cameras", default=None, help="cameras of 2D points (Calib.toml, OpenCV .yml; default: the "
                   "dataset's scene cameras at its image size)")  # fmt: skip
    p.add_argument("--v-up", action="store_true", help="2D points: v measured upward from the bottom row")
    p.add_argument(
        "--strip-fields",
        type=int,
        default=DEFAULT_STRIP_FIELDS,
        metavar="N",
        help=f"fields in the image strips, evenly spaced (default {DEFAULT_STRIP_FIELDS}; 0: none)",
    )
    p.add_argument("--no-render", action="store_true",
                   help="do not render the strips' model images when the run saved none (no strips then)")  # fmt: skip
    return p


def _cameras(args, ds):
    """The cameras of 2D points: ``--cameras``, or the dataset's scene cameras at its image size."""
    if args.cameras:
        from ..calibration import files as calib_io

        return {c.name: c for c in calib_io.read_cameras(args.cameras)}
    spec = ds.load_scene()
    out = {}
    for c, name in enumerate(ds.cameras):
        cam = next(k for k in spec.cameras if k.name == name)
        w_img, w_cam = ds.image_sizes[c][0], (ds.camera_sizes or ds.image_sizes)[c][0]
        out[name] = cam if w_img == w_cam else cam.scaled(w_img / w_cam)
    return out


def triangulated(items: list[str], option: str, args, ds):
    """2D points per camera (``NAME=POINTS.csv`` items) triangulated into one Landmarks."""
    import numpy as np

    from ..calibration import points
    from ..calibration.triangulate import triangulate_named
    from ..io.landmarks import Landmarks
    from ..io.toml import InputError

    cameras = _cameras(args, ds)
    views = []
    for name, path in points.parse_named_paths(items, option):
        if name not in cameras:
            raise InputError(f"{option} {name}={path}: no camera {name!r} (cameras: {', '.join(cameras)})")
        views.append((cameras[name], points.read_points_csv(path, cameras[name].size, v_up=args.v_up, frames=True)))
    if len(views) < 2:
        raise InputError(f"{option}: 2D points need at least two cameras (NAME=POINTS.csv, once per camera)")
    keys, tri = triangulate_named(views)
    frames = sorted({f for f, _ in keys})
    names = list(dict.fromkeys(n for _, n in keys))
    xyz = np.full((len(frames), len(names), 3), np.nan)
    for j, (f, n) in enumerate(keys):
        if not tri.reasons[j]:
            xyz[frames.index(f), names.index(n)] = tri.points[j]
    source = ", ".join(items)
    if not np.isfinite(xyz).any():
        raise InputError(f"{option} {source}: no point could be triangulated ({tri.reasons[0]}; names must match)")
    return Landmarks(tuple(names), np.array(frames), np.array([ds.time(f) for f in frames]), xyz,
                     float(ds.fps), source)  # fmt: skip


def _source(items, option, args, ds):
    """One file, or the landmarks triangulated from ``NAME=POINTS.csv`` items."""
    from ..io.toml import InputError

    if items is None:
        return None
    if any("=" in i for i in items):
        return triangulated(items, option, args, ds)
    if len(items) > 1:
        raise InputError(f"{option}: give one file (several only as CAMERA=POINTS.csv, one per camera)")
    return items[0]


def run(args) -> int:
    from ..io.toml import InputError
    from ..report.compare import load_run
    from ..report.comparison import write_report

    if args.strip_fields < 0:
        raise InputError(f"--strip-fields: must be an integer >= 0, got {args.strip_fields}")
    ds = load_run(args.run, args.dataset).dataset
    digitised = _source(args.digitised, "--digitised", args, ds)
    repeat = _source(args.repeat, "--repeat", args, ds)
    render = args.strip_fields > 0 and not args.no_render
    if render:
        from ..render import backend

        backend.init(args.variant)
    result = write_report(args.run, digitised, args.out, repeat=repeat, dataset=args.dataset, map_spec=args.map,
                          up=args.up, strip_fields=args.strip_fields, render=render)  # fmt: skip
    o = result["joints_overall"]
    print(
        f"mitrack report: {result['frames']} frames compared, {len(result['variables'])} variables; joint "
        f"centres RMS {o['rms_mm'] or float('nan'):.1f} mm; flagged fields: {len(result['flagged'])}"
    )
    for name, v in result["variables"].items():
        prec = f", precision {v['precision_rms']:.2f}" if v.get("precision_rms") is not None else ""
        print(f"  {name:20s} RMS {v['rms']:8.2f} {v['unit']:3s} max {v['max']:8.2f}{prec}")
    print(f"wrote {args.out}/report.html, report.json, CSVs and figures/")
    return 0
