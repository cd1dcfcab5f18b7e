"""``drifter table``: every controller's dives r = 1..10 m beside the paper's Table 1."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from drifter.commands.common import add_command, load_params, parse_options
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.experiments.controller_table import CONTROLLERS
    from drifter.experiments.dives import DiveProtocol

    p = add_command(subparsers, "table", "every controller's dives from the surface, beside Table 1")
    p.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), help="controller names")
    p.add_argument("--setpoints", nargs="+", type=float, default=[float(r) for r in range(1, 11)],
                   help="dive depths [m]")
    p.add_argument("--duration", type=float, default=DiveProtocol.duration, help="dive length [s]")
    p.add_argument("--window", type=float, default=DiveProtocol.window, help="steady window [s]")
    p.add_argument("--paper", action="store_true",
                   help="the paper's controllers with the settings its own tuning procedure picks "
                   "(as drifter reproduce runs them) instead of the library defaults")
    p.add_argument("--csv", type=Path, default=None,
                   help="also write the rows to this CSV (none given: printed only)")
    p.add_argument("--set", action="append", default=[], metavar="NAME.KEY=VALUE",
                   help="controller option, e.g. mccmpc.literal=true or mccmpc.R=0.5 (repeatable)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments.controller_table import COLUMNS, run_table, settings_table
    from drifter.io import write_rows_csv
    from drifter.metrics import DEFINITIONS
    from drifter.report import markdown_table

    options = parse_options(args.set)
    params = load_params(args)
    for r in args.setpoints:  # before any dive: each starts at rest at the surface
        if not 0.0 < r <= params.max_depth:
            raise ValueError(f"--setpoints: {r:g} m is not a dive depth in (0, max_depth = "
                             f"{params.max_depth:g}] m")
    reporter = BarReporter()
    try:
        rows, settings = run_table(args.controllers, args.setpoints, args.duration, params,
                                   args.window, options, paper=args.paper, progress=reporter)
    finally:
        reporter.close()
    # A dive that never settled says so in words (the CSV keeps inf, a number for tools).
    shown = [{k: (f"not settled within {args.duration:g} s" if k.startswith("settling") and v == math.inf
                  else v) for k, v in row.items()} for row in rows]
    print(markdown_table(shown, COLUMNS))
    print()
    print(f"dives: {args.duration:g} s from rest at the surface, dt = 1 s, exact plant; "
          f"steady window: the last {args.window:g} s")
    print("settings used (" + ("the paper's tuning procedure" if args.paper else "library defaults")
          + (", with --set" if options else "") + "):")
    print(settings_table(settings))
    for key in ("settling_time", "overshoot", "steady_rmse", "switches", "starts_per_h", "energy"):
        print(f"  {key}: {DEFINITIONS[key]}")
    if args.csv:
        write_rows_csv(args.csv, rows)
    return 0
