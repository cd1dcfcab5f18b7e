"""``drifter tune``: the Sec. IV-B tuning of MCCMPC, the MPC sweep of Sec. IV-C, the DOBC check.

MCCMPC (paper Sec. IV-B, Fig. 7), at ``r = 3 m``, a dive from rest at the surface:

1. start with a large ``Np`` (30) and a small ``Nc`` (3); raise ``R`` through
   :data:`R_GRID` until the response is acceptable;
2. with that ``R``, choose ``Np`` in 20..30 (the paper's range) with the least 2 %
   settling time among the acceptable responses;
3. raise ``Nc`` from 3 to 10 and keep the least settling time (ties: the smaller).

"Acceptable" (the paper: "until the overshoot and settling time are acceptable") is
overshoot <= :data:`OVERSHOOT_OK` % and at most :data:`SWITCHES_OK` pump/valve
reversals in the dive: with the rate limits in the model the overshoot is small for
every ``R``, and what a too small ``R`` costs instead is chattering between pump and
valve at the setpoint (70-100 reversals in 400 s at ``R <= 0.1``), which wears the
actuator the paper's Fig. 11 shows at rest.

Conventional MPC (both variants): every ``(Np, Nc, R)`` of the grid
``Np in {20, 25, 30}``, ``Nc in {3, 5, 7, 10}``, ``R in {0.2, 0.4, ..., 1.0}`` (the
paper's ranges), dives to 3 m and 10 m; the best has the least mean 2 % settling time
among those whose overshoot stays <= 25 % at both (the dive test's bound), ties by overshoot.

DOBC is designed, not searched (see :mod:`drifter.controllers.dobc`); ``drifter tune
dobc`` prints the response over a range of loop bandwidths as a check of the choice.

The defaults in :mod:`drifter.controllers.mccmpc`, :mod:`drifter.controllers.mpc` are the
picks of this command (``drifter tune mccmpc``, ``drifter tune mpc``, ``drifter tune
mpc-conservative``); tests rerun the procedures and check that they pick the defaults.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from drifter.controllers import make_controller
from drifter.metrics import summarize
from drifter.params import DrifterParams
from drifter.report import markdown_table
from drifter.simulate import Result, simulate

__all__ = [
    "NC_RANGE",
    "NP_RANGE",
    "OVERSHOOT_OK",
    "R_GRID",
    "SWITCHES_OK",
    "add_cli",
    "mccmpc_tuning_curves",
    "run",
    "tune_dobc",
    "tune_mccmpc",
    "tune_mpc",
]

R_GRID = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
NP_RANGE = tuple(range(20, 31, 2))
NC_RANGE = tuple(range(3, 11))
OVERSHOOT_OK = 2.0  # [%] "acceptable" overshoot of the MCCMPC procedure
SWITCHES_OK = 20  # "acceptable" number of pump/valve reversals in one tuning dive
MPC_GRID = {"Np": (20, 25, 30), "Nc": (3, 5, 7, 10), "R": (0.2, 0.4, 0.6, 0.8, 1.0)}
MPC_OVERSHOOT_MAX = 25.0  # [%]
DURATION = 400.0  # [s] per tuning dive
TUNE_R = 3.0  # [m] the paper tunes at r = 3 m


def _dive(job: tuple[str, dict[str, Any], float, float, DrifterParams]) -> tuple[dict, Result]:
    name, options, r, duration, params = job
    ctrl = make_controller(name, params, **options)
    result = simulate(ctrl, r, duration, params=params)
    return summarize(result, r, window=min(100.0, duration / 2)), result


def _dives(jobs: list, progress: bool) -> list[tuple[dict, Result]]:
    workers = min(len(jobs), os.cpu_count() or 1)
    out = []
    iterator = map(_dive, jobs) if workers <= 1 else None
    pool = None
    if iterator is None:
        pool = ProcessPoolExecutor(workers)
        iterator = pool.map(_dive, jobs, chunksize=max(1, len(jobs) // (4 * workers)))
    try:
        for item in iterator:
            out.append(item)
            if progress:
                print(f"\r  tuning dives {len(out)}/{len(jobs)}", end="", file=sys.stderr, flush=True)
    finally:
        if pool is not None:
            pool.shutdown()
    if progress:
        print(file=sys.stderr)
    return out


def _row(label: str, options: dict[str, Any], m: dict[str, float]) -> dict[str, Any]:
    return {"step": label, **options, "settling_2pct_s": m["settling_2pct_s"],
            "settling_5pct_s": m["settling_5pct_s"], "overshoot_pct": m["overshoot_pct"],
            "switches": m["switches"]}


def tune_mccmpc(
    params: DrifterParams | None = None, r: float = TUNE_R, duration: float = DURATION,
    progress: bool = True,
) -> tuple[dict[str, Any], list[dict[str, Any]], list[tuple[str, Result]]]:
    """Run the three-step procedure of Sec. IV-B.

    Returns
    -------
    best : dict
        ``{"Np", "Nc", "R"}`` picked.
    rows : list of dict
        Every candidate tried, in order, with its metrics.
    curves : list of (label, Result)
        The runs for a Fig. 7 style plot (R steps, Np steps, final).
    """
    params = params or DrifterParams()
    rows: list[dict[str, Any]] = []
    curves: list[tuple[str, Result]] = []

    def run_set(label: str, candidates: list[dict[str, Any]]) -> list[dict[str, float]]:
        results = _dives([("mccmpc", c, r, duration, params) for c in candidates], progress)
        for c, (m, res) in zip(candidates, results, strict=True):
            rows.append(_row(label, c, m))
            curves.append((f"{label}: Np={c['Np']} Nc={c['Nc']} R={c['R']:g}", res))
        return [m for m, _ in results]

    # 1: large Np, small Nc, raise R until the overshoot is acceptable.
    cands = [{"Np": 30, "Nc": 3, "R": R} for R in R_GRID]
    metrics = run_set("1 (R)", cands)
    ok = [c for c, m in zip(cands, metrics, strict=True) if _acceptable(m)]
    R = ok[0]["R"] if ok else R_GRID[-1]
    # 2: choose Np.
    cands = [{"Np": Np, "Nc": 3, "R": R} for Np in NP_RANGE]
    metrics = run_set("2 (Np)", cands)
    Np = _least_settling(cands, metrics)["Np"]
    # 3: raise Nc.
    cands = [{"Np": Np, "Nc": Nc, "R": R} for Nc in NC_RANGE]
    metrics = run_set("3 (Nc)", cands)
    best = _least_settling(cands, metrics)
    return best, rows, curves


def _acceptable(m: dict[str, float]) -> bool:
    return m["overshoot_pct"] <= OVERSHOOT_OK and m["switches"] <= SWITCHES_OK


def _least_settling(cands: list[dict], metrics: list[dict]) -> dict:
    scored = [
        (m["settling_2pct_s"], i) for i, m in enumerate(metrics) if _acceptable(m)
    ] or [(m["settling_2pct_s"], i) for i, m in enumerate(metrics)]
    return cands[min(scored)[1]]


def mccmpc_tuning_curves(
    params: DrifterParams | None = None, r: float = TUNE_R, duration: float = DURATION,
    progress: bool = True,
) -> list[tuple[str, Result]]:
    """Paper Fig. 7: the responses met along the tuning procedure, the pick last.

    The R steps (data1-3 in the paper), the Np steps (data4-7) and the final pick
    (data9), each as ``(label, Result)``.
    """
    best, _, curves = tune_mccmpc(params, r, duration, progress)
    r_curves = [c for c in curves if c[0].startswith("1 ")]
    np_curves = [c for c in curves if c[0].startswith("2 ")]
    tag = f"Np={best['Np']} Nc={best['Nc']} R={best['R']:g}"
    final = [res for label, res in curves if label.startswith("3 ") and label.endswith(tag)]
    return r_curves + np_curves + [(f"final: {tag}", final[0])]


def tune_mpc(
    name: str = "mpc", params: DrifterParams | None = None, setpoints: Sequence[float] = (3.0, 10.0),
    duration: float = 600.0, progress: bool = True,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Grid over the paper's ranges for ``"mpc"`` or ``"mpc-conservative"``; returns (best, rows)."""
    params = params or DrifterParams()
    cands = [{"Np": Np, "Nc": Nc, "R": R} for Np in MPC_GRID["Np"] for Nc in MPC_GRID["Nc"]
             for R in MPC_GRID["R"]]
    jobs = [(name, c, r, duration, params) for c in cands for r in setpoints]
    results = iter(_dives(jobs, progress))
    rows = []
    for c in cands:
        ms = [next(results)[0] for _ in setpoints]
        settle = sum(m["settling_2pct_s"] for m in ms) / len(ms)
        over = max(m["overshoot_pct"] for m in ms)
        row = {**c, "mean_settling_2pct_s": settle, "max_overshoot_pct": over}
        for r, m in zip(setpoints, ms, strict=True):
            row[f"settling_2pct_s_r{r:g}"] = m["settling_2pct_s"]
            row[f"overshoot_pct_r{r:g}"] = m["overshoot_pct"]
        rows.append(row)
    admissible = [row for row in rows if row["max_overshoot_pct"] <= MPC_OVERSHOOT_MAX] or rows
    best = min(admissible, key=lambda row: (row["mean_settling_2pct_s"], row["max_overshoot_pct"]))
    return {k: best[k] for k in ("Np", "Nc", "R")}, rows


