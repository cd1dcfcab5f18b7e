"""The closed loop: a controller and a plant under a zero-order hold, and its Result.

At each sample ``t_k = k dt`` the controller gets the state ``x_k`` and the setpoint
``r(t_k)``, returns ``u_c``, and the plant holds ``u_c`` over ``[t_k, t_k + dt)``.
The simulator knows nothing of any controller's internals.
"""

from __future__ import annotations

import csv
import math
import sys
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from drifter import __version__
from drifter.controllers.base import Controller
from drifter.params import DrifterParams
from drifter.plant import Plant, make_plant
from drifter.report import tomlable

__all__ = ["Result", "Setpoint", "as_setpoint", "simulate"]

Setpoint = float | Callable[[float], float] | Sequence[tuple[float, float]]

# Columns of a saved result: states at every sample, and what happened over the
# interval that starts there (NaN on the final row, which starts no interval).
STATE_COLUMNS = ("t", "setpoint", "depth", "velocity", "actuator")
INTERVAL_COLUMNS = ("u_c", "pump_time", "valve_time", "travel", "switches", "mode")


def as_setpoint(setpoint: Setpoint) -> Callable[[float], float]:
    """A setpoint as a function of time [s] -> depth [m].

    Accepts a number (constant), a callable, or a sequence of ``(t_start, depth)`` pairs:
    a piecewise-constant profile, each depth held from its ``t_start`` on (the first
    ``t_start`` must be 0).
    """
    if callable(setpoint):
        return setpoint
    if isinstance(setpoint, (int, float)):
        value = float(setpoint)
        _check_depth(value)
        return lambda t: value
    steps = [(float(t0), float(r)) for t0, r in setpoint]
    if not steps or steps[0][0] != 0.0:
        raise ValueError("a setpoint profile is a list of (t_start, depth) pairs starting at t=0")
    times = np.array([t0 for t0, _ in steps])
    if np.any(np.diff(times) <= 0):
        raise ValueError("setpoint profile times must be strictly increasing")
    depths = np.array([r for _, r in steps])
    for r in depths:
        _check_depth(r)
    return lambda t: float(depths[np.searchsorted(times, t, side="right") - 1])


def _check_depth(r: float) -> None:
    if not math.isfinite(r) or r < 0:
        raise ValueError(f"depth setpoint must be finite and >= 0 m (positive down), got {r!r}")


