"""``drifter tune``: the paper's MCCMPC tuning (Sec. IV-B), the MPC sweep, the DOBC check."""

from __future__ import annotations

import argparse

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter

CHOICES = ("mccmpc", "mpc", "mpc-conservative", "dobc")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "tune", "Sec. IV-B MCCMPC tuning, the MPC sweep, the DOBC check")
    p.add_argument("which", choices=(*CHOICES, "all"), help="what to tune")
    p.add_argument("--paper", action="store_true",
                   help="the paper's procedure: dives only, Np in 20..30 (what reproduce runs)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments import tuning
    from drifter.report import markdown_table

    params = load_params(args)
    reporter = BarReporter()
    for name in CHOICES if args.which == "all" else (args.which,):
        print(f"## drifter tune {name}\n")
        try:
            if name == "mccmpc":
                best, rows, _ = tuning.tune_mccmpc(params, paper=args.paper, progress=reporter)
            elif name == "dobc":
                rows, best = tuning.tune_dobc(params, progress=reporter), None
            else:
                best, rows = tuning.tune_mpc(name, params, paper=args.paper, progress=reporter)
        finally:
            reporter.close()
        print(markdown_table(rows))
        print("\n" + tuning.describe(name, args.paper, rows))
        if best is not None:
            print(f"picked: {best}\n")
    return 0
