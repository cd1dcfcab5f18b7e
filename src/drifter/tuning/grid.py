"""``drifter tune``: the Sec. IV-B tuning of MCCMPC, the MPC sweep of Sec. IV-C, the DOBC check.

MCCMPC (paper Sec. IV-B, Fig. 7), judged on a *set* of manoeuvres: the paper's
``r = 3 m`` dive from rest at the surface plus the ascents :data:`ASCENTS` (from rest
at 10 m, neutral actuator, to 5 m and to 2 m):

1. start with a large ``Np`` (``max(NP_RANGE)``) and a small ``Nc`` (3); raise ``R``
   through :data:`R_GRID` until the responses are acceptable;
2. with that ``R``, choose ``Np`` in :data:`NP_RANGE` with the least mean 2 % settling
   time (over the dive and the ascents) among the acceptable settings;
3. raise ``Nc`` from 3 to 10 and keep the least mean settling time (ties: the smaller).

"Acceptable" (the paper: "until the overshoot and settling time are acceptable"):
the dive's overshoot <= :data:`OVERSHOOT_OK` % with at most :data:`SWITCHES_OK`
pump/valve reversals (with the rate limits in the model the overshoot is small for
every ``R``, and what a too small ``R`` costs instead is chattering between pump and
valve at the setpoint, 70-100 reversals in 400 s at ``R <= 0.1``, which wears the
actuator the paper's Fig. 11 shows at rest), and every ascent stays below the surface
(shallowest depth > 0) with overshoot <= :data:`ASCENT_OVERSHOOT_OK` %.

Deviation from the paper (which tunes on dives only, ``Np`` in 20..30): an ascent is
braked by the slow valve (1.1-2.7 unit/s), so stopping a rise after pumping takes up
to ~100 s; a 20-30 s horizon does not see the brake, and the tuned controllers rose
through the setpoint to the surface (docs/independent_checks.md, finding 3). Hence the
ascents in the criterion and ``Np`` up to 90 samples (90 s at 1 Hz).

Conventional MPC (both variants): every ``(Np, Nc, R)`` of :data:`MPC_GRID`
(the paper's ``Nc`` and ``R`` ranges; ``Np`` the paper's 20-30 widened to 60 and 90 for
the ascents, as above), dives to 3 m and 10 m and the ascents :data:`ASCENTS`; the
best has the least mean 2 % settling time (over all four) among the settings whose
dive overshoot stays <= 25 % (the dive test's bound) and whose ascents are acceptable
as for MCCMPC; ties by overshoot. If no setting of the grid has acceptable ascents,
the pick falls back to the dive criterion alone and every row says ``ascents_ok =
False`` (a documented limitation, not a tuning result).

DOBC is designed, not searched (see :mod:`drifter.controllers.dobc`); ``drifter tune
dobc`` prints the response over a range of loop bandwidths as a check of the choice.

The defaults in :mod:`drifter.controllers.mccmpc`, :mod:`drifter.controllers.mpc` are the
picks of this command (``drifter tune mccmpc``, ``drifter tune mpc``, ``drifter tune
mpc-conservative``); tests rerun the procedures and check that they pick the defaults.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from drifter.metrics import summarize
from drifter.parallel import map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress
from drifter.runs import Agent, RunSpec, execute
from drifter.simulate import Result

__all__ = [
    "ASCENTS",
    "ASCENT_OVERSHOOT_OK",
    "PAPER_MPC_GRID",
    "PAPER_NP_RANGE",
    "PAPER_PROCEDURE_PICKS",
    "NC_RANGE",
    "NP_RANGE",
    "OVERSHOOT_OK",
    "R_GRID",
    "SWITCHES_OK",
    "describe",
    "mccmpc_tuning_curves",
    "tune_dobc",
    "tune_mccmpc",
    "tune_mpc",
]

R_GRID = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
NP_RANGE = (20, 30, 40, 50, 60, 70, 80, 90)  # paper: 20..30; widened for the ascents
NC_RANGE = tuple(range(3, 11))
OVERSHOOT_OK = 2.0  # [%] "acceptable" overshoot of the MCCMPC procedure
SWITCHES_OK = 20  # "acceptable" number of pump/valve reversals in one tuning dive
MPC_GRID = {"Np": (20, 25, 30, 60, 90), "Nc": (3, 5, 7, 10), "R": (0.2, 0.4, 0.6, 0.8, 1.0)}
MPC_OVERSHOOT_MAX = 25.0  # [%]
DURATION = 400.0  # [s] per tuning dive
TUNE_R = 3.0  # [m] the paper tunes at r = 3 m
ASCENTS = ((10.0, 5.0), (10.0, 2.0))  # (start depth [m], setpoint [m]), from rest, u = 0
# The paper's own procedure (``drifter tune ... --paper``): dives only, Np in 20..30.
PAPER_NP_RANGE = tuple(range(20, 31, 2))
PAPER_MPC_GRID = {**MPC_GRID, "Np": (20, 25, 30)}
# The picks of ``drifter tune mccmpc --paper`` / ``drifter tune mpc --paper`` /
# ``drifter tune mpc-conservative --paper``, and the DOBC design before ascents were
# judged (omega_c = omega_o / 5): what ``drifter reproduce`` runs Table 1 with.
PAPER_PROCEDURE_PICKS = {
    "mccmpc": {"Np": 20, "Nc": 8, "R": 0.05},
    "mpc": {"Np": 25, "Nc": 10, "R": 0.2},
    "mpc-conservative": {"Np": 30, "Nc": 10, "R": 0.2},
    "dobc": {"omega_c": 0.1},
}
ASCENT_OVERSHOOT_OK = OVERSHOOT_OK  # [%] of the step, as the dive; and stay below the surface


def _dive(job: tuple) -> tuple[dict, Result]:
    """One run ``(name, options, r, duration, params[, d0])`` from rest at depth ``d0`` [m].

    ``d0`` defaults to the surface (a dive); the metrics gain ``min_depth_m``.
    """
    name, options, r, duration, params, *rest = job
    d0 = rest[0] if rest else 0.0
    result = execute(RunSpec(Agent(name, options), r, duration, params, x0=(d0, 0.0, 0.0)))
    m = summarize(result, r, window=min(100.0, duration / 2))
    m["min_depth_m"] = float(result.depth.min())
    return m, result


def _ascent_jobs(name: str, options: dict, duration: float, params: DrifterParams,
                 ascents: Sequence[tuple[float, float]] = ASCENTS) -> list:
    return [(name, options, r, duration, params, d0) for d0, r in ascents]


def _ascent_ok(m: dict[str, float]) -> bool:
    return m["min_depth_m"] > 0.0 and m["overshoot_pct"] <= ASCENT_OVERSHOOT_OK


def _dives(jobs: list, progress: Progress | None) -> list[tuple[dict, Result]]:
    return map_jobs(_dive, jobs, progress=progress, task="tuning dives")


def _row(label: str, options: dict[str, Any], ms: list[dict[str, float]],
         ascents: Sequence[tuple[float, float]] = ASCENTS) -> dict[str, Any]:
    """Dive ``ms[0]`` and ascents ``ms[1:]`` (in ``ascents`` order) as one table row."""
    row = {"step": label, **options, "settling_2pct_s": ms[0]["settling_2pct_s"],
           "overshoot_pct": ms[0]["overshoot_pct"], "switches": ms[0]["switches"]}
    for (d0, r), m in zip(ascents, ms[1:], strict=True):
        row[f"ts_{d0:g}to{r:g}_s"] = m["settling_2pct_s"]
        row[f"os_{d0:g}to{r:g}_pct"] = m["overshoot_pct"]
    row["mean_settling_2pct_s"] = sum(m["settling_2pct_s"] for m in ms) / len(ms)
    row["ok"] = _acceptable(ms)
    return row


def tune_mccmpc(
    params: DrifterParams | None = None, r: float = TUNE_R, duration: float = DURATION,
    progress: Progress | None = None, paper: bool = False,
) -> tuple[dict[str, Any], list[dict[str, Any]], list[tuple[str, Result]]]:
    """Run the three-step procedure of Sec. IV-B.

    ``paper=True`` runs it as the paper did: the dive only, ``Np`` in
    :data:`PAPER_NP_RANGE`.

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

    ascents = () if paper else ASCENTS
    np_range = PAPER_NP_RANGE if paper else NP_RANGE
    n_runs = 1 + len(ascents)

    def run_set(label: str, candidates: list[dict[str, Any]]) -> list[list[dict[str, float]]]:
        jobs = [job for c in candidates for job in
                [("mccmpc", c, r, duration, params)]
                + _ascent_jobs("mccmpc", c, duration, params, ascents)]
        results = _dives(jobs, progress)
        out = []
        for i, c in enumerate(candidates):
            ms = [m for m, _ in results[i * n_runs:(i + 1) * n_runs]]
            rows.append(_row(label, c, ms, ascents))
            curves.append((f"{label}: Np={c['Np']} Nc={c['Nc']} R={c['R']:g}",
                           results[i * n_runs][1]))
            out.append(ms)
        return out

    # 1: large Np, small Nc, raise R until the responses are acceptable.
    cands = [{"Np": max(np_range), "Nc": 3, "R": R} for R in R_GRID]
    metrics = run_set("1 (R)", cands)
    ok = [c for c, m in zip(cands, metrics, strict=True) if _acceptable(m)]
    R = ok[0]["R"] if ok else R_GRID[-1]
    # 2: choose Np.
    cands = [{"Np": Np, "Nc": 3, "R": R} for Np in np_range]
    metrics = run_set("2 (Np)", cands)
    Np = _least_settling(cands, metrics)["Np"]
    # 3: raise Nc.
    cands = [{"Np": Np, "Nc": Nc, "R": R} for Nc in NC_RANGE]
    metrics = run_set("3 (Nc)", cands)
    best = _least_settling(cands, metrics)
    return best, rows, curves


