"""The ``drifter`` command line: thin commands over the library, no logic of its own.

Each command lives in the module that owns its work and exposes
``add_cli(subparsers)``, which adds a subparser whose ``func(args) -> int`` runs it.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from drifter import __version__

# Modules that contribute subcommands, in the order ``drifter --help`` lists them.
COMMAND_MODULES = [
    "drifter.experiments.reproduce",
    "drifter.experiments.single",
    "drifter.experiments.protocol",
    "drifter.identify",
    "drifter.experiments.tuning",
    "drifter.experiments.controller_table",
    "drifter.experiments.model_figures",
    "drifter.limits",
    "drifter.experiments.rate_study",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drifter", description="Depth control of buoyancy-driven ocean drifters."
    )
    parser.add_argument("--version", action="version", version=f"drifter {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_cli(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"drifter {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