def tune_dobc(
    params: DrifterParams | None = None, setpoints: Sequence[float] = (3.0, 10.0),
    omega_c: Sequence[float] = (0.03, 0.05, 0.08, 0.1, 0.15), omega_o: float = 0.5,
    duration: float = 600.0, progress: bool = True,
) -> list[dict[str, Any]]:
    """DOBC over a range of loop bandwidths at the design's observer bandwidth (a check)."""
    params = params or DrifterParams()
    cands = [{"omega_o": omega_o, "omega_c": w} for w in omega_c]
    jobs = [("dobc", c, r, duration, params) for c in cands for r in setpoints]
    results = iter(_dives(jobs, progress))
    rows = []
    for c in cands:
        for r in setpoints:
            m = next(results)[0]
            rows.append({**c, "r_m": r, "settling_2pct_s": m["settling_2pct_s"],
                         "overshoot_pct": m["overshoot_pct"], "switches": m["switches"]})
    return rows


def add_cli(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("tune", help="Sec. IV-B MCCMPC tuning, the MPC sweep, the DOBC check")
    p.add_argument("which", choices=("mccmpc", "mpc", "mpc-conservative", "dobc", "all"))
    p.add_argument("--params", type=Path, help="drifter TOML; default: the paper's")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = DrifterParams.from_toml(args.params) if args.params else DrifterParams()
    which = ("mccmpc", "mpc", "mpc-conservative", "dobc") if args.which == "all" else (args.which,)
    for name in which:
        print(f"## drifter tune {name}\n")
        if name == "mccmpc":
            best, rows, _ = tune_mccmpc(params)
            print(markdown_table(rows))
            print(f"\nprocedure: Sec. IV-B at r = {TUNE_R:g} m, {DURATION:g} s dives; acceptable: "
                  f"overshoot <= {OVERSHOOT_OK:g} % and <= {SWITCHES_OK} reversals; "
                  "R per squared move of one pump-sample (k_p dt)")
        elif name in ("mpc", "mpc-conservative"):
            best, rows = tune_mpc(name, params)
            print(markdown_table(rows))
            print(f"\ngrid {MPC_GRID}; best: least mean 2 % settling over r = 3, 10 m with "
                  f"overshoot <= {MPC_OVERSHOOT_MAX:g} %")
        else:
            print(markdown_table(tune_dobc(params)))
            print("\ncheck of the DOBC design (omega_o = 0.5 rad/s, omega_c = omega_o / 5)")
            continue
        print(f"picked: {best}\n")
    return 0
