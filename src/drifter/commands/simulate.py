"""``drifter simulate``: one closed-loop run, its metrics, series and plot."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from drifter.commands.common import add_command, load_params, options_file, output_in, parse_options
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.controllers import controller_names
    from drifter.plant import plant_names

    p = add_command(subparsers, "simulate", "one closed-loop run: series, metrics, plot")
    p.add_argument("--controller", default="pid", help=f"one of: {', '.join(controller_names())}")
    p.add_argument("--setpoint", type=float, required=True, help="depth setpoint [m]")
    p.add_argument("--duration", type=float, default=800.0, help="simulated time [s]")
    p.add_argument("--dt", type=float, default=1.0, help="sample time [s]")
    p.add_argument("--plant", default="exact", choices=plant_names(), help="plant variant")
    p.add_argument("--window", type=float, default=200.0, help="steady-state window [s]")
    p.add_argument("--options", type=Path, default=None, metavar="FILE",
                   help="TOML of controller options, a table per controller ([mccmpc] R = 0.5; what "
                        "drifter tune --optuna writes); the --controller's table is used (none given: "
                        "the defaults)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, e.g. R=0.5 (repeatable; over --options)")
    p.add_argument("--out", type=Path, default=Path("out/simulate"), help="output folder")
    p.set_defaults(func=run)


def _shown(name: str, value: object, duration: float) -> str:
    """A metric as printed: a time never reached says so in words, as drifter table does
    (the JSON keeps null)."""
    if value == math.inf and name.startswith(("settling", "rise")):
        return f"not {'settled' if name.startswith('settling') else 'reached'} within {duration:g} s"
    from drifter.report import format_value

    return format_value(value)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments.single import single_run, write_single_run
    from drifter.metrics import DEFINITIONS

    options = {**options_file(args.options, args.controller),
               **parse_options([f"{args.controller}.{item}" for item in args.set]).get(args.controller, {})}
    reporter = BarReporter()
    try:
        result, metrics = single_run(args.controller, args.setpoint, args.duration, load_params(args),
                                     dt=args.dt, plant=args.plant, window=args.window,
                                     options=options, progress=reporter)
    finally:
        reporter.close()
    files = write_single_run(result, metrics, output_in(args.out, f"{args.controller}_r{args.setpoint:g}"))
    for name, value in metrics.items():
        print(f"{name:18s} {_shown(name, value, args.duration)}")
    for key in ("settling_time", "overshoot", "steady_rmse"):
        print(f"  {key}: {DEFINITIONS[key]}")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