def _acceptable(ms: list[dict[str, float]]) -> bool:
    """Dive ``ms[0]`` acceptable and every ascent ``ms[1:]`` acceptable."""
    dive = ms[0]["overshoot_pct"] <= OVERSHOOT_OK and ms[0]["switches"] <= SWITCHES_OK
    return dive and all(_ascent_ok(m) for m in ms[1:])


def _mean_settling(ms: list[dict[str, float]]) -> float:
    return sum(m["settling_2pct_s"] for m in ms) / len(ms)


def _least_settling(cands: list[dict], metrics: list[list[dict]]) -> dict:
    scored = [
        (_mean_settling(ms), i) for i, ms in enumerate(metrics) if _acceptable(ms)
    ] or [(_mean_settling(ms), i) for i, ms in enumerate(metrics)]
    return cands[min(scored)[1]]


def mccmpc_tuning_curves(
    params: DrifterParams | None = None, r: float = TUNE_R, duration: float = DURATION,
    progress: Progress | None = None, paper: bool = False,
) -> list[tuple[str, Result]]:
    """Paper Fig. 7: the responses met along the tuning procedure, the pick last.

    The R steps (data1-3 in the paper), the Np steps (data4-7) and the final pick
    (data9), each as ``(label, Result)``.
    """
    best, _, curves = tune_mccmpc(params, r, duration, progress, paper)
    r_curves = [c for c in curves if c[0].startswith("1 ")]
    np_curves = [c for c in curves if c[0].startswith("2 ")]
    tag = f"Np={best['Np']} Nc={best['Nc']} R={best['R']:g}"
    final = [res for label, res in curves if label.startswith("3 ") and label.endswith(tag)]
    return r_curves + np_curves + [(f"final: {tag}", final[0])]


