"""``drifter reproduce``: the paper's Sec. IV in one command, beside the paper and the physical limit.

Writes a report folder: ``report.md`` (tables, figures, a verdict per claim), every
number as CSV/JSON, the parameters and options as TOML, the software versions. The
work is deterministic; the dives run on all cores; compute times are measured last,
alone, so that nothing else loads the machine while they are timed.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drifter._version import __version__
from drifter.experiments.dives import DiveProtocol, run_dives, with_paper
from drifter.experiments.paper import PAPER_CONTROLLERS
from drifter.experiments.tuning import PAPER_PROCEDURE_PICKS
from drifter.io import atomic_write, tomlable, write_json, write_rows_csv, write_toml
from drifter.metrics import DEFINITIONS
from drifter.parallel import cpu_count, map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress, report
from drifter.report import markdown_table, save_figure
from drifter.result import Result

__all__ = ["ReproduceConfig", "reproduce"]

# Controllers beyond the paper, shown as extra columns.
EXTRA_CONTROLLERS = ("rate-mpc",)
# RMSE differences below this [m] are ties: on the exact, noise-free plant a controller can
# hold r to round-off, and 1e-9 m against 1e-15 m ranks nothing.
RMSE_TIE_M = 1e-3


@dataclass(frozen=True)
class ReproduceConfig:
    """What ``drifter reproduce`` runs.

    Attributes
    ----------
    setpoints : tuple of float
        Dive depths [m]; the paper: 1..10; ``--quick``: 3 and 10.
    figure_setpoints : tuple of float
        Depths whose responses are plotted (paper Figs. 8-16: 3 m and 10 m).
    protocol : DiveProtocol
        Dive length, sample time, steady window, plant.
    workers : int or None
        Processes for the dives (default: all cores).
    """

    setpoints: tuple[float, ...] = tuple(float(r) for r in range(1, 11))
    figure_setpoints: tuple[float, ...] = (3.0, 10.0)
    protocol: DiveProtocol = field(default_factory=DiveProtocol)
    workers: int | None = None

    @classmethod
    def quick(cls) -> ReproduceConfig:
        return cls(setpoints=(3.0, 10.0))


def reproduce(
    out: str | Path,
    config: ReproduceConfig | None = None,
    params: DrifterParams | None = None,
    progress: Progress | None = None,
) -> Path:
    """Run the validation and write the report folder; return the path of ``report.md``."""
    config = config or ReproduceConfig()
    params = params or DrifterParams()
    out = Path(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()

    controllers = (*PAPER_CONTROLLERS, *EXTRA_CONTROLLERS)
    dives = run_dives(controllers, config.setpoints, params, config.protocol,
                      options=PAPER_PROCEDURE_PICKS, workers=config.workers, progress=progress)
    rows = with_paper([row for row, _ in dives])
    results = {(row["controller"], row["r_m"]): result for row, result in dives}

    limit_rows = _limits(config.setpoints, params, progress)
    report(progress, "figures", 0, None)
    figure_files = _figures(figures, results, config, params)
    report(progress, "compute time (measured alone)", 0, None)
    compute = _compute_times(figures, params)
    figure_files["Fig. 17: compute time per step"] = [compute.pop("figure")]

    tables = _tables(rows, limit_rows, config)
    verdicts = _verdicts(rows, limit_rows, compute)
    wall = time.perf_counter() - start
    _write_data(out, rows, limit_rows, compute, verdicts, config, params, wall)
    return _write_markdown(out, tables, verdicts, figure_files, compute, config, wall)


# -- stages ---------------------------------------------------------------------------------


def _limits(setpoints: Sequence[float], params: DrifterParams,
            progress: Progress | None) -> list[dict[str, Any]]:
    from drifter.limits import limit_table

    return limit_table(setpoints, params, progress=progress, workers=cpu_count())


def _figures(
    folder: Path, results: dict[tuple[str, float], Result], config: ReproduceConfig, params: DrifterParams
) -> dict[str, list[Path]]:
    from drifter.experiments.model_figures import make_model_figures

    files = {"Fig. 4-5: sgn vs sigmoid": make_model_figures(folder)}
    files["Fig. 7: MCCMPC tuning at r = 3 m"] = [_tuning_figure(folder, params)]
    files["Figs. 8-15: responses"] = _response_figures(folder, results, config)
    files["Fig. 16: error curves"] = [_error_figure(folder, results, config)]
    files["The physical limit against the responses"] = [_limit_figure(folder, results, config, params)]
    return files


def _response_figures(
    folder: Path, results: dict[tuple[str, float], Result], config: ReproduceConfig
) -> list[Path]:
    from drifter.report import save_result_plot

    paths = []
    for r in config.figure_setpoints:
        for name in (*PAPER_CONTROLLERS, *EXTRA_CONTROLLERS):
            if (name, r) in results:
                path = folder / f"response_{name}_r{r:g}.png"
                paths.append(save_result_plot(results[name, r], path, f"{name}, r = {r:g} m"))
    return paths


def _error_figure(folder: Path, results: dict[tuple[str, float], Result], config: ReproduceConfig) -> Path:
    """Paper Fig. 16: d - r per controller; left the transient, right the steady state zoomed."""
    import matplotlib.pyplot as plt

    shown = [r for r in config.figure_setpoints if any((c, r) in results for c in PAPER_CONTROLLERS)]
    fig, axes = plt.subplots(len(shown), 2, figsize=(11, 3.2 * len(shown)), squeeze=False)
    for (full, zoom), r in zip(axes, shown, strict=True):
        for name in (*PAPER_CONTROLLERS, *EXTRA_CONTROLLERS):
            if (name, r) in results:
                res = results[name, r]
                for ax in (full, zoom):
                    ax.plot(res.t, res.depth - r, label=name, lw=1)
        full.set_ylim(-0.3 * r, 0.3 * r)
        full.set_ylabel(f"d - r [m], r = {r:g} m")
        zoom.set_xlim(config.protocol.duration / 4, config.protocol.duration)
        zoom.set_ylim(-0.05 * r, 0.05 * r)
        zoom.set_title("steady state (+-5 % of r)", fontsize="small")
        for ax in (full, zoom):
            ax.axhline(0.0, color="k", lw=0.5)
        full.legend(fontsize="small", ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    return save_figure(fig, folder / "fig16_errors.png")


def _limit_figure(
    folder: Path, results: dict[tuple[str, float], Result], config: ReproduceConfig, params: DrifterParams
) -> Path:
    """Minimum-time trajectories into the 2 % band beside the MCCMPC and rate-mpc dives,
    with the paper's MCCMPC settling time marked: what the printed model can and cannot do."""
    import matplotlib.pyplot as plt

    from drifter.experiments.paper import PAPER_SETTLING
    from drifter.limits import minimum_time

    fig, axes = plt.subplots(1, len(config.figure_setpoints), figsize=(11, 4), squeeze=False)
    for ax, r in zip(axes[0], config.figure_setpoints, strict=True):
        limit = minimum_time(r, 0.02, params)
        ax.plot(limit.t, limit.x[:, 0], "k", lw=2, label=f"minimum time (T*2% = {limit.T:.1f} s)")
        for name in ("mccmpc", *EXTRA_CONTROLLERS):
            if (name, r) in results:
                ax.plot(results[name, r].t, results[name, r].depth, lw=1, label=name)
        if int(r) == r and int(r) in PAPER_SETTLING:
            ax.axvline(PAPER_SETTLING[int(r)]["mccmpc"], color="r", ls=":",
                       label="paper's MCCMPC settling")
        ax.axhspan(0.98 * r, 1.02 * r, color="0.85", label="2 % band")
        ax.set_xlim(0, 2 * limit.T)
        ax.invert_yaxis()
        ax.set_title(f"r = {r:g} m", fontsize="small")
        ax.set_xlabel("time [s]")
        ax.legend(fontsize="x-small")
    axes[0, 0].set_ylabel("depth [m]")
    fig.tight_layout()
    return save_figure(fig, folder / "limit_vs_responses.png")


