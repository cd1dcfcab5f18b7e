"""``drifter tune``: the paper's MCCMPC tuning (Sec. IV-B), the MPC sweep, the DOBC check; or
``--optuna CONTROLLER``: Optuna on a campaign objective, resumable from its storage."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.commands.common import add_command, load_params, needs_extra, output_in, seed
from drifter.commands.reporter import BarReporter

CHOICES = ("mccmpc", "mpc", "mpc-conservative", "dobc")
# The campaign each Optuna trial runs unless --spec names one.
DEFAULT_TUNING = {"setpoints": [3.0, 10.0], "seeds": 4, "duration": 600.0,
                  "perturb": {"k": 0.2, "k_uF": 0.2}}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "tune", "Sec. IV-B MCCMPC tuning, the MPC sweep, the DOBC check; "
                    "or Optuna on a campaign objective (--optuna)")
    p.add_argument("which", nargs="?", choices=(*CHOICES, "all"),
                   help="what to tune with the paper's procedures (not with --optuna)")
    p.add_argument("--paper", action="store_true",
                   help="the paper's procedure: dives only, Np in 20..30 (what reproduce runs)")
    optuna = p.add_argument_group("Optuna tuning (docs/campaigns.md, 'Tuning')")
    optuna.add_argument("--optuna", metavar="CONTROLLER", default=None,
                        help="tune this controller's options with Optuna (none given: the paper's "
                             "procedures)")
    optuna.add_argument("--trials", type=int, default=50, help="complete trials the study is to have")
    optuna.add_argument("--storage", default=None,
                        help="Optuna storage, e.g. sqlite:///tune.db (the same command resumes the study); "
                             "default: in memory")
    optuna.add_argument("--study", default=None, help="study name (default: drifter-CONTROLLER)")
    optuna.add_argument("--spec", type=Path, default=None,
                        help="campaign spec each trial runs (its controllers are ignored); default: "
                             f"{DEFAULT_TUNING} on the --params drifter")
    optuna.add_argument("--objective", default="balanced",
                        help="a named objective (settling, balanced, steady, energy) or an expression "
                             "such as 'median(settling_2pct_s) + 0.02*mean(starts_per_h)'")
    optuna.add_argument("--param", action="append", default=[], metavar="NAME=LOW:HIGH[:log][:int]",
                        help="search this option in this range (repeatable; replaces the default space)")
    optuna.add_argument("--workers", type=int, default=None,
                        help="local worker processes of a trial (default: all cores)")
    optuna.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run each trial's campaign on a Dask cluster (default: local processes)")
    optuna.add_argument("--seed", type=seed, default=0, help="seed of the sampler")
    optuna.add_argument("--out", type=Path, default=Path("out/tune"),
                        help="folder for CONTROLLER.toml (the best options) and CONTROLLER_trials.csv")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if (args.optuna is None) == (args.which is None):
        raise ValueError("give WHAT to tune by the paper's procedures or --optuna CONTROLLER (one of them)")
    if args.optuna is not None:
        return run_optuna(args)
    from drifter.report import markdown_table
    from drifter.tuning import grid

    params = load_params(args)
    reporter = BarReporter()
    for name in CHOICES if args.which == "all" else (args.which,):
        print(f"## drifter tune {name}\n")
        try:
            if name == "mccmpc":
                best, rows, _ = grid.tune_mccmpc(params, paper=args.paper, progress=reporter)
            elif name == "dobc":
                rows, best = grid.tune_dobc(params, progress=reporter), None
            else:
                best, rows = grid.tune_mpc(name, params, paper=args.paper, progress=reporter)
        finally:
            reporter.close()
        print(markdown_table(rows))
        print("\n" + grid.describe(name, args.paper, rows))
        if best is not None:
            print(f"picked: {best}\n")
    return 0


def run_optuna(args: argparse.Namespace) -> int:
    with needs_extra("campaign"):
        import optuna

        from drifter.campaign.spec import CampaignSpec
        from drifter.tuning.study import Objective, parse_range, tune
    from drifter.io import write_rows_csv, write_toml

    controller = args.optuna
    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    if args.spec is not None and args.params is not None:
        raise ValueError("with --spec, give the drifter in the spec's [campaign.drifter] table, not --params")
    if args.spec is not None:
        spec = CampaignSpec.load(args.spec)
    else:
        table = {**DEFAULT_TUNING, "controllers": [controller], "drifter": load_params(args).to_dict()}
        spec = CampaignSpec.from_mapping({"campaign": table})
    space = dict(parse_range(item) for item in args.param) or None
    # checked before the trials run: the name comes from the command line
    best = output_in(args.out, f"{controller}.toml")
    trials_path = output_in(args.out, f"{controller}_trials.csv")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    reporter = BarReporter()
    try:
        outcome = tune(spec, controller, Objective.parse(args.objective), args.trials, storage=args.storage,
                       study=args.study, space=space, workers=args.workers, dask=args.dask,
                       seed=args.seed, progress=reporter)
    finally:
        reporter.close()
    write_toml(best, {controller: outcome.best_options})
    trials = write_rows_csv(trials_path, outcome.trials)
    sets = " ".join(f"--set {k}={v}" for k, v in outcome.best_options.items())
    print(f"study {outcome.study}: {len(outcome.trials)} trials, best objective {outcome.best_value:.6g}")
    print(f"best options: {outcome.best_options}")
    print(f"wrote {best}, {trials}")
    print(f"use: drifter simulate --controller {controller} --options {best}   (or {sets})")
    return 0
