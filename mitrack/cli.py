"""The ``mitrack`` command line: one entry point, subcommands, ``main(argv=None)``.

Each subcommand lives in ``mitrack/commands/<name>.py`` and provides ``add_parser(sub)``
and ``run(args) -> int``. Input errors (:class:`mitrack.io.toml.InputError`), and files
that cannot be read or written (an ``OSError`` naming its file), are printed as one line
and give exit code 2. A command module that cannot be found is an incomplete
installation (:class:`InstallError`): one line naming the module, exit code 1, before any
command runs, so that ``mitrack --help`` never lists fewer commands without a word.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Subcommand modules, in the order ``mitrack --help`` lists them.
COMMANDS = ("demo", "synth", "track", "evaluate", "report", "render", "calibrate", "reconstruct", "export", "ik",
            "body", "colours", "import")  # fmt: skip
#: Command -> module name in mitrack.commands, where the two differ (``import`` is a keyword).
MODULES = {"import": "import_"}


class InstallError(RuntimeError):
    """A module of mitrack itself is missing: the installation is incomplete."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mitrack",
        description="Physically lit analysis-by-synthesis tracking of human movement.",
    )
    parser.add_argument("--variant", default=None, help="Mitsuba variant (llvm_ad_rgb default, cuda_ad_rgb)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        module_name = f"mitrack.commands.{MODULES.get(name, name)}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name and (exc.name == "mitrack" or exc.name.startswith("mitrack.")):
                needed = "" if exc.name == module_name else f" (needed by {module_name})"
                raise InstallError(
                    f"command {name!r}: module {exc.name} not found{needed}; "
                    "the installation is incomplete: reinstall mitrack"
                ) from exc
            raise
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .io.toml import InputError
    from .render.backend import BackendError

    try:
        parser = build_parser()
    except InstallError as exc:
        print(f"mitrack: error: {exc}", file=sys.stderr)
        return 1
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"mitrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.filename is None:
            raise
        # a file that cannot be read or written (permissions, a file where a folder must be)
        print(f"mitrack {args.command}: error: {exc.filename}: cannot read or write it "
              f"({exc.strerror or exc})", file=sys.stderr)  # fmt: skip
        return 2
    except BackendError as exc:
        print(f"mitrack {args.command}: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"mitrack {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
