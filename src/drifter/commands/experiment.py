"""``drifter experiment``: the identification protocol (Fig. 6 dives + flow test) as CSV logs."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from drifter.commands.common import add_command, load_params, seed
from drifter.commands.reporter import BarReporter
from drifter.params import DrifterParams


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "experiment",
                    "run the identification protocol (Fig. 6 dives + flow test) and write CSV logs",
                    params=False)
    p.add_argument("--out", required=True, type=Path, help="directory for the CSV logs")
    p.add_argument("--params", type=Path, default=None,
                   help="TOML of the simulated drifter ([drifter]; default: the paper's)")
    p.add_argument("--noise", type=float, default=0.01, help="depth noise std [m]")
    p.add_argument("--actuator-noise", type=float, default=0.0, help="actuator noise std [unit]")
    p.add_argument("--seed", type=seed, default=0, help="noise seed")
    p.add_argument("--levels", type=float, nargs="+", default=[40.0, 80.0, 120.0, 160.0, 200.0],
                   help="constant actuator outputs of the dives [unit]")
    p.add_argument("--max-depth", type=float, default=20.0, help="dive reversal depth [m]")
    p.add_argument("--no-flow", action="store_true", help="skip the flow test log")
    p.add_argument("--scale", nargs="+", default=[], metavar="NAME=FACTOR",
                   help="multiply parameters of the simulated drifter, e.g. k=1.2 dp0=0.7")
    p.add_argument("--hold", type=float, default=None, metavar="U",
                   help="instead of the protocol, one log of the actuator held at U from the "
                   "drifter's terminal velocity (no transient): what identify refuses "
                   "(none given: the protocol)")
    p.add_argument("--hold-depth", type=float, default=5.0, help="--hold: start depth [m]")
    p.add_argument("--hold-time", type=float, default=300.0, help="--hold: duration [s]")
    p.add_argument("--identify", action="store_true",
                   help="identify the logs (paper values as base) and print true vs identified")
    p.set_defaults(func=run)


def _scaled(params: DrifterParams, items: Sequence[str]) -> DrifterParams:
    changes = {}
    for item in items:
        name, sep, factor = item.partition("=")
        if not sep or name not in params.to_dict():
            raise ValueError(f"--scale expects NAME=FACTOR with a DrifterParams name, got {item!r}")
        changes[name] = getattr(params, name) * float(factor)
    return params.replace(**changes)


def run(args: argparse.Namespace) -> int:
    from drifter.experiments.protocol import identification_check, run_hold, run_protocol
    from drifter.logs import write_log
    from drifter.report import markdown_table

    params = _scaled(load_params(args), args.scale)
    if args.hold is not None:
        logs = [run_hold(params, args.hold, depth=args.hold_depth, duration=args.hold_time,
                         noise=args.noise, seed=args.seed)]
    else:
        bars = BarReporter()
        try:
            logs = run_protocol(params, noise=args.noise, seed=args.seed, levels=args.levels,
                                max_depth=args.max_depth, flow_test=not args.no_flow,
                                actuator_noise=args.actuator_noise, progress=bars)
        finally:
            bars.close()
    args.out.mkdir(parents=True, exist_ok=True)
    stale = sorted({p.name for p in args.out.glob("*.csv")} - {f"{lg.name}.csv" for lg in logs})
    if stale:
        # A glob over the directory would mix these with the new drifter's logs.
        print(f"note: {args.out} also holds {stale}, not from this run")
    for log in logs:
        path = write_log(log, args.out / f"{log.name}.csv")
        print(f"{path}  ({len(log)} samples)")
    params.to_toml(args.out / "truth.toml")
    print(f"{args.out / 'truth.toml'}  (the simulated drifter's parameters)")
    if args.identify:
        rows, result = identification_check(logs, params)
        print(markdown_table(rows))
        for name, (value, (lo, hi)) in result.combinations.items():
            print(f"determined combination {name}: {value:.5g}, 95% CI [{lo:.5g}, {hi:.5g}]")
        print(f"depth residual RMS {result.residuals.get('depth', float('nan')):.4f} m")
        for note in result.warnings:
            print(f"warning: {note}")
    return 0
