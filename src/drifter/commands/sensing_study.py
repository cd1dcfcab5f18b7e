"""``drifter sensing-study``: control on what a drifter measures, printed beside its goals."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drifter.commands.common import add_command, count, endurance_note, write_tables
from drifter.commands.reporter import BarReporter

CORNER_COLUMNS = ["controller", "k_factor", "k_uF_factor", "k_p_factor", "k_pq_factor", "overshoot_pct",
                  "min_depth_m", "settling_5pct_s", "rmse_mm", "starts_per_h"]
GOAL_COLUMNS = ["controller", "actuator", "r_m", "offset", "seed", "settling_5pct_s", "T_5pct_s",
                "overshoot_pct", "rmse_mm", "p95_mm", "starts_per_h", "energy_j_per_h", "endurance_h"]
TABLE_COLUMNS = ["controller", "estimator", "r_m", "rmse_mm", "p95_mm", "starts_per_h", "energy_j_per_h",
                 "endurance_h", "overshoot_pct", "min_depth_m"]
DRIFTER_COLUMNS = ["drifter", "r_m", "settling_5pct_s", "overshoot_pct", "rmse_mm", "p95_mm", "starts_per_h",
                   "energy_j_per_h", "endurance_h"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "sensing-study",
                    "control on readings: the pilot (EKFs, few starts), real actuators, vs the goals",
                    params=False)
    p.add_argument("--quick", action="store_true", help="the goal runs and the summary only")
    p.add_argument("--seeds", type=count, default=1, metavar="N",
                   help="the goal and budget runs on N noise draws of the sensors (seeds 0..N-1); "
                        "the goals judge the worst run (default 1)")
    p.add_argument("--out", type=Path, default=None,
                   help="write every table as JSON and CSV here (none given: printed only)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments import sensing
    from drifter.report import introduction, markdown_table

    t0 = time.perf_counter()
    bars = BarReporter()
    try:
        tables = {"goals": sensing.goal_runs(seeds=range(args.seeds), progress=bars),
                  "budgets": sensing.budget_runs(seeds=range(args.seeds), progress=bars)}
        if not args.quick:
            tables["controllers"] = sensing.controller_table(progress=bars)
            tables["ascents"] = sensing.ascents(progress=bars)
            tables["corner_ascents"] = sensing.corner_ascents(progress=bars)
            tables["model_error"] = sensing.model_error_runs(progress=bars)
            tables["other_drifters"] = sensing.other_drifters(progress=bars)
            tables["hold_tradeoff"] = sensing.hold_tradeoff(progress=bars)
            tables["timing"] = sensing.timing()
    finally:
        bars.close()
    print(introduction(sensing.__doc__) + "\n")
    print("## goals\n\n" + markdown_table(sensing.summary(tables["goals"], tables["budgets"])) + "\n")
    print("## goal runs\n\n" + markdown_table(tables["goals"], GOAL_COLUMNS) + "\n")
    for name, rows in tables.items():
        if name != "goals":
            columns = {"controllers": TABLE_COLUMNS, "ascents": TABLE_COLUMNS,
                       "corner_ascents": CORNER_COLUMNS, "other_drifters": DRIFTER_COLUMNS}.get(name)
            print(f"## {name.replace('_', ' ')}\n\n" + markdown_table(rows, columns) + "\n")
    print(endurance_note())
    print(f"the pilot's estimator: {sensing.estimator_settings()}")
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    write_tables(args.out, tables, "sensing_")
    if args.out is not None and "hold_tradeoff" in tables:
        print(f"wrote {_tradeoff_figure(tables, args.out / 'hold_tradeoff.png')}")
    return 0


def _tradeoff_figure(tables: dict, path: Path) -> Path:
    """The still-water hold of the real actuator: fixed bands, and the budgets' adapted bands."""
    from drifter.report import save_tradeoff

    def curve(rows: list) -> tuple[list, list]:
        return [r["starts_per_h"] for r in rows], [1e-3 * r["p95_mm"] for r in rows]

    curves = {"still water, real actuator: fixed bands": curve(tables["hold_tradeoff"]),
              "still water, real actuator: starts budgets (seed 0)":
                  curve([r for r in tables["budgets"] if r["seed"] == 0])}
    return save_tradeoff(curves, path, "The hold's trade-off (drifter sensing-study)")
