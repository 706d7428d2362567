"""``mitrack import``: a dataset folder from calibrated footage (``docs/footage.md``).

The module is ``import_`` because ``import`` is a Python keyword; the command is ``import``.
"""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("import", help="a dataset from calibrated videos or image sequences (docs/footage.md)")
    p.add_argument("--calib", default=None, help="Calib.toml (Pose2Sim/anipose), OpenCV .yml/.xml/.json, "
                   ".dlt/.txt DLT coefficients or a mitrack scene file")  # fmt: skip
    p.add_argument("--video", action="append", default=[], metavar="CAM=FILE",
                   help="a camera's video (CAM: its name in the calibration file); repeat per camera")  # fmt: skip
    p.add_argument("--images", action="append", default=[], metavar="CAM=DIR_OR_PATTERN",
                   help="a camera's images: a folder, a printf pattern (f/%%04d.png) or a glob (f/*.jpg)")  # fmt: skip
    p.add_argument("--out", default=None, help="dataset folder to write (new or empty)")
    p.add_argument("--frames", default=None, metavar="FIRST:STOP[:STEP]", help="common frames to import")
    p.add_argument("--offset", action="append", default=[], metavar="CAM=FRAMES",
                   help="sync: the camera's frame t + FRAMES is common frame t (default 0)")  # fmt: skip
    p.add_argument("--plate", action="append", default=[], metavar="CAM=FILE",
                   help="the camera's background plate: an image of the room without the performer, or a "
                   "video / image folder of it (median of its frames)")  # fmt: skip
    p.add_argument("--plate-median", action="store_true", default=None,
                   help="cameras without --plate: the median of the imported frames as plate")  # fmt: skip
    p.add_argument("--fields", default=None, help="none (default), top or bottom: interlaced, that field first")
    p.add_argument("--transfer", default=None, help="the footage's encoding: sRGB (default), BT.709 or linear")
    p.add_argument("--fps", type=float, default=None, help="frame rate (image sequences; overrides the videos')")
    p.add_argument("--room", default=None, help="scene-format TOML with the room's lights and surfaces")
    p.add_argument("--landmarks", default=None, help="3D landmarks (.trc/.c3d/.csv): body and initial pose")
    p.add_argument("--landmarks-map", default=None, help="their name map (built-in name or TOML file)")
    p.add_argument("--landmarks-up", default=None, help="their up axis: y or z")
    p.add_argument("--body", default=None, help="tracking body (default: scaled to the landmarks)")
    p.add_argument("--initial-pose", default=None, help="motion CSV with the first frame's pose")
    p.add_argument("--name", default=None, help="dataset name (default: the folder's name)")
    p.add_argument("--config", default=None, help="IMPORT.toml with the same keys (the command line wins)")
    p.add_argument("--no-progress", action="store_true")
    return p


def camera_values(items: list[str], option: str, integer: bool = False) -> dict:
    """``["cam1=a.mp4", ...]`` -> ``{"cam1": "a.mp4", ...}`` (order kept; ``integer``: int values)."""
    from ..io.errors import InputError
    from ..io.validate import parse_integer

    out: dict = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name or not value:
            raise InputError(f"{option}: expected CAM={'FRAMES' if integer else 'FILE'}, got {item!r}")
        if name in out:
            raise InputError(f"{option}: camera {name!r} given twice")
        out[name] = parse_integer(value, f"{option} {name}") if integer else value
    return out


def run(args) -> int:
    from ..data.import_config import merge_settings, read_import_config
    from ..data.import_footage import import_footage

    cli = {key: getattr(args, key) for key in ("calib", "out", "frames", "fields", "transfer", "fps", "room",
                                               "landmarks", "landmarks_map", "landmarks_up", "body",
                                               "initial_pose", "name", "plate_median")}  # fmt: skip
    cli.update(video=camera_values(args.video, "--video"), images=camera_values(args.images, "--images"),
               offset=camera_values(args.offset, "--offset", integer=True),
               plate=camera_values(args.plate, "--plate"))  # fmt: skip
    settings = merge_settings(read_import_config(args.config) if args.config else {}, cli)
    ds = import_footage(settings, progress=not args.no_progress)
    unit = "frames" if settings.fields == "none" else "fields"
    print(f"mitrack import: {len(ds.cameras)} cameras x {ds.n_frames} {unit} at {ds.fps:g} Hz -> {ds.root}")
    bare = [c for c in ds.cameras if c not in ds.plates]
    if bare:
        print(
            f"mitrack import: no background plate for {', '.join(bare)}: there the score takes the scene's "
            "rendered room for the real one (give --plate or --plate-median for a real room; docs/footage.md)"
        )
    return 0