def tune_mpc(
    name: str = "mpc", params: DrifterParams | None = None, setpoints: Sequence[float] = (3.0, 10.0),
    duration: float = 600.0, progress: Progress | None = None, grid: dict[str, Sequence] | None = None,
    paper: bool = False,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Grid sweep for ``"mpc"`` or ``"mpc-conservative"``; returns (best, rows).

    ``grid`` (default :data:`MPC_GRID`, with ``paper``: :data:`PAPER_MPC_GRID`) lets a
    test sweep a sub-grid. ``paper=True``: the dives only, as the paper did. Each row
    has the dives' and the ascents' metrics, ``ascents_ok`` and ``admissible``.
    """
    params = params or DrifterParams()
    grid = grid or (PAPER_MPC_GRID if paper else MPC_GRID)
    ascents = () if paper else ASCENTS
    cands = [{"Np": Np, "Nc": Nc, "R": R} for Np in grid["Np"] for Nc in grid["Nc"]
             for R in grid["R"]]
    per = len(setpoints) + len(ascents)
    jobs = [job for c in cands for job in
            [(name, c, r, duration, params) for r in setpoints]
            + _ascent_jobs(name, c, duration, params, ascents)]
    results = [m for m, _ in _dives(jobs, progress)]
    rows = []
    for i, c in enumerate(cands):
        ms = results[i * per:(i + 1) * per]
        dives = ms[:len(setpoints)]
        row = {**c, "mean_settling_2pct_s": _mean_settling(ms),
               "max_overshoot_pct": max(m["overshoot_pct"] for m in dives)}
        for r, m in zip(setpoints, dives, strict=True):
            row[f"ts_r{r:g}_s"] = m["settling_2pct_s"]
            row[f"os_r{r:g}_pct"] = m["overshoot_pct"]
        for (d0, r), m in zip(ascents, ms[len(setpoints):], strict=True):
            row[f"ts_{d0:g}to{r:g}_s"] = m["settling_2pct_s"]
            row[f"os_{d0:g}to{r:g}_pct"] = m["overshoot_pct"]
        row["ascents_ok"] = all(_ascent_ok(m) for m in ms[len(setpoints):])
        row["admissible"] = row["max_overshoot_pct"] <= MPC_OVERSHOOT_MAX and row["ascents_ok"]
        rows.append(row)
    admissible = ([row for row in rows if row["admissible"]]
                  or [row for row in rows if row["max_overshoot_pct"] <= MPC_OVERSHOOT_MAX]
                  or rows)
    best = min(admissible, key=lambda row: (row["mean_settling_2pct_s"], row["max_overshoot_pct"]))
    return {k: best[k] for k in ("Np", "Nc", "R")}, rows


def tune_dobc(
    params: DrifterParams | None = None, setpoints: Sequence[float] = (3.0, 10.0),
    omega_c: Sequence[float] = (0.03, 0.04, 0.05, 0.06, 0.08, 0.1), omega_o: float = 0.5,
    duration: float = 600.0, progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """DOBC over loop bandwidths at the design's observer bandwidth (a check).

    One row per bandwidth and run: the dives to ``setpoints`` and the :data:`ASCENTS`.
    """
    params = params or DrifterParams()
    cands = [{"omega_o": omega_o, "omega_c": w} for w in omega_c]
    starts = [(0.0, r) for r in setpoints] + list(ASCENTS)
    jobs = [("dobc", c, r, duration, params, d0) for c in cands for d0, r in starts]
    results = iter(_dives(jobs, progress))
    rows = []
    for c in cands:
        for d0, r in starts:
            m = next(results)[0]
            rows.append({**c, "from_m": d0, "r_m": r, "settling_2pct_s": m["settling_2pct_s"],
                         "overshoot_pct": m["overshoot_pct"], "min_depth_m": m["min_depth_m"],
                         "switches": m["switches"]})
    return rows


def describe(name: str, paper: bool, rows: Sequence[dict[str, Any]]) -> str:
    """The procedure behind a ``drifter tune name`` table, in one paragraph."""
    ascents = () if paper else ASCENTS
    if name == "mccmpc":
        return (f"procedure: Sec. IV-B on the r = {TUNE_R:g} m dive and the ascents {ascents} "
                f"(from, to) m, {DURATION:g} s runs; acceptable: dive overshoot <= {OVERSHOOT_OK:g} % "
                f"and <= {SWITCHES_OK} reversals, ascents below the surface with overshoot <= "
                f"{ASCENT_OVERSHOOT_OK:g} %; least mean settling; R per squared move of one "
                "pump-sample (k_p dt)")
    if name == "dobc":
        return "check of the DOBC design (omega_o = 0.5 rad/s, omega_c = omega_o / 10)"
    text = (f"grid {PAPER_MPC_GRID if paper else MPC_GRID}; best: least mean 2 % settling over the "
            f"dives to 3, 10 m and the ascents {ascents} with dive overshoot <= "
            f"{MPC_OVERSHOOT_MAX:g} % and ascents below the surface with overshoot <= "
            f"{ASCENT_OVERSHOOT_OK:g} %")
    if not paper and not any(row["admissible"] for row in rows):
        text += "; no setting of the grid has acceptable ascents: dive criterion only"
    return text
