"""``drifter figures-model``: paper Fig. 4 (sigmoid vs sgn) and Fig. 5 (sgn vs sigmoid plant)."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "figures-model",
                    "paper Fig. 4 (sigmoid vs sgn) and Fig. 5 (sgn vs sigmoid plant)")
    p.add_argument("--out", type=Path, default=Path("out/figures-model"), help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments.model_figures import make_model_figures

    reporter = BarReporter()
    try:
        files = make_model_figures(args.out, load_params(args), progress=reporter)
    finally:
        reporter.close()
    for path in files:
        print(f"wrote {path}")
    return 0