def _tuning_figure(folder: Path, params: DrifterParams) -> Path:
    """Paper Fig. 7: the responses met along the Sec. IV-B procedure (``drifter tune mccmpc --paper``)."""
    import matplotlib.pyplot as plt

    from drifter.experiments.tuning import TUNE_R, mccmpc_tuning_curves

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, res in mccmpc_tuning_curves(params, progress=False, paper=True):
        final = label.startswith("final")
        ax.plot(res.t, res.depth, lw=2.2 if final else 0.9, color="k" if final else None, label=label)
    ax.axhline(TUNE_R, color="k", ls="--", lw=0.7, label="setpoint")
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_ylabel("depth [m]")
    ax.legend(fontsize="x-small", ncol=2)
    fig.tight_layout()
    return save_figure(fig, folder / "fig7_tuning.png")


def _measure_alone(params: DrifterParams) -> dict[str, Any]:
    """``compute_time_comparison`` in a fresh process with single-threaded BLAS.

    Multi-threaded BLAS threads keep spinning after each IPOPT call and would be
    charged to the next QP step; the thread count is read when numpy is first imported,
    hence a new (spawned) process.
    """
    single = dict.fromkeys(("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"), "1")
    return map_jobs(_timing_job, [params], workers=1, isolate=True, context="spawn", env=single)[0]


