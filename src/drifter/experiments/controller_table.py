"""``drifter table``: every controller's dives for r = 1..10 m (settling 2 %/5 %, overshoot,
steady RMSE, switches), with the paper's Table 1 numbers beside ours where it has them.

Runs on the exact plant from rest at the surface (:class:`drifter.experiments.dives.DiveProtocol`),
the metrics of :mod:`drifter.metrics` with their definitions printed under the table.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from drifter.experiments.dives import DiveProtocol, dive_table, with_paper
from drifter.metrics import DEFINITIONS
from drifter.params import DrifterParams
from drifter.report import markdown_table, write_rows_csv

__all__ = ["COLUMNS", "CONTROLLERS", "add_cli", "parse_options", "run", "run_table"]

CONTROLLERS = ("mccmpc", "mpc", "mpc-conservative", "dobc", "pid", "rate-mpc")
COLUMNS = [
    "controller", "r_m", "settling_2pct_s", "settling_5pct_s", "paper_settling_s", "overshoot_pct",
    "steady_rmse_m", "paper_rmse_m", "steady_p2p_m", "switches",
]


def run_table(
    controllers: Sequence[str] = CONTROLLERS,
    setpoints: Sequence[float] = tuple(range(1, 11)),
    duration: float = DiveProtocol.duration,
    params: DrifterParams | None = None,
    window: float = DiveProtocol.window,
    options: dict[str, dict[str, Any]] | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """One metrics row per (controller, setpoint) dive, with the paper's values where it has them.

    Parameters
    ----------
    controllers : sequence of str
        Registered controller names.
    setpoints : sequence of float
        Dive depths [m].
    duration : float
        Dive length [s] from rest at the surface.
    params : DrifterParams, optional
        Plant and controller model (paper values by default).
    window : float
        Steady window [s] at the end of each dive for RMSE and peak-to-peak.
    options : dict, optional
        ``make_controller`` options per controller name.

    Returns
    -------
    list of dict
        Keys of :func:`drifter.metrics.summarize` plus ``controller``, ``r_m`` and, for the
        paper's controllers, ``paper_settling_s``, ``paper_rmse_m`` and their ratios.
    """
    protocol = DiveProtocol(duration=duration, window=window)
    rows = dive_table(list(controllers), list(setpoints), params or DrifterParams(), protocol,
                      options=options, progress=progress)
    return with_paper(rows)


def add_cli(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("table", help="every controller, dives r = 1..10 m, beside Table 1")
    p.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), help="controller names")
    p.add_argument("--setpoints", nargs="+", type=float, default=list(range(1, 11)), help="depths [m]")
    p.add_argument("--duration", type=float, default=DiveProtocol.duration, help="dive length [s]")
    p.add_argument("--window", type=float, default=DiveProtocol.window, help="steady window [s]")
    p.add_argument("--params", type=Path, help="drifter TOML; default: the paper's")
    p.add_argument("--csv", type=Path, help="also write the rows to this CSV")
    p.add_argument("--set", action="append", default=[], metavar="NAME.KEY=VALUE",
                   help="controller option, e.g. mccmpc.literal=true or mccmpc.R=0.5 (repeatable)")
    p.set_defaults(func=run)


def parse_options(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["mccmpc.R=0.5", "mccmpc.literal=true"]`` -> ``{"mccmpc": {"R": 0.5, "literal": True}}``."""
    options: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        name, dot, option = key.rpartition(".")
        if not (sep and dot and name and option):
            raise ValueError(f"--set expects NAME.KEY=VALUE, got {item!r}")
        low = text.strip().lower()
        if low in ("true", "false"):
            value: Any = low == "true"
        else:
            try:
                value = int(text)
            except ValueError:
                try:
                    value = float(text)
                except ValueError:
                    raise ValueError(f"--set {item!r}: value must be a number or true/false") from None
        options.setdefault(name, {})[option] = value
    return options


def run(args: argparse.Namespace) -> int:
    params = DrifterParams.from_toml(args.params) if args.params else DrifterParams()
    options = parse_options(args.set)
    rows = run_table(args.controllers, args.setpoints, args.duration, params, args.window, options)
    rows.sort(key=lambda row: (row["r_m"], list(args.controllers).index(row["controller"])))
    print(markdown_table(rows, COLUMNS))
    print()
    print(f"dive: {args.duration:g} s from rest at the surface, dt = 1 s, exact plant; "
          f"steady window: last {args.window:g} s" + (f"; options {options}" if options else ""))
    for key in ("settling_time", "overshoot", "steady_rmse", "switches"):
        print(f"  {key}: {DEFINITIONS[key]}")
    if args.csv:
        write_rows_csv(args.csv, rows)
    return 0
