"""The ``ffplanner`` command line: a thin layer over the Python API.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``; the modules are imported only when present.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from ..errors import FFPlannerError

#: subcommand modules, in the order ``--help`` lists them
COMMANDS = ("plan", "view", "plot", "replay", "sweep", "bench")


def _parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="ffplanner",
        description="Feed-forward control of underactuated multibody systems (Bastos, "
                    "Seifried & Brüls 2013): plan, view, plot, replay, sweep, bench.")
    parser.add_argument("--version", action="version", version=f"ffplanner {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith(__name__):
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (0 only on success)."""
    parser = _parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except FFPlannerError as exc:
        print(f"ffplanner {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ffplanner {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