def _timing_job(params: DrifterParams) -> dict[str, Any]:
    from drifter.experiments.compute_time import compute_time_comparison

    return compute_time_comparison(params=params, controller_options=PAPER_PROCEDURE_PICKS["mccmpc"])


def _compute_times(folder: Path, params: DrifterParams) -> dict[str, Any]:
    """Paper Fig. 17: per-step compute time, three QPs vs the generic NLP, on the same states."""
    import matplotlib.pyplot as plt

    timing = _measure_alone(params)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.semilogy(timing["t"], timing["mccmpc_s"] * 1e3, label="MCCMPC, three QPs (DAQP)")
    ax.semilogy(timing["t"], timing["nlp_s"] * 1e3, label=f"generic NLP ({timing['method']})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("compute time per step [ms]")
    ax.legend()
    fig.tight_layout()
    path = save_figure(fig, folder / "fig17_compute_time.png")
    summary = {f"{k[:-2]}_ms": 1e3 * v for k, v in timing.items() if k.endswith(("median_s", "p99_s"))}
    return {**summary, "ratio_median": timing["ratio_median"], "method": timing["method"],
            "steps": len(timing["t"]), "figure": path}


# -- tables ---------------------------------------------------------------------------------


def _by(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, float], dict[str, Any]]:
    return {(row["controller"], row["r_m"]): row for row in rows}


