"""``drifter identify``: a drifter's parameters from its CSV logs, written as a params TOML."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from drifter.commands.common import add_command, load_params
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "identify",
                    "estimate k, k_uF, k_p, k_pq, dp0 from drifter CSV logs; write a params TOML",
                    description="Identify a drifter from CSV logs (columns t [s], depth [m], actuator "
                    "[unit]; optional pump, valve, velocity). m and k_dp come from --params.",
                    params=False)
    p.add_argument("logs", nargs="+", type=Path, help="CSV log file(s)")
    p.add_argument("--params", type=Path, default=None,
                   help="base TOML ([drifter]): m, k_dp, limits, start values (default: the paper's)")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="TOML to write; the plot goes next to it as .png")
    p.add_argument("--truth", type=Path, default=None,
                   help="TOML of the true parameters (simulated logs): print the errors (none given: none)")
    p.add_argument("--min-valve-span", type=float, default=2.0,
                   help="depth range [m] of valve runs needed to fit dp0")
    p.add_argument("--columns", nargs="+", default=[], metavar="NAME=HEADER",
                   help="the logs' header name for t, depth, actuator, pump, valve or velocity; "
                   "a leading '-' negates it, e.g. t=t_s depth=depth_m actuator=-ballast_cc")
    p.add_argument("--window", type=float, default=60.0,
                   help="drag fit window [s], each with its own initial state ('inf': one per log)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.identify import IdentificationWarning, identify
    from drifter.logs import LogWarning, read_log
    from drifter.params import DrifterParams

    base = load_params(args)
    columns = _columns(args.columns)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogWarning)
        logs = [read_log(path, columns=columns) for path in args.logs]
    for log in logs:
        note = f", {log.dropped_rows} NaN rows dropped" if log.dropped_rows else ""
        print(f"{log.name}: {len(log)} samples, {log.t[-1] - log.t[0]:.0f} s{note}")
    for item in caught:
        print(f"note: {item.message}")
    bars = BarReporter()
    try:
        with warnings.catch_warnings():
            # The warnings are part of the printed summary; do not print them twice.
            warnings.simplefilter("ignore", IdentificationWarning)
            result = identify(logs, base, min_valve_span=args.min_valve_span, window=args.window,
                              progress=bars)
    finally:
        bars.close()
    print(result.summary(base))
    if args.truth:
        truth = DrifterParams.from_toml(args.truth)
        print("relative error vs truth: " + ", ".join(
            f"{n} {getattr(result.params, n) / getattr(truth, n) - 1:+.3%}"
            for n in ("k", "k_uF", "k_p", "k_pq", "dp0")))
    result.params.to_toml(args.output)
    print(f"wrote {args.output}")
    if result.unidentified:
        print(f"note: {', '.join(result.unidentified)} not identified; {args.output} holds "
              "their base values (see the warnings above)")
    if not args.no_plot:
        print(f"wrote {result.plot(args.output.with_suffix('.png'))}")
    return 0


def _columns(items: list[str]) -> dict[str, str]:
    """``["t=t_s", "actuator=-ballast"]`` -> ``{"t": "t_s", "actuator": "-ballast"}``."""
    columns = {}
    for item in items:
        name, sep, header = item.partition("=")
        if not (sep and name.strip() and header.strip()):
            raise ValueError(f"--columns expects NAME=HEADER, got {item!r}")
        columns[name.strip()] = header.strip()
    return columns
