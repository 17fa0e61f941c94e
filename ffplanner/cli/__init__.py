"""The ``ffplanner`` command line: a thin layer over the Python API.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``; the modules are imported only when present.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys

from ffplanner.errors import FFPlannerError

#: subcommand modules, in the order ``--help`` lists them
COMMANDS = ("plan", "view", "plot", "replay", "export", "sweep", "inspect")


def _parser() -> argparse.ArgumentParser:
    from ffplanner import __version__

    parser = argparse.ArgumentParser(
        prog="ffplanner",
        description="Feed-forward control of underactuated multibody systems (Bastos, "
        "Seifried & Brüls 2013): plan, view, plot, replay, export, sweep, inspect.",
    )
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
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    previous = _terminate_like_interrupt()
    try:
        return int(args.func(args) or 0)
    except FFPlannerError as exc:
        print(f"ffplanner {args.command}: error: {_paragraph(str(exc))}", file=sys.stderr)
        return 2
    except Terminated:
        print(
            f"ffplanner {args.command}: terminated (SIGTERM); nothing half-written was left", file=sys.stderr
        )
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print(f"ffplanner {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print(
            f"ffplanner {args.command}: error: out of memory (the input asks for more than this machine has)",
            file=sys.stderr,
        )
        return 2
    except Exception as exc:  # a bug: still one paragraph and exit 2, traceback with -v
        if args.verbose:
            logging.getLogger(__name__).exception("internal error")
        print(
            f"ffplanner {args.command}: internal error: "
            f"{_paragraph(f'{type(exc).__name__}: {exc}')} (this is a bug in ffplanner; "
            "run with -v for the traceback)",
            file=sys.stderr,
        )
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so every ``with`` block cleans up its temporary files."""


def _terminate_like_interrupt():
    """Make SIGTERM raise :class:`Terminated` in the main thread; returns the old handler
    (``None`` when not in the main thread, where handlers cannot be set)."""

    def handler(signum, frame):
        raise Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        return None


#: longest error paragraph printed; longer ones (a huge echoed value) are cut in the middle
MAX_MESSAGE = 2000


def _paragraph(text: str) -> str:
    """One paragraph of at most :data:`MAX_MESSAGE` characters."""
    text = " ".join(text.split())
    if len(text) <= MAX_MESSAGE:
        return text
    cut = len(text) - MAX_MESSAGE
    half = MAX_MESSAGE // 2
    return f"{text[:half]} [... {cut} characters cut ...] {text[-half:]}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