def _tables(
    rows: Sequence[dict[str, Any]], limit_rows: Sequence[dict[str, Any]], config: ReproduceConfig
) -> dict[str, list[dict[str, Any]]]:
    """Table 1 in three parts (RMSE, settling with the limit, the rest), one row per setpoint."""
    by = _by(rows)
    limits = {row["r_m"]: row for row in limit_rows}
    names = (*PAPER_CONTROLLERS, *EXTRA_CONTROLLERS)
    rmse, settling, other = [], [], []
    for r in config.setpoints:
        a: dict[str, Any] = {"r [m]": r}
        b: dict[str, Any] = {"r [m]": r, "T* 2%": limits[r]["T_2pct_s"], "T* 5%": limits[r]["T_5pct_s"],
                             "T* rest": limits[r]["T_rest_s"]}
        c: dict[str, Any] = {"r [m]": r}
        for name in names:
            row = by[name, r]
            a[f"{name}"] = row["steady_rmse_m"]
            b[f"{name} 2%"] = row["settling_2pct_s"]
            b[f"{name} 5%"] = row["settling_5pct_s"]
            if "paper_rmse_m" in row:
                a[f"{name} paper"] = row["paper_rmse_m"]
                a[f"{name} ratio"] = row["rmse_ratio"]
                b[f"{name} paper"] = row["paper_settling_s"]
            c[f"{name} OS%"] = row["overshoot_pct"]
            c[f"{name} p2p"] = row["steady_p2p_m"]
            c[f"{name} sw"] = row["switches"]
            c[f"{name} travel"] = row["travel_unit"]
        for name in EXTRA_CONTROLLERS:
            b[f"{name} - T* 2%"] = by[name, r]["settling_2pct_s"] - limits[r]["T_2pct_s"]
        rmse.append(a)
        settling.append(b)
        other.append(c)
    return {"rmse": rmse, "settling": settling, "other": other}


# -- verdicts ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper, judged on our numbers."""

    claim: str
    verdict: str  # "reproduced", "not reproduced" or "contradicted"
    evidence: str
    rule: str


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("inf")


def _fmt(values: Sequence[float], digits: int = 3) -> str:
    return ", ".join(f"{v:.{digits}g}" for v in values)


def _verdicts(
    rows: Sequence[dict[str, Any]], limit_rows: Sequence[dict[str, Any]], compute: dict[str, Any]
) -> list[Verdict]:
    by = _by(rows)
    setpoints = sorted({row["r_m"] for row in rows})
    paper = [r for r in setpoints if "paper_settling_s" in by["mccmpc", r]]
    checks: list[Callable[[], Verdict]] = [
        lambda: _claim_mccmpc_settling(by, paper),
        lambda: _claim_below_limit(by, paper, limit_rows),
        lambda: _claim_factors(by, paper),
        lambda: _claim_best_rmse(by, paper),
        lambda: _claim_fluctuation(by, setpoints),
        lambda: _claim_overshoot(by, setpoints),
        lambda: _claim_pid_deeper_faster(by, setpoints),
        lambda: _claim_compute(compute),
    ]
    return [check() for check in checks]


def _claim_mccmpc_settling(by: dict, setpoints: Sequence[float]) -> Verdict:
    ours = [by["mccmpc", r]["settling_2pct_s"] for r in setpoints]
    ours5 = [by["mccmpc", r]["settling_5pct_s"] for r in setpoints]
    theirs = [by["mccmpc", r]["paper_settling_s"] for r in setpoints]
    close = [abs(o / t - 1) <= 0.25 or abs(o5 / t - 1) <= 0.25 for o, o5, t in zip(ours, ours5, theirs,
                                                                                    strict=True)]
    slower = all(min(o, o5) > 1.25 * t for o, o5, t in zip(ours, ours5, theirs, strict=True))
    verdict = "reproduced" if all(close) else ("contradicted" if slower else "not reproduced")
    return Verdict(
        "MCCMPC settles in 45-65 s for r = 1..10 m (Table 1)", verdict,
        f"r = {_fmt(setpoints)} m: ours {_fmt(ours)} s (2 %), {_fmt(ours5)} s (5 %); paper {_fmt(theirs)} s",
        "reproduced: within 25 % of the paper at every r in the 2 % or the 5 % band; contradicted: "
        "more than 25 % slower at every r in both bands",
    )


