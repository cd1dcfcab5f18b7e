"""``drifter fault-table``: each fault's detection time and outcome for every supervised controller."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter

COLUMNS = ["fault", "controller", "detected_s", "rule", "action", "surfaced_s", "released", "max_depth_m",
           "end_depth_m", "outcome"]


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.controllers import controller_names
    from drifter.safety.faults import fault_names

    p = add_command(subparsers, "fault-table", "every fault against every supervised controller: "
                    "detection time and outcome", params=False)
    p.add_argument("--params", type=Path, default=None,
                   help="drifter TOML with a [drifter] table (default: the paper's drifter with a 5 N "
                        "drop weight)")
    p.add_argument("--controllers", nargs="+", default=controller_names(), help="controllers to run")
    p.add_argument("--faults", nargs="+", default=fault_names(), choices=fault_names(), metavar="FAULT",
                   help="faults to inject (the no-fault run is always there)")
    p.add_argument("--workers", type=int, default=None, help="processes (none given: every core)")
    p.add_argument("--out", type=Path, default=None,
                   help="write the table as CSV and JSON here (none given: printed only)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments import fault_table as ft
    from drifter.io import write_json, write_rows_csv
    from drifter.report import introduction, markdown_table

    base = ft.Scenario("pid", None)
    if args.params is not None:
        base = ft.Scenario("pid", None, params=load_params(args))
    t0 = time.perf_counter()
    bars = BarReporter()
    try:
        rows = ft.fault_table(args.controllers, [None, *args.faults], base, args.workers, bars)
    finally:
        bars.close()
    print(introduction(ft.__doc__) + "\n")
    print(markdown_table(ft.matrix(rows)) + "\n")
    print(markdown_table(rows, COLUMNS) + "\n")
    unsafe = [r for r in rows if r["outcome"] != "surfaced"]
    wall = time.perf_counter() - t0
    print(f"{len(rows) - len(unsafe)} of {len(rows)} runs surfaced; wall time {wall:.0f} s")
    if args.out:
        write_json(args.out / "fault_table.json", rows)
        write_rows_csv(args.out / "fault_table.csv", rows, COLUMNS)
    return 0 if not unsafe else 1
