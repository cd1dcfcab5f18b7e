"""The paper's validation protocol: dives from rest at the surface to r, at 1 Hz.

One function runs a dive; one runs the table of dives over controllers and setpoints
(both cores, deterministic); one adds the paper's numbers beside ours.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from drifter.metrics import summarize
from drifter.parallel import map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress
from drifter.result import Result
from drifter.runs import Agent, RunSpec, execute
from drifter.sensors import Sensors

__all__ = ["DiveProtocol", "dive", "dive_job", "dive_jobs", "dive_table", "run_dives", "with_paper"]


@dataclass(frozen=True)
class DiveProtocol:
    """How a validation dive is run and scored.

    Attributes
    ----------
    duration : float
        Simulated time [s] from rest at the surface (x0 = [0, 0, 0]): long enough for
        PID, the slowest, to settle and hold a steady window before the end (a settling
        time counts only then, :func:`drifter.metrics.settling_time`).
    dt : float
        Sample time [s] (paper: 1 Hz).
    window : float
        Steady-state window [s] at the end of the run for RMSE and peak-to-peak.
    plant : str
        Plant variant the dive runs on.
    sensors : Sensors or None
        ``None``: the controller is given the true state (the paper's setting); otherwise
        it runs in drifter's pilot (:func:`drifter.make_pilot`) on these sensors' readings.
    estimator : str
        The pilot's estimator, with ``sensors``.
    hold : bool
        The pilot's hold (few starts once settled), with ``sensors``.
    """

    duration: float = 2000.0
    dt: float = 1.0
    window: float = 200.0
    plant: str = "exact"
    sensors: Sensors | None = None
    estimator: str = "ekf"
    hold: bool = False

    def run_spec(self, controller: str, r: float, params: DrifterParams,
                 options: dict[str, Any] | None = None) -> RunSpec:
        """The dive of ``controller`` to ``r`` [m] on ``params`` (known to it), from ``x0 = [0, 0, 0]``.

        With sensors the controller, with its own defaults (as the paper tuned it), runs in
        the pilot over the readings.
        """
        pilot = None if self.sensors is None else {"estimator": self.estimator, "hold": self.hold}
        agent = Agent(controller, options or {}, pilot, pilot_defaults=False)
        return RunSpec(agent, r, self.duration, params, sensors=self.sensors, x0=(0.0, 0.0, 0.0), dt=self.dt,
                       plant=self.plant)


def dive(
    controller: str,
    r: float,
    params: DrifterParams | None = None,
    protocol: DiveProtocol = DiveProtocol(),
    options: dict[str, Any] | None = None,
) -> tuple[Result, dict[str, float]]:
    """One dive of ``controller`` (a registered name) to ``r`` [m]: the run and its metrics."""
    result = execute(protocol.run_spec(controller, r, params or DrifterParams(), options))
    return result, summarize(result, r, window=protocol.window)


def dive_job(job: tuple[str, float, DrifterParams, DiveProtocol, dict | None]) -> tuple[dict, Result]:
    """One job of :func:`dive_jobs`: its (metrics row, Result)."""
    controller, r, params, protocol, options = job
    result, metrics = dive(controller, r, params, protocol, options)
    return {"controller": controller, "r_m": r, **metrics}, result


def run_dives(
    controllers: Sequence[str],
    setpoints: Sequence[float],
    params: DrifterParams | None = None,
    protocol: DiveProtocol = DiveProtocol(),
    options: dict[str, dict[str, Any]] | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> list[tuple[dict[str, Any], Result]]:
    """Every (controller, setpoint) dive in input order, on all cores: (metrics row, Result) pairs.

    ``options`` maps a controller name to its ``make_controller`` options.
    """
    return map_jobs(dive_job, dive_jobs(controllers, setpoints, params, protocol, options), workers, progress,
                    "dives")


def dive_jobs(controllers: Sequence[str], setpoints: Sequence[float], params: DrifterParams | None = None,
              protocol: DiveProtocol = DiveProtocol(),
              options: dict[str, dict[str, Any]] | None = None) -> list[tuple[Any, ...]]:
    """The jobs of :func:`run_dives` (same arguments) for :func:`dive_job`, to run beside other jobs."""
    params = params or DrifterParams()
    options = options or {}
    return [(c, float(r), params, protocol, options.get(c)) for c in controllers for r in setpoints]


def dive_table(*args: Any, **kwargs: Any) -> list[dict[str, Any]]:
    """Metrics rows of :func:`run_dives` (same arguments), without the time series."""
    return [row for row, _ in run_dives(*args, **kwargs)]


def with_paper(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Add the paper's Table 1 RMSE and settling time (and our/paper ratios) where it has them."""
    from drifter.experiments.paper import PAPER_RMSE, PAPER_SETTLING

    out = []
    for row in rows:
        r, name = int(row["r_m"]), row["controller"]
        row = dict(row)
        if float(row["r_m"]) == r and name in PAPER_SETTLING.get(r, {}):
            row["paper_settling_s"] = PAPER_SETTLING[r][name]
            row["paper_rmse_m"] = PAPER_RMSE[r][name]
            row["settling_ratio"] = row["settling_2pct_s"] / PAPER_SETTLING[r][name]
            row["rmse_ratio"] = row["steady_rmse_m"] / PAPER_RMSE[r][name]
        out.append(row)
    return out
