"""``mitrack evaluate``: the paper's Table 1 (range, max and RMS error) of a run; with ``--joints``
also the joint-centre errors (:mod:`mitrack.report.evaluate_joints`)."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("evaluate", help="compare a run with known truth")
    p.add_argument("run", help="run folder (or its track.csv)")
    p.add_argument("--truth", required=True, help="truth.csv of the dataset")
    p.add_argument("--json", default=None, help="also write the table as JSON")
    p.add_argument(
        "--common-frames",
        action="store_true",
        help="compare on the frames both files hold (default: they must hold the same frames)",
    )
    p.add_argument("--joints", action="store_true",
                   help="also the RMS and max distance of every joint centre (mm), tracked against truth")  # fmt: skip
    p.add_argument("--landmarks", default=None,
                   help="with --joints: the truth joint centres from this landmark file (.trc, .c3d, .csv) "
                   "instead of the truth body at the truth.csv poses")  # fmt: skip
    p.add_argument("--map", default=None,
                   help="the landmark file's name map: a built-in name (HALPE_26 ...) or a TOML file "
                   "(default: none if it names body points, else the first built-in that fits)")  # fmt: skip
    p.add_argument("--up", choices=("y", "z"), default=None,
                   help="the landmark file's up axis (TRC default y, C3D default z)")  # fmt: skip
    return p


def run(args) -> int:
    import json

    from ..io.files import atomic_write_text
    from ..io.toml import InputError
    from ..report.evaluate import evaluate, table

    if not args.joints and (args.landmarks or args.map or args.up):
        raise InputError("--landmarks, --map and --up need --joints")
    if args.landmarks is None and (args.map or args.up):
        raise InputError("--map and --up describe a landmark file: give it with --landmarks")
    result = evaluate(args.run, args.truth, common_frames=args.common_frames)
    if args.joints:
        from ..report.evaluate_joints import joint_errors, joint_table

        joints = joint_errors(args.run, args.truth, args.landmarks, args.map, args.up, args.common_frames)
        result["joints"] = joints["joints"]
        result["joints_overall"] = {k: joints[k] for k in ("overall", "frames", "truth")}
    if "frames_in" in result:
        n = result["frames_in"]
        print(f"mitrack evaluate: compared {result['frames']} frames in common "
              f"(track {n['track']}, truth {n['truth']})")  # fmt: skip
    print(table(result))
    if args.joints:
        print()
        print(joint_table(joints))
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2))
    return 0