def _claim_below_limit(by: dict, setpoints: Sequence[float], limit_rows: Sequence[dict]) -> Verdict:
    limit5 = {row["r_m"]: row["T_5pct_s"] for row in limit_rows}
    theirs = {r: by["mccmpc", r]["paper_settling_s"] for r in setpoints}
    below = [r for r in setpoints if theirs[r] < limit5[r]]
    verdict = "contradicted" if below else "reproduced"
    detail = "; ".join(f"r = {r:g}: paper {theirs[r]:g} s < T*5% {limit5[r]:.1f} s" for r in below)
    return Verdict(
        "The paper's MCCMPC settling times are achievable by its own printed model", verdict,
        detail or "every paper settling time is at or above the 5 %-band limit T*",
        "contradicted if any paper settling time lies below the minimum time to enter and stay in the "
        "5 % band (the most lenient band) under the actuator's rate limits",
    )


def _claim_factors(by: dict, setpoints: Sequence[float]) -> Verdict:
    # The paper's factors match its Table 1 settling times (PID/MCCMPC ~ 9x, DOBC ~ 4x, MPC ~ 2x);
    # steady RMSE cannot carry a ratio here: on the exact plant several controllers hold r to 1e-9 m.
    claimed = {"pid": 10.0, "dobc": 4.0, "mpc": 2.0}
    parts, worst = [], "reproduced"
    order = {"reproduced": 0, "not reproduced": 1, "contradicted": 2}
    for name, factor in claimed.items():
        ratios = {band: float(np.mean([
            _ratio(by[name, r][f"settling_{band}_s"], by["mccmpc", r][f"settling_{band}_s"])
            for r in setpoints])) for band in ("2pct", "5pct")}
        best = max(ratios.values())
        this = "reproduced" if best >= 0.8 * factor else ("contradicted" if best < 1.0 else "not reproduced")
        worst = max(worst, this, key=order.__getitem__)
        parts.append(f"{name}/mccmpc settling: x{ratios['2pct']:.3g} (2 %), x{ratios['5pct']:.3g} (5 %), "
                     f"claimed {factor:g}x")
    return Verdict(
        "MCCMPC settles 10x, 4x and 2x faster than PID, DOBC and MPC", worst, "; ".join(parts),
        "mean over r of other/MCCMPC settling time in the 2 % and the 5 % band; reproduced if the "
        "larger reaches 80 % of the claimed factor, contradicted if both are below 1 (MCCMPC slower)",
    )


def _claim_best_rmse(by: dict, setpoints: Sequence[float]) -> Verdict:
    losses = [
        f"r = {r:g}: {name} {by[name, r]['steady_rmse_m']:.3g} m "
        f"< mccmpc {by['mccmpc', r]['steady_rmse_m']:.3g} m"
        for r in setpoints for name in PAPER_CONTROLLERS[1:]
        if by[name, r]["steady_rmse_m"] < by["mccmpc", r]["steady_rmse_m"] - RMSE_TIE_M
    ]
    mean = {n: float(np.mean([by[n, r]["steady_rmse_m"] for r in setpoints])) for n in PAPER_CONTROLLERS}
    verdict = "reproduced" if not losses else (
        "contradicted" if len(losses) > len(setpoints) else "not reproduced")
    return Verdict(
        "MCCMPC has the smallest steady-state RMSE (Table 1; the paper's own MPC/DOBC are lower at 5, 8 m)",
        verdict, "mean RMSE " + ", ".join(f"{n} {v:.3g} m" for n, v in mean.items())
        + (f"; exceptions: {'; '.join(losses[:6])}" if losses else ""),
        f"reproduced if no controller's RMSE is more than {RMSE_TIE_M * 1e3:g} mm below MCCMPC's at any r; "
        "contradicted if MCCMPC loses more comparisons than there are setpoints",
    )


