"""``mitrack evaluate``: the paper's Table 1 (range, max and RMS error) of a run."""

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
    return p


def run(args) -> int:
    import json

    from ..io.files import atomic_write_text
    from ..report.evaluate import evaluate, table

    result = evaluate(args.run, args.truth, common_frames=args.common_frames)
    if "frames_in" in result:
        n = result["frames_in"]
        print(f"mitrack evaluate: compared {result['frames']} frames in common "
              f"(track {n['track']}, truth {n['truth']})")  # fmt: skip
    print(table(result))
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2))
    return 0
