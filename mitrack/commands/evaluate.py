"""``mitrack evaluate``: the paper's Table 1 (range, max and RMS error) of a run."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("evaluate", help="compare a run with known truth")
    p.add_argument("run", help="run folder (or its track.csv)")
    p.add_argument("--truth", required=True, help="truth.csv of the dataset")
    p.add_argument("--json", default=None, help="also write the table as JSON")
    return p


def run(args) -> int:
    import json

    from ..report.evaluate import evaluate, table
    from ..io.files import atomic_write_text

    result = evaluate(args.run, args.truth)
    print(table(result))
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2))
    return 0
