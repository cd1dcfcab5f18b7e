"""``drifter campaign``: every run of a spec, committed batch by batch, resumable, local or on Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drifter.commands.common import add_command, load_params, needs_extra
from drifter.commands.reporter import BarReporter

DESCRIPTION = """\
Run the product of what SPEC.toml lists (controllers x setpoints x seeds) into DIR:
one row per run in DIR/results.parquet, committed batch by batch. Re-running the same
command skips the runs already committed; a kill loses at most the batches in flight.
A spec changed under an existing DIR is refused with the difference, unless --new.
The spec format, the columns and running on a cluster: docs/campaigns.md."""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "campaign", "Monte Carlo campaign of a spec: resumable, local or on Dask",
                    DESCRIPTION, params=False)
    p.add_argument("--params", type=Path, default=None,
                   help="drifter TOML with a [drifter] table: the drifter of a spec without a "
                        "[campaign.drifter] table (none given: the spec's, or the paper's)")
    p.add_argument("spec", type=Path, metavar="SPEC.toml", help="the campaign spec")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the campaign folder")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: all cores; 1: in this process)")
    where.add_argument("--dask", default=None, metavar="ADDRESS",
                       help="a Dask scheduler address (tcp://host:8786), or local:N for a local cluster "
                            "of N worker processes (default: local worker processes, --workers)")
    p.add_argument("--trajectories", action="store_true",
                   help="also write every ok run's series to DIR/trajectories/*.nc (CF NetCDF)")
    p.add_argument("--new", action="store_true", help="discard what DIR holds and start this spec afresh")
    p.add_argument("--batch", type=int, default=None,
                   help="runs per committed batch (default: about 8 batches a worker, at most 32 runs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with needs_extra("campaign"):
        from drifter.campaign.runner import run_campaign
        from drifter.campaign.spec import CampaignSpec
    for name in ("batch", "workers"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise ValueError(f"--{name} must be >= 1, got {getattr(args, name)}")
    spec = CampaignSpec.load(args.spec, load_params(args) if args.params else None)
    reporter = BarReporter(enabled=not args.quiet)
    try:
        summary = run_campaign(spec, args.out, workers=args.workers, dask=args.dask,
                               trajectories=args.trajectories, new=args.new, batch=args.batch,
                               progress=reporter)
    finally:
        reporter.close()
    rate = summary.ran / summary.elapsed_s if summary.elapsed_s > 0 else float("nan")
    print(f"{summary.ran} runs ({summary.errors} failed) in {summary.elapsed_s:.1f} s on {summary.where} "
          f"({rate:.3g} runs/s); {summary.done_before} were already done, "
          f"{summary.done_before + summary.ran} of {summary.total} runs of the campaign done")
    print(f"results: {args.out / 'results.parquet'}")
    if summary.ran and summary.errors == summary.ran:
        # nothing came of this campaign: a script must not take it for results
        print(f"drifter campaign: every run failed ({summary.errors} of {summary.ran}): their rows hold "
              "the error", file=sys.stderr)
        return 1
    if summary.errors:
        print(f"drifter campaign: {summary.errors} runs failed: their rows hold the error", file=sys.stderr)
    return 0
