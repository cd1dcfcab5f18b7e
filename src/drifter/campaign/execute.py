"""What a worker does: one run of a campaign, and a batch of them.

A run's row holds its configuration (``run_id``, ``controller``, ``setpoint``, ``seed``,
``scenario`` in a campaign with scenarios, the drawn parameters as ``param_<name>``),
every metric of :data:`METRICS`, ``status``
(``"ok"`` or ``"error"``), ``message`` (the error, ``""`` when ok), ``wall_s`` (the
run's wall-clock time [s]) and ``drifter_version``. A run that raises is a row with its
error and no metrics, never a lost batch.

A scenario run's metrics are those of its hold (:func:`drifter.missions.scenario.hold_metrics`,
over the samples ``settle`` s into their mission segment): ``steady_rmse_m``,
``steady_p95_m``, ``starts_per_h`` and ``surfaced`` are the hold's, ``energy_j`` and
``rmse_m`` (against the mission's setpoint) the whole run's; the dive metrics (settling,
rise, overshoot, peak-to-peak, switches, travel) are null.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drifter._version import __version__
from drifter.campaign.spec import CampaignSpec, Run
from drifter.controllers.base import SolverFailureWarning
from drifter.energy import actuator_energy
from drifter.metrics import summarize
from drifter.missions.scenario import hold_mask, hold_metrics
from drifter.result import Result
from drifter.runs import execute

__all__ = ["DEFINITIONS", "METRICS", "Batch", "BatchResult", "batch_size", "batches", "metrics_of",
           "run_batch", "run_one", "scenario_metrics_of", "simulate_run"]

# Every metric column with its unit; the first ones are drifter.metrics.summarize's.
METRICS = {
    "settling_2pct_s": "s", "settling_5pct_s": "s", "rise_time_s": "s", "overshoot_pct": "%",
    "steady_rmse_m": "m", "steady_p2p_m": "m", "steady_p95_m": "m", "switches": "count",
    "travel_unit": "unit", "starts_per_h": "1/h", "energy_j": "J", "surfaced": "bool",
    "rmse_m": "m", "solver_failures": "count",
}
# The metrics that summarize does not give, with their definitions.
DEFINITIONS = {
    "rmse_m": "sqrt(mean((d - r)^2)) over the whole run, transient included",
    "solver_failures": "controller steps whose solver failed (the step held the actuator)",
}


@dataclass(frozen=True)
class Batch:
    """Runs a worker does in one go; ``series`` asks for their time series too."""

    spec: CampaignSpec
    runs: tuple[Run, ...]
    series: bool = False


@dataclass
class BatchResult:
    """The rows of a batch, in its order, and the series of its ok runs (when asked for)."""

    rows: list[dict[str, Any]]
    series: dict[str, dict[str, np.ndarray]]


def simulate_run(spec: CampaignSpec, run: Run) -> Result:
    """The closed-loop run of ``run``: its controller on the drifter, sensors and sea of its seed.

    A scenario's sensors and sea are reseeded by the run's seed (:func:`drifter.seeding.seed_run`).
    """
    return execute(spec.run_spec(run))


def metrics_of(result: Result, setpoint: float, window: float) -> dict[str, Any]:
    """Every metric of :data:`METRICS` of a dive to ``setpoint`` [m]."""
    metrics: dict[str, Any] = summarize(result, setpoint, window=window)
    metrics["rmse_m"] = float(np.sqrt(np.mean((result.depth - setpoint) ** 2)))
    metrics["solver_failures"] = int(result.meta["solver_failures"])
    return metrics


def scenario_metrics_of(result: Result, spec: CampaignSpec, run: Run) -> dict[str, Any]:
    """Every metric of :data:`METRICS` of a scenario run (see the module docstring)."""
    scenario = spec.scenario(run.scenario)
    truth = scenario.truth(spec.truth(run.seed))
    hold = hold_metrics(result, hold_mask(result, scenario), truth)
    metrics: dict[str, Any] = dict.fromkeys(METRICS)
    metrics.update(steady_rmse_m=hold["rmse_m"], steady_p95_m=hold["p95_m"],
                   starts_per_h=hold["starts_per_h"], surfaced=hold["surfaced"],
                   energy_j=actuator_energy(result, truth),
                   rmse_m=float(np.sqrt(np.mean((result.depth - result.setpoint) ** 2))),
                   solver_failures=int(result.meta["solver_failures"]))
    return metrics


def run_one(spec: CampaignSpec, run: Run) -> tuple[dict[str, Any], Result | None]:
    """The row of ``run`` and its Result (``None`` if it raised)."""
    start = time.perf_counter()
    row: dict[str, Any] = {"run_id": run.run_id, "controller": run.controller, "setpoint": run.setpoint,
                           "seed": run.seed}
    if spec.scenarios:  # the column of a campaign with scenarios (store.schema)
        row["scenario"] = run.scenario
    row.update({f"param_{k}": v for k, v in spec.draws(run.seed).items()})
    result = None
    try:
        with warnings.catch_warnings():
            # counted in solver_failures; a warning per run would flood the terminal
            warnings.simplefilter("ignore", SolverFailureWarning)
            result = simulate_run(spec, run)
            row.update(scenario_metrics_of(result, spec, run) if run.scenario
                       else metrics_of(result, run.setpoint, spec.settings.window))
        row.update(status="ok", message="")
    except Exception as exc:  # a failed run is a row with its error, never a lost batch
        result = None
        row.update({name: None for name in METRICS})
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    row.update(wall_s=time.perf_counter() - start, drifter_version=__version__)
    return row, result


def run_batch(batch: Batch) -> BatchResult:
    """Every run of ``batch``: its rows and, if asked, the series of the runs that ended ok."""
    rows, series = [], {}
    for run in batch.runs:
        row, result = run_one(batch.spec, run)
        rows.append(row)
        if batch.series and result is not None:
            series[run.run_id] = result.series
    return BatchResult(rows, series)


def batches(spec: CampaignSpec, runs: Sequence[Run], size: int, series: bool) -> list[Batch]:
    """``runs`` cut into batches of ``size`` (the last one shorter)."""
    return [Batch(spec, tuple(runs[i:i + size]), series) for i in range(0, len(runs), size)]


def batch_size(pending: int, workers: int, limit: int = 32) -> int:
    """Runs per batch: about eight batches a worker, at most ``limit`` runs (a kill loses the
    batches in flight; each batch is one committed file)."""
    return max(1, min(limit, math.ceil(pending / (8 * max(1, workers)))))