def _claim_fluctuation(by: dict, setpoints: Sequence[float]) -> Verdict:
    stated = {("mccmpc", 3.0): 0.02, ("mccmpc", 10.0): 0.025, ("pid", 3.0): 0.15, ("pid", 10.0): 0.2}
    have = [(key, amp) for key, amp in stated.items() if key in by]
    if not have:
        return Verdict("Steady fluctuation: MCCMPC +-0.02 m, PID +-0.15 m (3 m)", "not reproduced",
                       "r = 3 m and 10 m not run", "")
    parts, ok = [], True
    for (name, r), amp in have:
        half = by[name, r]["steady_p2p_m"] / 2
        ok &= half <= 2 * amp and (name != "mccmpc" or half <= by["pid", r]["steady_p2p_m"] / 2)
        parts.append(f"{name} at {r:g} m: +-{half:.3g} m (paper +-{amp:g})")
    return Verdict(
        "Steady fluctuation: MCCMPC +-0.02/0.025 m, PID +-0.15/0.2 m at 3/10 m (Sec. IV-C)",
        "reproduced" if ok else "not reproduced", "; ".join(parts),
        "reproduced if every half peak-to-peak over the steady window is at most twice the stated "
        "amplitude and MCCMPC fluctuates no more than PID",
    )


def _claim_overshoot(by: dict, setpoints: Sequence[float]) -> Verdict:
    from drifter.experiments.paper import PAPER_OVERSHOOT_PCT

    parts, ok = [], True
    for r, stated in PAPER_OVERSHOOT_PCT.items():
        for name, pct in stated.items():
            if (name, float(r)) not in by:
                continue
            ours = by[name, float(r)]["overshoot_pct"]
            ok &= abs(ours - pct) <= 5.0
            parts.append(f"{name} {r} m: {ours:.3g} % (paper {pct:g} %)")
    return Verdict(
        "Overshoot: MCCMPC none, MPC ~10 %, DOBC 14-20 %, PID ~15 % at 10 m (Sec. IV-C)",
        "reproduced" if ok and parts else "not reproduced", "; ".join(parts) or "3 m / 10 m not run",
        "reproduced if every stated overshoot is matched within 5 percentage points",
    )


def _claim_pid_deeper_faster(by: dict, setpoints: Sequence[float]) -> Verdict:
    if ("pid", 3.0) not in by or ("pid", 10.0) not in by:
        return Verdict("PID settles faster at 10 m than at 3 m", "not reproduced", "not run", "")
    t3, t10 = by["pid", 3.0]["settling_5pct_s"], by["pid", 10.0]["settling_5pct_s"]
    return Verdict(
        "PID settles faster at 10 m than at 3 m (598 s vs 301 s)",
        "reproduced" if t10 < t3 else "contradicted",
        f"PID 5 %-settling: {t3:.4g} s at 3 m, {t10:.4g} s at 10 m",
        "reproduced if the 5 %-band settling time at 10 m is below that at 3 m",
    )


def _claim_compute(compute: dict[str, Any]) -> Verdict:
    ratio = compute["ratio_median"]
    return Verdict(
        "Three QPs per step are more than 10x faster than a generic NLP solver (Fig. 17)",
        "reproduced" if ratio > 10 else ("contradicted" if ratio < 1 else "not reproduced"),
        f"MCCMPC median {compute['mccmpc_median_ms']:.3g} ms (p99 {compute['mccmpc_p99_ms']:.3g} ms), "
        f"NLP median {compute['nlp_median_ms']:.3g} ms: ratio {ratio:.3g}x on the same states "
        "(paper: 0.02 s per MCCMPC step in MATLAB on an i5-4200U)",
        "reproduced if NLP / three-QP median compute time per step exceeds 10",
    )


# -- output ---------------------------------------------------------------------------------


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    versions = {"drifter": __version__, "python": platform.python_version(), "machine": platform.platform()}
    for name in ("numpy", "scipy", "matplotlib", "daqp", "casadi"):
        try:
            versions[name] = md.version(name)
        except md.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def _write_data(
    out: Path, rows: Sequence[dict[str, Any]], limit_rows: Sequence[dict[str, Any]], compute: dict[str, Any],
    verdicts: Sequence[Verdict], config: ReproduceConfig, params: DrifterParams, wall: float,
) -> None:
    write_rows_csv(out / "table1.csv", rows)
    write_json(out / "table1.json", {"rows": list(rows), "definitions": DEFINITIONS})
    write_rows_csv(out / "limits.csv", limit_rows)
    write_json(out / "compute_time.json", {k: v for k, v in compute.items() if not k.startswith("_")})
    write_json(out / "verdicts.json", [asdict(v) for v in verdicts])
    write_json(out / "versions.json", {**_versions(), "wall_time_s": wall})
    write_toml(out / "options.toml", {"drifter": params.to_dict(), "reproduce": tomlable(asdict(config)),
                                      "controllers": PAPER_PROCEDURE_PICKS})


