"""``drifter reproduce``: the paper's validation (Table 1, the figures, the verdicts) into one folder."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter

DESCRIPTION = """\
The paper's validation (Sec. IV): the dives of Table 1, Figs. 4-17, the physical
limit, and a verdict per claim with its rule, into one report folder.

The folder is written aside and renamed into place when complete; an interrupted
run leaves an earlier report as it was. See docs/reproduce.md."""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "reproduce", "the paper's validation: Table 1, figures, verdicts",
                    description=DESCRIPTION)
    p.add_argument("--out", type=Path, default=Path("report"),
                   help="report folder (an existing report folder is replaced when the new one is complete)")
    p.add_argument("--quick", action="store_true",
                   help="the dives at 3 m and 10 m only (the report lists what it leaves out)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the dives and limits; none given: all cores")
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
