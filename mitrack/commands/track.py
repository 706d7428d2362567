"""``mitrack track``: track a dataset field by field (checkpointed, resumable)."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("track", help="track a dataset (see docs/tracking.md)")
    p.add_argument("dataset", help="dataset folder (with dataset.toml)")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--config", default=None,
                   help="TOML with [track] tables over the defaults (every key: mitrack/configs/track.toml) "
                        "and/or [[stage]] tables overriding the dataset's plan")  # fmt: skip
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--optimizer", choices=("gradient", "stepping"), default=None)
    p.add_argument("--no-progress", action="store_true")
    return p


def run(args) -> int:
    from dataclasses import replace

    from ..data.dataset import Dataset
    from ..data.stages import StagePlan
    from ..io.toml import Table, load_toml
    from ..render import backend
    from ..track.run import TrackConfig, track

    backend.init(args.variant)
    ds = Dataset.load(args.dataset)
    cfg, plan = TrackConfig(), None
    if args.config:
        cfg = TrackConfig.from_file(args.config)
        top = Table(load_toml(args.config), args.config)
        if top.has("stage"):
            plan = StagePlan.from_tables(top.subs("stage"), ds.load_body(), top)
    if args.optimizer:
        cfg = replace(cfg, optimizer=args.optimizer)
    results = track(ds, args.out, cfg, plan=plan, resume=args.resume, progress=not args.no_progress)
    print(f"mitrack track: {len(results)} fields -> {args.out}/track.csv")
    return 0
