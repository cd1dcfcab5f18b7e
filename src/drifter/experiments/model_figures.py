"""Paper Fig. 4 (sigmoid vs sgn) and Fig. 5 (open-loop sgn vs sigmoid plant responses).

``drifter figures-model --out DIR`` writes ``fig4_sigmoid.png`` / ``.csv`` and
``fig5_sgn_vs_sigmoid.png`` / ``.csv``.

Fig. 5 setting (paper Sec. III-B-1, model preprocessing): start at ``d = 10 m`` at
rest with ``u = 0``; inputs are a unit step, a 0.5 Hz unit pulse train and a 0.5 Hz unit sine of ``u_c``.
The plants are stepped with ``dt = 0.05 s``, much shorter than the 2 s signal period,
so ``u_c`` is sampled finely enough to follow the signal. The exact plant is drawn as
a thin reference line.

Deviation, documented in ``docs/plant.md``: the paper says the drifter ascends "under
the action of periodic signals ... because Q_P > Q_V". That holds for zero-mean
inputs (the sine, and a bipolar +-1 square wave, added here as a fourth column): the
valve lags on the way up while the fast pump keeps up on the way down, so the mean of
``u`` is negative. A 0/1 unit pulse train has mean 0.5 and the drifter dives, more
slowly than with the step; we plot what the model does.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from drifter.controllers.open_loop import OpenLoop
from drifter.io import atomic_write
from drifter.model import sigmoid
from drifter.params import DrifterParams
from drifter.physics import SIGMOID_STEEPNESS
from drifter.plant import make_plant
from drifter.progress import Progress, report
from drifter.report import save_figure
from drifter.runs import RunSpec, execute

__all__ = [
    "SIGNALS",
    "make_model_figures",
    "open_loop_responses",
    "save_fig4",
    "save_fig5",
    "sigmoid_curves",
]

FREQUENCY = 0.5  # Hz, the paper's pulse train and sine

SIGNALS: dict[str, Callable[[float], float]] = {
    "unit step": lambda t: 1.0,
    "unit pulse train 0.5 Hz": lambda t: 1.0 if (t * FREQUENCY) % 1.0 < 0.5 else 0.0,
    "square +-1 0.5 Hz": lambda t: 1.0 if (t * FREQUENCY) % 1.0 < 0.5 else -1.0,
    "unit sine 0.5 Hz": lambda t: math.sin(2.0 * math.pi * FREQUENCY * t),
}


def sigmoid_curves(
    ks_values: Sequence[float] = (1.0, 10.0, 100.0), x: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """``S(x)`` of eq. (14) for each ``ks`` next to ``sgn(x)`` (Fig. 4).

    Returns a dict with ``"x"``, ``"sgn"`` and ``"ks=<value>"`` arrays of equal length.
    """
    x = np.linspace(-1.0, 1.0, 2001) if x is None else np.asarray(x, dtype=float)
    curves = {"x": x, "sgn": np.sign(x)}
    for ks in ks_values:
        curves[f"ks={ks:g}"] = np.asarray(sigmoid(x, ks))
    return curves


def open_loop_responses(
    plants: Sequence[str] = ("sgn", "sigmoid", "exact"),
    signals: dict[str, Callable[[float], float]] | None = None,
    duration: float = 60.0,
    dt: float = 0.05,
    depth0: float = 10.0,
    params: DrifterParams | None = None,
    ks: float = SIGMOID_STEEPNESS,
    progress: Progress | None = None,
) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """Open-loop responses to each input signal, per plant (Fig. 5).

    ``u_c(t)`` is sampled at the start of each step of ``dt`` [s] and held (zero-order
    hold). Returns ``{(signal, plant): {"t", "u_c", "depth", "velocity", "actuator"}}``
    with ``N + 1`` samples (``u_c`` NaN on the last).
    """
    signals = SIGNALS if signals is None else signals
    params = params if params is not None else DrifterParams()
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    out: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    total = len(plants) * len(signals)
    for plant_name in plants:
        options = {"ks": ks} if plant_name == "sigmoid" else {}
        plant = make_plant(plant_name, params, **options)
        for signal_name, signal in signals.items():
            report(progress, "Fig. 5 responses", len(out), total)
            inputs = OpenLoop(params, lambda time, x, signal=signal: signal(time), dt)
            res = execute(RunSpec(inputs, 0.0, duration, params, x0=(depth0, 0.0, 0.0), dt=dt, plant=plant))
            out[(signal_name, plant_name)] = {
                "t": t,
                "u_c": np.asarray(res.u_c),
                "depth": np.asarray(res.depth),
                "velocity": np.asarray(res.velocity),
                "actuator": np.asarray(res.actuator),
            }
    report(progress, "Fig. 5 responses", total, total)
    return out


def save_fig4(out_dir: Path) -> list[Path]:
    """Write ``fig4_sigmoid.png`` and ``.csv``; return their paths."""
    import matplotlib.pyplot as plt

    curves = sigmoid_curves()
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "fig4_sigmoid.csv"
    _write_columns(csv_path, curves)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(curves["x"], curves["sgn"], "k", lw=2, label="sgn(x)")
    for name, values in curves.items():
        if name.startswith("ks="):
            ax.plot(curves["x"], values, label=f"S(x), {name.replace('ks', 'k_s')}")
    ax.set_xlabel("x")
    ax.set_ylabel("S(x)")
    ax.set_title("Fig. 4: S(x) = 2 / (1 + exp(-k_s x)) - 1 vs sgn(x)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    fig.tight_layout()
    return [save_figure(fig, out_dir / "fig4_sigmoid.png", dpi=120), csv_path]


def save_fig5(out_dir: Path, progress: Progress | None = None, **options: float) -> list[Path]:
    """Write ``fig5_sgn_vs_sigmoid.png`` and ``.csv`` (options go to :func:`open_loop_responses`)."""
    import matplotlib.pyplot as plt

    responses = open_loop_responses(progress=progress, **options)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "fig5_sgn_vs_sigmoid.csv"
    _write_responses(csv_path, responses)
    signal_names = list(dict.fromkeys(s for s, _ in responses))
    styles = {"sgn": dict(color="C0", lw=1.6), "sigmoid": dict(color="C1", lw=1.2, ls="--"),
              "exact": dict(color="k", lw=0.7, ls=":")}
    fig, axes = plt.subplots(2, len(signal_names), figsize=(4 * len(signal_names), 6))
    axes = np.atleast_2d(axes).reshape(2, len(signal_names))
    for col, signal_name in enumerate(signal_names):
        top, bottom = axes[0, col], axes[1, col]
        for (s, plant_name), series in responses.items():
            if s != signal_name:
                continue
            label = "sigmoid (k_s = 100)" if plant_name == "sigmoid" else plant_name
            top.plot(series["t"], series["depth"], label=label, **styles.get(plant_name, {}))
            bottom.plot(series["t"], series["actuator"], label=label, **styles.get(plant_name, {}))
        first = responses[(signal_name, next(p for s, p in responses if s == signal_name))]
        bottom.step(first["t"], first["u_c"], where="post", color="0.6", lw=0.6, label="u_c")
        top.set_title(signal_name)
        top.invert_yaxis()
        top.set_ylabel("depth [m]")
        top.set_xlabel("time [s]")
        top.set_xlim(0, first["t"][-1])
        bottom.set_ylabel("actuator u [unit]")
        bottom.set_xlabel("time [s] (first 10 s: the 0.5 Hz switching)")
        bottom.set_xlim(0, min(10.0, first["t"][-1]))
        top.grid(alpha=0.3)
        bottom.grid(alpha=0.3)
    axes[0, 0].legend(fontsize="small")
    axes[1, 0].legend(fontsize="small", loc="lower right")
    fig.suptitle("Fig. 5: open-loop response from d = 10 m, sgn (eq. 8) vs sigmoid (eq. 15)")
    fig.tight_layout()
    return [save_figure(fig, out_dir / "fig5_sgn_vs_sigmoid.png"), csv_path]


def make_model_figures(out_dir: Path, params: DrifterParams | None = None,
                       progress: Progress | None = None) -> list[Path]:
    """Fig. 4 and Fig. 5 with their CSV data into ``out_dir``; returns the files written."""
    out_dir = Path(out_dir)
    return save_fig4(out_dir) + save_fig5(out_dir, progress=progress, params=params)


def _write_columns(path: Path, columns: dict[str, np.ndarray]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(list(columns))
    writer.writerows(zip(*(map(repr, map(float, c)) for c in columns.values()), strict=True))
    atomic_write(path, buffer.getvalue())


def _write_responses(path: Path, responses: dict[tuple[str, str], dict[str, np.ndarray]]) -> None:
    """Long format: one row per (signal, plant, sample)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["signal", "plant", "t", "u_c", "depth", "velocity", "actuator"])
    for (signal_name, plant_name), s in responses.items():
        for row in zip(s["t"], s["u_c"], s["depth"], s["velocity"], s["actuator"], strict=True):
            writer.writerow([signal_name, plant_name, *(repr(float(v)) for v in row)])
    atomic_write(path, buffer.getvalue())
