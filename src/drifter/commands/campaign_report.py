"""``drifter campaign-report``: rates, metric intervals and ECDFs of a campaign's results."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.commands.common import add_command, needs_extra


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "campaign-report",
                    "tables (medians, 95 % intervals, failure and surfacing rates) and ECDFs of a campaign",
                    params=False)
    p.add_argument("folder", type=Path, metavar="DIR", help="the campaign folder")
    p.add_argument("--out", type=Path, default=None, help="report folder (default: DIR/report)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with needs_extra("campaign"):
        from drifter.campaign.report import campaign_report
    files = campaign_report(args.folder, args.out)
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
