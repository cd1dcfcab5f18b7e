"""``drifter limits``: the physical limit T*(r), the minimum time to rest at r or to settle in a band."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.parallel import cpu_count

    p = add_command(subparsers, "limits",
                    "the physical limit T*(r): minimum time to rest / to settle in a band",
                    description="Minimum time from rest at d0 to rest at r and to enter and stay in "
                    "the 2 % and 5 % bands, under the actuator's rate limits (CasADi + IPOPT, "
                    "cross-checked by bang-bang shooting). Cached, one JSON file per limit, in "
                    "$DRIFTER_CACHE_DIR/limits (default ~/.cache/drifter/limits); delete the "
                    "folder to clear it.")
    p.add_argument("setpoints", nargs="*", type=float, default=[float(r) for r in range(1, 11)],
                   help="setpoints [m]")
    p.add_argument("--d0", type=float, default=0.0, help="start depth [m]")
    p.add_argument("--json", type=Path, default=None,
                   help="also write the rows as JSON here (none given: printed only)")
    p.add_argument("--workers", type=int, default=min(2, cpu_count()),
                   help="processes for the limits not yet cached")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.io import write_json
    from drifter.limits import limit_table
    from drifter.report import markdown_table

    bars = BarReporter()
    try:
        rows = limit_table(args.setpoints, load_params(args), d0=args.d0, progress=bars,
                           workers=args.workers)
    finally:
        bars.close()
    print(f"Physical limit from rest at d0 = {args.d0:g} m (band = fraction of |r - d0|; "
          "T = bang-bang shooting, *_direct = CasADi/IPOPT multiple shooting)")
    print(markdown_table(rows))
    if args.json:
        write_json(args.json, rows)
    return 0
