"""The ``mitrack`` command line: one entry point, subcommands, ``main(argv=None)``.

Each subcommand lives in ``mitrack/commands/<name>.py`` and provides ``add_parser(sub)``
and ``run(args) -> int``. Input errors (:class:`mitrack.io.toml.InputError`) are printed as
one line and give exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Subcommand modules, in the order ``mitrack --help`` lists them.
COMMANDS = ("demo", "synth", "track", "evaluate", "render", "calibrate", "reconstruct")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mitrack",
        description="Physically lit analysis-by-synthesis tracking of human movement.",
    )
    parser.add_argument(
        "--variant", default=None, help="Mitsuba variant (llvm_ad_rgb default, cuda_ad_rgb)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"mitrack.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"mitrack.commands.{name}":
                continue  # a command not written yet
            raise
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .io.toml import InputError
    from .render.backend import BackendError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"mitrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BackendError as exc:
        print(f"mitrack {args.command}: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"mitrack {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
