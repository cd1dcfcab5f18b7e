"""``drifter scenarios``: one table of every controller in every scenario, beside the goals."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drifter.commands.common import add_command, endurance_note, load_params, seed, write_tables
from drifter.commands.reporter import BarReporter

COLUMNS = ["scenario", "controller", "pilot", "p95_m", "rmse_m", "max_abs_m", "starts_per_h",
           "energy_j_per_h", "endurance_h", "surfaced", "goal_met", "error"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "scenarios",
                    "every controller in every scenario through each pilot: one table, goals, trade-offs")
    p.add_argument("--scenarios", nargs="+", default=None, help="scenario names (none given: every one)")
    p.add_argument("--controllers", nargs="+", default=None,
                   help="controller names (none given: every one but rate-nlp)")
    p.add_argument("--seed", type=seed, default=None,
                   help="the runs' seed, reseeding the sensors' noise and the sea's random motion "
                        "(none given: each scenario's own seeds)")
    p.add_argument("--tradeoff", action="store_true",
                   help="also the p95 error against starts per hour in the internal-wave and turbulence seas "
                        "(the moving-water pilot's deadbands, the default pilot's hold bands)")
    p.add_argument("--out", type=Path, default=None,
                   help="write the tables as JSON and CSV here (none given: printed only)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.controllers import controller_names
    from drifter.experiments import scenarios as study
    from drifter.missions.scenario import scenario_names
    from drifter.report import introduction, markdown_table

    names = args.scenarios or scenario_names()
    controllers = args.controllers or [c for c in controller_names() if c != "rate-nlp"]
    t0 = time.perf_counter()
    bars = BarReporter()
    try:
        tables = {"scenarios": study.scenario_table(names, controllers, load_params(args), args.seed,
                                                    progress=bars)}
        if args.tradeoff:
            tables["tradeoff"] = study.tradeoff(progress=bars)
    finally:
        bars.close()
    print(introduction(study.__doc__) + "\n")
    print("## every controller in every scenario\n\n" + markdown_table(tables["scenarios"], COLUMNS) + "\n")
    best = study.best_per_scenario(tables["scenarios"])
    print("best (smallest p95, not surfacing): " + ", ".join(f"{s}: {c}" for s, c in best.items()))
    bands = ", ".join(f"{k} +-{v:g} m" for k, v in study.REFERENCES.items())
    print(f"reference bands (half-widths): {bands}")
    print(endurance_note())
    if "tradeoff" in tables:
        print("\n## p95 against starts per hour\n\n" + markdown_table(tables["tradeoff"]) + "\n")
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    if args.out is not None and "tradeoff" in tables:
        print(f"wrote {_tradeoff_figure(tables['tradeoff'], args.out / 'tradeoff.png')}")
    write_tables(args.out, tables)
    return 0


def _tradeoff_figure(rows: list, path: Path) -> Path:
    """The trade-offs in moving water: one curve per scenario and pilot (its deadbands or bands)."""
    from drifter.report import save_tradeoff

    curves: dict = {}
    for row in rows:
        swept = "deadbands" if row["pilot"] == "moving-water" else "hold bands"
        starts, p95 = curves.setdefault(f"{row['scenario']} ({row['pilot']} pilot, {swept})", ([], []))
        starts.append(row["starts_per_h"])
        p95.append(row["p95_m"])
    return save_tradeoff(curves, path, "Moving water's trade-off (drifter scenarios --tradeoff)")
