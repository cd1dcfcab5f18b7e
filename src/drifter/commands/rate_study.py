"""``drifter rate-study``: rate-mpc against the physical limit, its NLP reference and model error."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drifter.commands.common import add_command, load_params, write_tables
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "rate-study",
                    "rate-mpc vs the physical limit, vs rate-nlp, under model error")
    p.add_argument("--quick", action="store_true", help="3 m and 10 m only")
    p.add_argument("--out", type=Path, default=None,
                   help="write every table as JSON and CSV here (none given: printed only)")
    p.add_argument("--rate-margin", type=float, default=None,
                   help="rate-mpc option rate_margin (default: the controller's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments import rate_study
    from drifter.metrics import DEFINITIONS
    from drifter.report import markdown_table

    p = load_params(args)
    setpoints = (3.0, 10.0) if args.quick else tuple(float(r) for r in range(1, 11))
    opts = {} if args.rate_margin is None else {"rate_margin": args.rate_margin}
    t0 = time.perf_counter()
    bars = BarReporter()
    try:
        tables = {
            "settling_vs_limit": rate_study.settling_vs_limit(setpoints, p, options=opts, progress=bars),
            "side_by_side": rate_study.side_by_side((3.0, 10.0), p, progress=bars),
            "robustness": rate_study.robustness_matrix((3.0, 10.0), 0.2, p, progress=bars, options=opts),
            "ascents": rate_study.ascents(params=p, progress=bars),
            "profile": rate_study.profile_run(params=p)[0],
        }
    finally:
        bars.close()
    print(f"settling: {DEFINITIONS['settling_time']}")
    print(f"overshoot: {DEFINITIONS['overshoot']}")
    for name, rows in tables.items():
        print(f"\n## {name}\n")
        print(markdown_table(rows))
    rob = tables["robustness"]
    print(f"\nrobustness: {sum(r['ok'] for r in rob)}/{len(rob)} corners settle with overshoot "
          f"<= 2 %; worst overshoot {max(r['overshoot_pct'] for r in rob):.3g} %")
    write_tables(args.out, tables, "rate_study_")
    print(f"\nwall time {time.perf_counter() - t0:.1f} s")
    return 0
