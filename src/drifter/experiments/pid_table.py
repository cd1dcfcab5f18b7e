"""``drifter pid-table``: the PID dives for r = 1..10 m beside the paper's PID numbers."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.experiments.dives import DiveProtocol, dive_table, with_paper
from drifter.metrics import DEFINITIONS
from drifter.params import DrifterParams
from drifter.report import markdown_table, write_rows_csv

__all__ = ["add_cli", "run"]

COLUMNS = [
    "r_m", "settling_2pct_s", "settling_5pct_s", "paper_settling_s", "settling_ratio",
    "overshoot_pct", "steady_rmse_m", "paper_rmse_m", "rmse_ratio", "steady_p2p_m", "switches",
]


def add_cli(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("pid-table", help="PID dives r = 1..10 m beside the paper's Table 1")
    p.add_argument("--params", type=Path, help="drifter TOML; default: the paper's")
    p.add_argument("--duration", type=float, default=DiveProtocol.duration, help="dive length [s]")
    p.add_argument("--window", type=float, default=DiveProtocol.window, help="steady window [s]")
    p.add_argument("--csv", type=Path, help="also write the rows to this CSV")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = DrifterParams.from_toml(args.params) if args.params else DrifterParams()
    protocol = DiveProtocol(duration=args.duration, window=args.window)
    rows = with_paper(dive_table(["pid"], range(1, 11), params, protocol))
    print(markdown_table(rows, COLUMNS))
    print()
    print(f"dive: {protocol.duration:g} s from rest at the surface, dt = {protocol.dt:g} s, "
          f"{protocol.plant} plant; steady window: last {protocol.window:g} s")
    for key in ("settling_time", "overshoot", "steady_rmse", "switches"):
        print(f"  {key}: {DEFINITIONS[key]}")
    if args.csv:
        write_rows_csv(args.csv, rows)
    return 0
