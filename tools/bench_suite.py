#!/usr/bin/env python3
"""Run the movement suite (mitrack.report.suite) and write its figures as JSON.

Every case of the case list (default: the shipped ``configs/suite.toml``; ``--quick`` its
quick part) is synthesised with the smooth truth body, tracked with every moving variable
and the default settings, and measured: per-variable range, RMS and max error, joint-centre
RMS and max, lost and flagged fields, seconds and renders per field, and issue 24's targets
as booleans (``docs/suite.md``). The JSON is rewritten after every case; a rerun with the
same ``--work`` reuses the datasets, resumes a killed run and only measures finished cases
again (their figures follow the current measures).

    python tools/bench_suite.py --out suite.json [--quick] [--movements half-twist,piked]
        [--only CASE,...] [--seeds 0] [--work DIR] [--cases FILE] [--config TRACK.toml]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="suite.json")
    ap.add_argument("--quick", action="store_true", help="the [[quick]] cases (day-to-day checks)")
    ap.add_argument("--movements", default=None, help="comma-separated movements to keep (preset names)")
    ap.add_argument("--only", default=None, help="comma-separated case names to keep")
    ap.add_argument("--seeds", default="0", help="comma-separated render seeds (one run per case and seed)")
    ap.add_argument("--work", default="suite-work", help="folder of datasets and runs (reused by reruns)")
    ap.add_argument("--cases", default=None, help="a case list TOML (default: the shipped one)")
    ap.add_argument("--config", default=None, help="a TOML with [track] tables over the defaults")
    ap.add_argument("--progress", action="store_true", help="progress bars")
    args = ap.parse_args(argv)
    from mitrack.io.toml import InputError
    from mitrack.render import backend

    try:
        backend.init()
    except backend.BackendError as exc:
        print(f"bench_suite: error: {exc}", file=sys.stderr)
        return 2
    from mitrack.report.suite import load_cases, run_suite
    from mitrack.track.run import TrackConfig

    try:
        cases = load_cases(args.cases, "quick" if args.quick else "full")
        if args.movements:
            keep = args.movements.split(",")
            unknown = sorted(set(keep) - {c.movement for c in cases} - {Path(c.movement).stem for c in cases})
            if unknown:
                raise InputError(f"--movements: no case of {', '.join(unknown)} in the list")
            cases = [c for c in cases if c.movement in keep or Path(c.movement).stem in keep]
        if args.only:
            names = args.only.split(",")
            unknown = sorted(set(names) - {c.name for c in cases})
            if unknown:
                raise InputError(f"--only: no case {', '.join(unknown)} in the list")
            cases = [c for c in cases if c.name in names]
        if not cases:
            raise InputError("no case left to run (--movements / --only)")
        config = TrackConfig.from_file(args.config) if args.config else None
        seeds = [int(x) for x in args.seeds.split(",")]
        doc = run_suite(cases, args.out, args.work, seeds, config, progress=args.progress,
                        echo=lambda line: print(line, flush=True), backend=backend.describe())  # fmt: skip
    except InputError as exc:
        print(f"bench_suite: error: {exc}", file=sys.stderr)
        return 2
    s = doc["summary"]
    print(f"{s['cases']} cases, {s['fields']} fields, {s['lost_fields']} lost; all targets met: {s['all_pass']}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
