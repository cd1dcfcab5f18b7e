"""``drifter simulate``: one closed-loop run, its metrics, series and plot."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.controllers import controller_names, make_controller
from drifter.metrics import DEFINITIONS, summarize
from drifter.params import DrifterParams
from drifter.report import format_value, save_result_plot, write_json
from drifter.simulate import simulate

__all__ = ["add_cli", "run"]


def add_cli(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("simulate", help="one closed-loop dive: series, metrics, plot")
    p.add_argument("--controller", default="pid", help=f"one of: {', '.join(controller_names())}")
    p.add_argument("--setpoint", type=float, required=True, help="depth setpoint [m]")
    p.add_argument("--duration", type=float, default=800.0, help="simulated time [s]")
    p.add_argument("--dt", type=float, default=1.0, help="sample time [s]")
    p.add_argument("--plant", default="exact", help="plant variant: exact, sgn, sigmoid")
    p.add_argument("--params", type=Path, help="drifter TOML ([drifter] table); default: the paper's")
    p.add_argument("--window", type=float, default=200.0, help="steady-state window [s]")
    p.add_argument("--out", type=Path, default=Path("out/simulate"), help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = DrifterParams.from_toml(args.params) if args.params else DrifterParams()
    controller = make_controller(args.controller, params, dt=args.dt)
    result = simulate(
        controller, args.setpoint, args.duration, params=params, dt=args.dt, plant=args.plant,
        progress=True,
    )
    metrics = summarize(result, args.setpoint, window=args.window)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"{args.controller}_r{args.setpoint:g}"
    result.save(stem)
    write_json(stem.with_suffix(".metrics.json"), {"metrics": metrics, "definitions": DEFINITIONS})
    save_result_plot(result, stem.with_suffix(".png"), f"{args.controller}, r = {args.setpoint:g} m")
    for name, value in metrics.items():
        print(f"{name:18s} {format_value(value)}")
    print(f"wrote {stem}.csv, .toml, .metrics.json, .png")
    return 0

