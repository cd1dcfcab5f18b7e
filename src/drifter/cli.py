"""The ``drifter`` command line: builds the parser from :mod:`drifter.commands` and dispatches.

Exit status: 0 done, 1 a clear error (bad input, a file problem), 2 bad usage, 130
interrupted (Ctrl-C or SIGTERM: worker processes are ended, no traceback, no partial
result left in place of a finished one).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence

from drifter._version import __version__
from drifter.commands import COMMANDS
from drifter.commands.common import HelpFormatter

__all__ = ["EXIT_INTERRUPTED", "build_parser", "main"]

EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drifter", description="Depth control of buoyancy-driven ocean drifters.",
        formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"drifter {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"drifter.commands.{name}").register(subparsers)
    return parser


def _terminate(signum: int, frame: object) -> None:
    # SIGTERM takes the same way out as Ctrl-C: the work's cleanup (ending worker
    # processes, removing temporary output) runs, then the process exits.
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"drifter {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, OSError) as exc:
        print(f"drifter {args.command}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