@dataclass
class Result:
    """A closed-loop run: time series at the samples plus metadata.

    Arrays have length ``N + 1`` (samples ``t_0 .. t_N``). Interval quantities
    (``u_c``, ``pump_time`` [s], ``valve_time`` [s], ``travel`` [unit], ``switches``
    (pump/valve reversals), ``mode`` (+1 valve, -1 pump, 0 idle, the last device active))
    describe ``[t_k, t_{k+1})`` and are NaN at ``k = N``.
    """

    series: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["series"][name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def x(self) -> np.ndarray:
        """States, shape (N + 1, 3): depth m, velocity m/s, actuator unit."""
        return np.column_stack([self.depth, self.velocity, self.actuator])

    # -- persistence -------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write ``path.csv`` (the series) and ``path.toml`` (params, options, version).

        Files are written to a temporary name and renamed, so an interrupted save never
        leaves a truncated result behind.
        """
        base = Path(path).with_suffix("")
        base.parent.mkdir(parents=True, exist_ok=True)
        columns = STATE_COLUMNS + INTERVAL_COLUMNS
        rows = np.column_stack([self.series[c] for c in columns])
        _atomic_write(base.with_suffix(".csv"), _csv_text(columns, rows))
        _atomic_write(base.with_suffix(".toml"), tomli_w.dumps(tomlable(self.meta)))
        return base.with_suffix(".csv")

    @classmethod
    def load(cls, path: str | Path) -> Result:
        base = Path(path).with_suffix("")
        data = np.genfromtxt(base.with_suffix(".csv"), delimiter=",", names=True)
        series = {name: np.asarray(data[name], dtype=float) for name in data.dtype.names}
        meta_path = base.with_suffix(".toml")
        meta = tomllib.loads(meta_path.read_text()) if meta_path.exists() else {}
        return cls(series, meta)

    # -- plotting ----------------------------------------------------------------------

    def plot(self, ax: Any = None, label: str | None = None) -> Any:
        """Plot depth and setpoint; with a sequence of 3 axes also actuator and activity.

        Returns the axes used.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
        axes = list(np.atleast_1d(ax))
        label = label or self.meta.get("controller", {}).get("name", "depth")
        axes[0].plot(self.t, self.depth, label=label)
        axes[0].step(self.t, self.setpoint, "k--", where="post", lw=0.8, label="setpoint")
        axes[0].set_ylabel("depth [m]")
        if not axes[0].yaxis_inverted():
            axes[0].invert_yaxis()
        axes[0].legend(loc="best", fontsize="small")
        if len(axes) > 1:
            axes[1].plot(self.t, self.actuator, label="actuator u")
            axes[1].step(self.t, self.u_c, where="post", lw=0.8, label="target u_c")
            axes[1].set_ylabel("actuator [unit]")
            axes[1].legend(loc="best", fontsize="small")
        if len(axes) > 2:
            dt = np.diff(self.t, append=np.nan)
            axes[2].step(self.t, self.valve_time / dt, where="post", label="valve open")
            axes[2].step(self.t, -self.pump_time / dt, where="post", label="pump on (neg.)")
            axes[2].set_ylabel("duty per sample")
            axes[2].set_ylim(-1.1, 1.1)
            axes[2].legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("time [s]")
        return ax


def simulate(
    controller: Controller,
    setpoint: Setpoint,
    duration: float,
    params: DrifterParams | None = None,
    x0: Sequence[float] | None = None,
    dt: float = 1.0,
    plant: Plant | str | None = None,
    progress: bool = False,
) -> Result:
    """Run the closed loop for ``duration`` s from ``x0`` under a zero-order hold.

    Parameters
    ----------
    controller : Controller
        Anything with ``reset()`` and ``step(t, x, r) -> u_c``; it is reset first.
    setpoint : float, callable or sequence of (t_start, depth)
        Depth setpoint [m], see :func:`as_setpoint`.
    duration : float
        Simulated time [s]; ``round(duration / dt)`` samples.
    params : DrifterParams, optional
        The plant's truth (paper values by default). Ignored when ``plant`` is an object.
    x0 : sequence of 3 floats, optional
        Initial ``[depth m, velocity m/s, actuator unit]``; default at rest at the
        surface with neutral actuator, ``[0, 0, 0]``.
    dt : float
        Sample time [s].
    plant : Plant or str, optional
        A plant object, or a name for :func:`drifter.plant.make_plant` (default "exact").
    progress : bool
        Print a progress line to stderr.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"sample time dt must be a positive finite number, got {dt!r}")
    if not (math.isfinite(duration) and duration >= dt):
        raise ValueError(f"duration must be finite and >= dt ({dt} s), got {duration!r}")
    params = params if params is not None else DrifterParams()
    if plant is None or isinstance(plant, str):
        plant = make_plant(plant or "exact", params)
    x = np.array([0.0, 0.0, 0.0] if x0 is None else x0, dtype=float)
    if x.shape != (3,) or not np.all(np.isfinite(x)) or x[0] < 0:
        raise ValueError(f"x0 must be 3 finite numbers with depth >= 0, got {x.tolist()}")
    reference = as_setpoint(setpoint)
    n = int(round(duration / dt))
    out = {c: np.full(n + 1, np.nan) for c in STATE_COLUMNS + INTERVAL_COLUMNS}
    controller.reset()
    active = 0  # last device that ran (+1 valve, -1 pump): a reversal is a switch
    for k in range(n + 1):
        t = k * dt
        r = reference(t)
        _check_depth(r)
        out["t"][k], out["setpoint"][k] = t, r
        out["depth"][k], out["velocity"][k], out["actuator"][k] = x
        if k == n:
            break
        u_c = controller.step(t, x, r)
        report = plant.advance(x, u_c, dt)
        switches = report.switches + (active * report.first_mode < 0)
        active = report.last_mode or active
        out["u_c"][k] = u_c
        out["pump_time"][k] = report.pump_time
        out["valve_time"][k] = report.valve_time
        out["travel"][k] = report.travel
        out["switches"][k] = switches
        out["mode"][k] = report.last_mode
        x = report.x
        if progress and (k % max(1, n // 20) == 0):
            print(f"\r  simulate {100 * k // n:3d} %", end="", file=sys.stderr, flush=True)
    if progress:
        print("\r  simulate 100 %", file=sys.stderr)
    meta = {
        "drifter_version": __version__,
        "dt": dt,
        "duration": n * dt,
        "x0": x0 if x0 is None else [float(v) for v in x0],
        "plant": {"name": plant.name, "params": plant.params.to_dict()},
        "controller": {
            "name": controller.name,
            "options": dict(getattr(controller, "options", {})),
            "params": controller.params.to_dict(),
        },
    }
    return Result(out, meta)


def _csv_text(columns: Sequence[str], rows: np.ndarray) -> str:
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([[repr(float(v)) for v in row] for row in rows])
    return buffer.getvalue()


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
