"""``drifter reproduce``: the paper's validation (Table 1, the figures, the verdicts) into one folder."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "reproduce", "the paper's validation: Table 1, figures, verdicts")
    p.add_argument("--out", type=Path, default=Path("report"), help="report folder")
    p.add_argument("--quick", action="store_true", help="3 m and 10 m only")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the dives (default: all cores)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments.reproduce import ReproduceConfig, reproduce

    config = ReproduceConfig.quick() if args.quick else ReproduceConfig()
    if args.workers:
        config = dataclasses.replace(config, workers=args.workers)
    reporter = BarReporter()
    try:
        report = reproduce(args.out, config, load_params(args), progress=reporter)
    finally:
        reporter.close()
    print(f"report: {report}")
    return 0
