"""The report's figures (paper Figs. 4-17 and the physical limit), each with its data file.

Every function writes one image (and CSV data where the image is not drawn from
``table1.csv``) into ``folder`` and returns a :class:`Figure`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drifter.experiments.paper import PAPER_RESPONSE_FIGURES, PAPER_SETTLING
from drifter.experiments.reproduce.config import CONTROLLERS, DISPLAY, EXTRA_CONTROLLERS
from drifter.experiments.reproduce.stages import Run
from drifter.io import write_rows_csv
from drifter.report import save_figure, save_result_plot

__all__ = ["Figure", "make_figures"]

# The transient panels of Fig. 16 show this much of each dive [s].
ERROR_SPAN_S = 1000.0


@dataclass(frozen=True)
class Figure:
    """One figure of the report: its title, image, data files and a caption."""

    title: str
    image: Path
    data: list[Path] = field(default_factory=list)
    caption: str = ""


def make_figures(folder: Path, run: Run) -> list[Figure]:
    """Every figure, in the paper's order."""
    from drifter.experiments.model_figures import make_model_figures

    fig4_png, fig4_csv, fig5_png, fig5_csv = make_model_figures(folder, run.params)
    return [
        Figure("Fig. 4: sgn vs sigmoid", fig4_png, [fig4_csv]),
        Figure("Fig. 5: open-loop response, sgn vs sigmoid plant", fig5_png, [fig5_csv]),
        _tuning_figure(folder, run),
        *_response_figures(folder, run),
        _error_figure(folder, run),
        _limit_figure(folder, run),
        _compute_figure(folder, run),
    ]


def _tuning_figure(folder: Path, run: Run) -> Figure:
    """Paper Fig. 7: the responses met along the Sec. IV-B procedure, the pick last."""
    import matplotlib.pyplot as plt
    from matplotlib import colormaps

    from drifter.tuning.grid import TUNE_R

    fig, ax = plt.subplots(figsize=(9, 5))
    stages = {"1 ": ("Blues", "-"), "2 ": ("Oranges", "--")}
    for prefix, (cmap, style) in stages.items():
        curves = [(label, res) for label, res in run.tuning_curves if label.startswith(prefix)]
        colours = colormaps[cmap](np.linspace(0.35, 1.0, len(curves)))
        for (label, res), colour in zip(curves, colours, strict=True):
            ax.plot(res.t, res.depth, ls=style, lw=1.1, color=colour, label=label)
    label, final = run.tuning_curves[-1]
    ax.plot(final.t, final.depth, color="k", lw=2.4, label=label)
    ax.axhline(TUNE_R, color="k", ls=":", lw=0.8, label="setpoint")
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_ylabel("depth [m]")
    ax.set_title(f"Fig. 7: MCCMPC tuning at r = {TUNE_R:g} m (Sec. IV-B procedure, dives only): "
                 "step 1 raises R, step 2 chooses Np", fontsize="small")
    ax.legend(fontsize="x-small", ncol=2)
    fig.tight_layout()
    image = save_figure(fig, folder / "fig7_tuning.png")
    rows = [{"curve": label, "t_s": t, "depth_m": d} for label, res in run.tuning_curves
            for t, d in zip(res.t, res.depth, strict=True)]
    data = write_rows_csv(folder / "fig7_tuning.csv", rows)
    return Figure(f"Fig. 7: MCCMPC tuning at r = {TUNE_R:g} m", image, [data])


def _shown_span(settling: float, duration: float) -> float:
    """The time span [s] a response figure shows: three settling times (at least 300 s), or the
    whole dive if that is more than half of it or the response has not settled."""
    span = max(300.0, 100.0 * math.ceil(3 * settling / 100.0)) if math.isfinite(settling) else duration
    return span if span <= duration / 2 else duration


def _response_figures(folder: Path, run: Run) -> list[Figure]:
    """Paper Figs. 8-15 (and rate-mpc, beyond the paper): depth, actuator, pump/valve duty."""
    duration = run.config.protocol.duration
    entries = []
    for r in run.config.figure_setpoints:
        for name in CONTROLLERS:
            if (name, r) not in run.results:
                continue
            number = PAPER_RESPONSE_FIGURES.get((name, int(r))) if r == int(r) else None
            title = (f"Fig. {number}: {DISPLAY[name]}, r = {r:g} m" if number
                     else f"{DISPLAY[name]}, r = {r:g} m (beyond the paper)")
            res = run.results[name, r]
            row = next(row for row in run.rows if row["controller"] == name and row["r_m"] == r)
            span = _shown_span(row["settling_5pct_s"], duration)
            stem = folder / f"response_{name}_r{r:g}"
            image = save_result_plot(res, stem.with_suffix(".png"), title, until=span)
            data = res.save(stem)
            caption = (f"first {span:g} s of the {duration:g} s dive" if span < duration
                       else f"the whole {duration:g} s dive")
            entries.append((number or math.inf, Figure(title, image, data, caption)))
    return [figure for _, figure in sorted(entries, key=lambda e: e[0])]