def _write_markdown(
    out: Path, tables: dict[str, list[dict[str, Any]]], verdicts: Sequence[Verdict],
    figure_files: dict[str, list[Path]], compute: dict[str, Any], config: ReproduceConfig, wall: float,
) -> Path:
    p = config.protocol
    lines = [
        "# drifter reproduce: the paper's validation (Sec. IV)",
        "",
        f"Made by `drifter reproduce` (drifter {__version__}) in {wall:.1f} s wall time. "
        f"Dives from rest at the surface, {p.duration:g} s at dt = {p.dt:g} s on the `{p.plant}` plant, "
        "the paper's parameters (`options.toml`). Every number here is also in `table1.csv`/`.json`, "
        "`limits.csv`, `compute_time.json`, `verdicts.json`.",
        "",
        "The paper's controllers run with the settings the paper's own procedure picks (Sec. IV-B "
        "for MCCMPC, the best of Np 20-30, Nc 3-10, R 0.2-1 for MPC; dives only: `drifter tune ... "
        f"--paper`): {PAPER_PROCEDURE_PICKS}. drifter's library defaults are tuned on dives *and* "
        "ascents (longer horizons: with Np <= 30 these MPCs rise through an ascent's setpoint to the "
        "surface); see docs/controllers.md.",
        "",
        "## Verdicts",
        "",
        "| claim | verdict | evidence |",
        "|---|---|---|",
    ]
    lines += [f"| {v.claim} | **{v.verdict}** | {v.evidence} |" for v in verdicts]
    lines += ["", "Rules: " + " ".join(f"({i + 1}) {v.rule}." for i, v in enumerate(verdicts) if v.rule), ""]
    lines += [
        "## Metric definitions",
        "",
        *[f"- **{k}**: {v}" for k, v in DEFINITIONS.items()],
        f"- steady window W = {p.window:g} s (the last {p.window:g} s of each dive).",
        "- T*: minimum time under the actuator's rate limits (`drifter limits`): to enter and stay in "
        "the 2 % / 5 % band, and to come to rest at r.",
        "",
        "## Table 1a: steady-state RMSE [m], ours beside the paper's (ratio = ours / paper)",
        "",
        markdown_table(tables["rmse"]),
        "",
        "## Table 1b: settling time [s] (2 % and 5 % bands) beside the paper's and the physical limit T*",
        "",
        markdown_table(tables["settling"]),
        "",
        "## Table 1c: overshoot [%], steady peak-to-peak [m], pump/valve switches, actuator travel [unit]",
        "",
        markdown_table(tables["other"]),
        "",
        "## Compute time per step (Fig. 17)",
        "",
        f"MCCMPC (three QPs): median {compute['mccmpc_median_ms']:.3g} ms, "
        f"p99 {compute['mccmpc_p99_ms']:.3g} ms; "
        f"generic NLP: median {compute['nlp_median_ms']:.3g} ms; ratio {compute['ratio_median']:.3g}x, "
        "measured on the same states of the same run.",
        "",
        "## Figures",
        "",
    ]
    for title, paths in figure_files.items():
        lines += [f"### {title}", ""]
        lines += [f"![{path.stem}]({path.relative_to(out).as_posix()})" for path in paths]
        lines.append("")
    return atomic_write(out / "report.md", "\n".join(lines))
