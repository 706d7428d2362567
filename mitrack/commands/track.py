"""``mitrack track``: track a dataset field by field (checkpointed, resumable)."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("track", help="track a dataset (see docs/tracking.md)")
    p.add_argument("dataset", help="dataset folder (with dataset.toml)")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--config", default=None,
                   help="TOML with [track] tables over the defaults (every key: mitrack/configs/track.toml) "
                        "and/or [[stage]] tables overriding the dataset's plan")  # fmt: skip
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out (refused if any input changed; "
        "with nothing to resume a new run starts, saying so)",
    )
    p.add_argument("--optimizer", choices=("gradient", "stepping"), default=None)
    p.add_argument("--no-progress", action="store_true")
    return p


def run(args) -> int:
    import sys
    from dataclasses import replace
    from pathlib import Path

    from ..data.dataset import Dataset
    from ..data.stages import StagePlan
    from ..io.toml import Table, load_toml
    from ..render import backend
    from ..track.run import STATE_FILE, TrackConfig, track

    backend.init(args.variant)
    ds = Dataset.load(args.dataset)
    cfg, plan = TrackConfig(), None
    if args.config:
        cfg = TrackConfig.from_file(args.config)
        cfg.check_body(ds.load_body(), f"{args.config}: track")
        top = Table(load_toml(args.config), args.config)
        if top.has("stage"):
            plan = StagePlan.from_tables(top.subs("stage"), ds.load_body(), top)
    if args.optimizer:
        cfg = replace(cfg, optimizer=args.optimizer)
    if args.resume and not (Path(args.out) / STATE_FILE).exists():
        print(f"mitrack track: nothing to resume in {args.out}: starting a new run", file=sys.stderr)
    results = track(ds, args.out, cfg, plan=plan, resume=args.resume, progress=not args.no_progress)
    print(f"mitrack track: {len(results)} fields -> {args.out}/track.csv")
    return 0
