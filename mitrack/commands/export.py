"""``mitrack export``: a run's joint centres as a TRC, C3D or CSV landmark file."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("export", help="write a run's joint centres as a landmark file")
    p.add_argument("run", help="run folder (or its track.csv)")
    p.add_argument("--format", choices=("trc", "c3d", "csv"), default=None,
                   help="file format (default: the suffix of --out)")  # fmt: skip
    p.add_argument("--out", required=True, help="the file to write")
    p.add_argument("--names", choices=("mitrack", "pose2sim"), default="mitrack",
                   help="point names: mitrack's, or Pose2Sim's HALPE_26 where one exists")  # fmt: skip
    p.add_argument("--up", choices=("y", "z"), default=None,
                   help="up axis of the file (default: y for TRC, as Pose2Sim; z for C3D)")  # fmt: skip
    return p


def run(args) -> int:
    from ..report.export import export_run

    landmarks = export_run(args.run, args.out, fmt=args.format, names=args.names, up=args.up)
    print(f"mitrack export: {len(landmarks.frames)} fields, {len(landmarks.names)} joint centres -> {args.out}")
    return 0