def _error_figure(folder: Path, run: Run) -> Figure:
    """Paper Fig. 16: d - r per controller; left the transient, right the steady state zoomed."""
    import matplotlib.pyplot as plt

    shown = run.config.figure_setpoints
    duration = run.config.protocol.duration
    fig, axes = plt.subplots(len(shown), 2, figsize=(11, 3.2 * len(shown)), squeeze=False)
    for (full, zoom), r in zip(axes, shown, strict=True):
        for name in CONTROLLERS:
            if (name, r) in run.results:
                res = run.results[name, r]
                for ax in (full, zoom):
                    ax.plot(res.t, res.depth - r, label=name, lw=1)
        full.set_xlim(0, min(duration, ERROR_SPAN_S))
        full.set_ylim(-0.3 * r, 0.3 * r)
        full.set_ylabel(f"d - r [m], r = {r:g} m")
        zoom.set_xlim(duration - run.config.protocol.window, duration)
        zoom.set_ylim(-0.05 * r, 0.05 * r)
        zoom.set_title("steady window (+-5 % of r)", fontsize="small")
        for ax in (full, zoom):
            ax.axhline(0.0, color="k", lw=0.5)
        full.legend(fontsize="small", ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Fig. 16: error curves")
    fig.tight_layout()
    return Figure("Fig. 16: error curves", save_figure(fig, folder / "fig16_errors.png"),
                  caption=f"left the first {min(duration, ERROR_SPAN_S):g} s, right the steady window; "
                  "the series are the response CSV files above")


def _limit_figure(folder: Path, run: Run) -> Figure:
    """Minimum-time trajectories into the 2 % band beside the MCCMPC and rate-mpc dives, with
    the paper's MCCMPC settling time marked: what the printed model can and cannot do."""
    import matplotlib.pyplot as plt

    from drifter.limits import minimum_time

    shown = run.config.figure_setpoints
    fig, axes = plt.subplots(1, len(shown), figsize=(11, 4), squeeze=False)
    for ax, r in zip(axes[0], shown, strict=True):
        limit = minimum_time(r, 0.02, run.params)
        ax.plot(limit.t, limit.x[:, 0], "k", lw=2, label=f"minimum time (T*2% = {limit.T:.1f} s)")
        for name in ("mccmpc", *EXTRA_CONTROLLERS):
            if (name, r) in run.results:
                ax.plot(run.results[name, r].t, run.results[name, r].depth, lw=1, label=name)
        if int(r) == r and int(r) in PAPER_SETTLING:
            ax.axvline(PAPER_SETTLING[int(r)]["mccmpc"], color="r", ls=":", label="paper's MCCMPC settling")
        ax.axhspan(0.98 * r, 1.02 * r, color="0.85", label="2 % band")
        ax.set_xlim(0, 2 * limit.T)
        ax.invert_yaxis()
        ax.set_title(f"r = {r:g} m", fontsize="small")
        ax.set_xlabel("time [s]")
        ax.legend(fontsize="x-small")
    axes[0, 0].set_ylabel("depth [m]")
    fig.suptitle("The physical limit against the responses")
    fig.tight_layout()
    image = save_figure(fig, folder / "limit_vs_responses.png")
    return Figure("The physical limit against the responses", image, caption="T* for every depth: limits.csv")


def _compute_figure(folder: Path, run: Run) -> Figure:
    """Paper Fig. 17: per-step compute time, three QPs vs the generic NLP, on the same states."""
    import matplotlib.pyplot as plt

    timing = run.compute
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.semilogy(timing["t"], timing["mccmpc_s"] * 1e3, label="MCCMPC, three QPs (DAQP)")
    ax.semilogy(timing["t"], timing["nlp_s"] * 1e3, label=f"generic NLP ({timing['method']})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("compute time per step [ms]")
    ax.set_title("Fig. 17: compute time per step on the same states")
    ax.legend()
    fig.tight_layout()
    rows = [{"t_s": t, "mccmpc_ms": 1e3 * a, "nlp_ms": 1e3 * b}
            for t, a, b in zip(timing["t"], timing["mccmpc_s"], timing["nlp_s"], strict=True)]
    return Figure("Fig. 17: compute time per step", save_figure(fig, folder / "fig17_compute_time.png"),
                  [write_rows_csv(folder / "fig17_compute_time.csv", rows)])
