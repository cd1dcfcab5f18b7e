"""``drifter sensing-study``: control on what a drifter measures, against its goals.

Every run starts neutral at the surface (``x0 = [0, 0, neutral_offset]``) with the
neutral offset unknown to the pilot (its prior is 0), dives to ``r`` and holds there.
The sensors are :meth:`drifter.sensors.Sensors.default` (1 cm depth noise, 2 mm
resolution, 0.5 unit flow noise) unless a row says otherwise. Metrics (of the true depth):

- ``settling_5pct_s``: :func:`drifter.metrics.settling_time` in the 5 % band, beside
  ``T_5pct_s``, the physical limit (:mod:`drifter.limits`);
- ``overshoot_pct``; ``min_depth_m`` (0: it reached the surface);
- over the hold window (the last ``hold_window`` s): ``rmse_mm``, ``p95_mm`` (95th
  percentile of ``|d - r|``), ``starts_per_h``, ``energy_j_per_h``
  (:mod:`drifter.energy`).

Studies (each returns rows, one dict per line of a table): :func:`goal_runs` (the
ideal and the real actuator through the EKF pilot), :func:`controller_table` (every
controller with the EKF, with raw readings, and on the true state without noise),
:func:`ascents` (10 -> 2 m) and :func:`corner_ascents` (the same on plants 20 % off),
:func:`model_error_runs` (a plant 20 % off),
:func:`hold_tradeoff` (p95 error against starts per hour over the hold's settings),
:func:`timing` (estimator update and pilot overhead).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from drifter.estimators import make_estimator
from drifter.metrics import STEADY_WINDOW, hold_metrics, overshoot, settling_time, timing_statistics
from drifter.parallel import map_jobs
from drifter.params import MECHANICS, DrifterParams, corners
from drifter.pilot import DEFAULT_ESTIMATOR, make_pilot
from drifter.progress import Progress
from drifter.result import Result
from drifter.runs import Agent, RunSpec, execute
from drifter.sensors import Sensors

__all__ = [
    "BUDGETS",
    "LEARN_MECHANICS",
    "OFFSETS",
    "StudyRun",
    "ascents",
    "controller_table",
    "goal_runs",
    "budget_runs",
    "hold_tradeoff",
    "model_error_runs",
    "corner_ascents",
    "OTHER_DRIFTERS",
    "other_drifters",
    "run",
    "timing",
]

# Neutral offsets of the studied drifters [unit]: unknown to the pilot (prior 0).
OFFSETS = (5.0, 30.0, 60.0)
REAL_ACTUATOR = {"pump_min_on": 0.2, "valve_min_on": 0.05}


@dataclass(frozen=True)
class StudyRun:
    """One run of the study: a view of a :class:`drifter.runs.RunSpec` (:meth:`run_spec`).

    Attributes
    ----------
    controller : str
        A registered controller name.
    r : float
        Setpoint [m].
    truth : DrifterParams
        The simulated drifter (its ``neutral_offset`` unknown to the pilot).
    known : DrifterParams
        The drifter as the pilot knows it.
    estimator : str or None
        The pilot's (the default pilot's by default, :data:`drifter.pilot.DEFAULT_ESTIMATOR`),
        ``"ekf"``, ``"kf"``, ``"raw"``; ``None``: the controller on the true state, no noise.
    hold : bool or dict
        The pilot's hold (:func:`drifter.make_pilot`).
    estimator_options : dict
        Options of the estimator (its defaults otherwise).
    controller_options : dict
        Options of the controller (over its ``pilot_defaults``).
    sensors : Sensors
    d0 : float
        Start depth [m] (at rest, neutral).
    duration, hold_window : float
        Run length and the final window the hold is measured over [s].
    """

    controller: str
    r: float
    truth: DrifterParams
    known: DrifterParams = field(default_factory=DrifterParams)
    estimator: str | None = DEFAULT_ESTIMATOR
    hold: bool | dict = True
    estimator_options: dict = field(default_factory=dict)
    controller_options: dict = field(default_factory=dict)
    sensors: Sensors = field(default_factory=Sensors.default)
    d0: float = 0.0
    duration: float = 1800.0
    hold_window: float = 1200.0

    def run_spec(self) -> RunSpec:
        """The run: on the true state, the controller knows the drifter and its offset (both
        taken as 0); through the pilot, the offset is unknown to it."""
        if self.estimator is None:
            truth = self.truth.replace(neutral_offset=0.0)
            return RunSpec(Agent(self.controller, self.controller_options), self.r, self.duration, truth,
                           self.known.replace(neutral_offset=0.0), x0=(self.d0, 0.0, 0.0))
        pilot = {"estimator": self.estimator, "hold": self.hold, "estimator_options": self.estimator_options}
        return RunSpec(Agent(self.controller, self.controller_options, pilot), self.r, self.duration,
                       self.truth, self.known, self.sensors,
                       x0=(self.d0, 0.0, self.truth.neutral_point(self.d0)))


def simulate_spec(spec: StudyRun) -> Result:
    """The run of ``spec``."""
    return execute(spec.run_spec())


def run(spec: StudyRun) -> dict[str, Any]:
    """The metrics of one run (see the module docstring)."""
    res = simulate_spec(spec)
    t, d = res.t, res.depth
    hold = hold_metrics(res, t >= t[-1] - spec.hold_window, spec.truth)
    return {
        "controller": spec.controller, "estimator": spec.estimator or "true state", "r_m": spec.r,
        "offset": spec.truth.neutral_offset,
        "settling_5pct_s": settling_time(t, d, spec.r, 0.05, spec.d0, hold=STEADY_WINDOW),
        "overshoot_pct": overshoot(d, spec.r, spec.d0),
        "min_depth_m": float(d[1:].min()),
        "rmse_mm": 1e3 * hold["rmse_m"],
        "p95_mm": 1e3 * hold["p95_m"],
        "starts_per_h": hold["starts_per_h"],
        "energy_j_per_h": hold["energy_j_per_h"],
        "endurance_h": hold["endurance_h"],
        "solver_failures": res.meta["solver_failures"],
    }


def _limit(r: float, params: DrifterParams) -> float:
    from drifter.limits import minimum_time

    return minimum_time(r, 0.05, params.replace(neutral_offset=0.0)).T


def goal_runs(setpoints: Sequence[float] = (3.0, 10.0), offsets: Sequence[float] = OFFSETS,
              controllers: Sequence[str] = ("rate-mpc", "mccmpc"), seeds: Sequence[int] = (0,),
              progress: Progress | None = None) -> list[dict[str, Any]]:
    """The ideal actuator (minimum on-times 0) and the real one (rate-mpc), through the EKF pilot.

    Real: the pilot's params say ``pump_min_on = 0.2 s``, ``valve_min_on = 0.05 s``; the
    plant's are 25 % longer.
    """
    base = DrifterParams()
    real_known = base.replace(**REAL_ACTUATOR)
    specs = []
    for r, b, seed in itertools.product(setpoints, offsets, seeds):
        sensors = Sensors.default(seed)
        for name in controllers:
            specs.append(StudyRun(name, r, _plant_of(base, b), sensors=sensors))
        specs.append(StudyRun("rate-mpc", r, _plant_of(real_known, b), real_known, sensors=sensors))
    rows = map_jobs(run, specs, progress=progress, task="goal runs")
    limits = {r: _limit(r, base) for r in setpoints}
    for spec, row in zip(specs, rows, strict=True):
        row["actuator"] = "real" if spec.known.pump_min_on > 0 else "ideal"
        row["seed"] = spec.sensors.seed
        row["T_5pct_s"] = limits[spec.r]
        row["settling_margin_s"] = row["settling_5pct_s"] - limits[spec.r]
    return rows


def controller_table(setpoints: Sequence[float] = (3.0, 10.0), offset: float = 30.0,
                     controllers: Sequence[str] | None = None,
                     progress: Progress | None = None) -> list[dict[str, Any]]:
    """Every controller through the EKF pilot, on raw readings, and on the true state without noise."""
    from drifter.controllers import controller_names

    names = controllers or [n for n in controller_names() if n != "rate-nlp"]
    truth = DrifterParams(neutral_offset=offset)
    specs = [StudyRun(name, r, truth, estimator=est, hold=est != "raw")
             for r in setpoints for name in names for est in ("ekf", "raw", None)]
    return map_jobs(run, specs, progress=progress, task="controller table")


def ascents(controllers: Sequence[str] | None = None, offset: float = 30.0, seeds: Sequence[int] = (0, 1),
            progress: Progress | None = None) -> list[dict[str, Any]]:
    """A noisy 10 -> 2 m ascent through the EKF pilot, after a 300 s hold at 10 m to learn the offset."""
    from drifter.controllers import controller_names

    names = controllers or [n for n in controller_names() if n != "rate-nlp"]
    truth = DrifterParams(neutral_offset=offset)
    specs = [StudyRun(name, 2.0, truth, sensors=Sensors.default(seed), d0=10.0, duration=600.0,
                     hold_window=300.0) for name in names for seed in seeds]
    return map_jobs(run, specs, progress=progress, task="ascents")


def corner_ascents(spread: float = 0.2, controllers: Sequence[str] = ("rate-mpc", "mccmpc"),
                   offset: float = 30.0, seed: int = 0,
                   progress: Progress | None = None) -> list[dict[str, Any]]:
    """The noisy 10 -> 2 m ascent of :func:`ascents` through the default pilot, on plants with
    ``k``, ``k_uF``, ``k_p``, ``k_pq`` each ``1 +- spread`` off the pilot's params."""
    base = DrifterParams()
    specs = [StudyRun(name, 2.0, base.scaled(factors).replace(neutral_offset=offset),
                      sensors=Sensors.default(seed), d0=10.0, duration=600.0, hold_window=300.0)
             for name in controllers for factors in corners(spread)]
    rows = map_jobs(run, specs, progress=progress, task="ascents off the datasheet")
    for spec, row in zip(specs, rows, strict=True):
        row.update({f"{k}_factor": getattr(spec.truth, k) / getattr(base, k) for k in MECHANICS})
    return rows


# A pilot that learns its drifter's mechanics: the EKF carries the gain and the drag as
# states, and rate-mpc adapts its device rates and mechanics on line.
LEARN_MECHANICS = ({"estimate_mechanics": True}, {"adapt_mechanics": True})


def model_error_runs(spread: float = 0.2, r: float = 10.0, offset: float = 30.0,
                     learn: Sequence[bool] = (False, True),
                     progress: Progress | None = None) -> list[dict[str, Any]]:
    """rate-mpc through the EKF pilot on plants with k, k_uF, k_p, k_pq each ``1 +- spread`` off.

    Each corner is run by the default pilot (``learn`` False) and by one that learns the
    mechanics (:data:`LEARN_MECHANICS`, ``learn`` True).
    """
    base = DrifterParams()
    specs = []
    for learning, factors in itertools.product(learn, corners(spread)):
        truth = base.scaled(factors).replace(neutral_offset=offset)
        est, ctrl = LEARN_MECHANICS if learning else ({}, {})
        specs.append(StudyRun("rate-mpc", r, truth, estimator_options=est, controller_options=ctrl))
    rows = map_jobs(run, specs, progress=progress, task="model error")
    for spec, row in zip(specs, rows, strict=True):
        row.update({f"{k}_factor": getattr(spec.truth, k) / getattr(base, k) for k in MECHANICS})
        row["learns_mechanics"] = bool(spec.controller_options)
    return rows


# Drifters other than the paper's, as factors of its parameters: a unit of actuator that moves
# the drifter a quarter, half or twice as much (the buoyancy gain k_uF, or the mass m).
OTHER_DRIFTERS = {"paper's": {}, "k_uF x 0.25": {"k_uF": 0.25}, "k_uF x 0.5": {"k_uF": 0.5},
                  "k_uF x 2": {"k_uF": 2.0}, "m x 2": {"m": 2.0}, "m x 0.5": {"m": 0.5}}
# Slower devices: the paper's drifter with real actuators whose documented minimum on-times
# are REAL_ACTUATOR's times these factors (the plant's 25 % longer, as in the goal runs).
OTHER_DEVICES = {"real actuators": 1.0, "real, on-times x 2": 2.0, "real, on-times x 5": 5.0}


def other_drifters(drifters: Mapping[str, Mapping[str, float]] = OTHER_DRIFTERS,
                   setpoints: Sequence[float] = (3.0, 10.0), offset: float = 30.0,
                   devices: Mapping[str, float] = OTHER_DEVICES,
                   progress: Progress | None = None) -> list[dict[str, Any]]:
    """rate-mpc through the default pilot of each of ``drifters`` (factors of the paper's
    parameters, an ideal actuator) and of the paper's drifter with each of ``devices`` (real
    actuators, :data:`OTHER_DEVICES`), the pilot knowing its drifter but not its neutral
    offset (nor that the devices' on-times are 25 % longer than documented)."""
    base = DrifterParams()
    known = {name: base.scaled(dict(factors)) for name, factors in drifters.items()}
    known.update({name: base.replace(**{k: f * v for k, v in REAL_ACTUATOR.items()})
                  for name, f in devices.items()})
    cases = [(name, params, r) for (name, params), r in itertools.product(known.items(), setpoints)]
    specs = [StudyRun("rate-mpc", r, _plant_of(params, offset), params) for _, params, r in cases]
    rows = map_jobs(run, specs, progress=progress, task="other drifters")
    return [{"drifter": name, **row} for (name, _, _), row in zip(cases, rows, strict=True)]


def _plant_of(known: DrifterParams, offset: float) -> DrifterParams:
    """The drifter the pilot knows as ``known``, with a neutral offset and on-times 25 % longer."""
    return known.replace(neutral_offset=offset, **{k: 1.25 * getattr(known, k) for k in REAL_ACTUATOR})


def hold_tradeoff(r: float = 10.0, offset: float = 30.0, real: bool = True,
                  bands: Sequence[float] = (0.004, 0.008, 0.015, 0.025, 0.04),
                  progress: Progress | None = None) -> list[dict[str, Any]]:
    """p95 error against starts per hour over the hold planner's fixed ``band`` (rate-mpc, EKF)."""
    base = DrifterParams()
    known = base.replace(**REAL_ACTUATOR) if real else base
    truth = _plant_of(known, offset)
    specs = [StudyRun("rate-mpc", r, truth, known, hold={"band": band, "band_min": band, "band_max": band})
             for band in bands]
    rows = map_jobs(run, specs, progress=progress, task="hold trade-off")
    for spec, row in zip(specs, rows, strict=True):
        row.update({"band_mm": 1e3 * spec.hold["band"], "actuator": "real" if real else "ideal"})
    return sorted(rows, key=lambda row: row["starts_per_h"])


# Starts budgets [1/h] of the budget goals, and what each must give (real actuators, still water).
BUDGETS = {20.0: ("p95_mm", 40.0), 120.0: ("p95_mm", 12.0)}


def budget_runs(budgets: Sequence[float] = tuple(BUDGETS), r: float = 10.0, offset: float = 30.0,
                seeds: Sequence[int] = (0,), progress: Progress | None = None) -> list[dict[str, Any]]:
    """The real actuator's hold under a starts budget (:func:`drifter.make_pilot` ``starts_per_hour``),
    on each of the sensors' noise draws ``seeds``.

    Runs of 2 h, measured over the second hour (the band adapts during the first).
    """
    known = DrifterParams().replace(**REAL_ACTUATOR)
    specs = [StudyRun("rate-mpc", r, _plant_of(known, offset), known, hold={"starts_per_hour": budget},
                      sensors=Sensors.default(seed), duration=7200.0, hold_window=3600.0)
             for budget, seed in itertools.product(budgets, seeds)]
    rows = map_jobs(run, specs, progress=progress, task="budgets")
    for spec, row in zip(specs, rows, strict=True):
        row["budget_per_h"] = spec.hold["starts_per_hour"]
        row["seed"] = spec.sensors.seed
    return rows


def timing(steps: int = 600, controller: str = "rate-mpc") -> list[dict[str, Any]]:
    """Median and p99 wall time [ms] of an estimator update and of a pilot step vs its controller's."""
    truth = DrifterParams(neutral_offset=30.0)
    rows = []
    for est in (DEFAULT_ESTIMATOR, "ekf", "kf"):
        pilot = make_pilot(controller, DrifterParams(), est, hold=False)
        inner, estimator = pilot.controller, pilot.estimator
        times = {"estimator": [], "controller": [], "pilot": []}
        spec = StudyRun(controller, 10.0, truth, estimator=est, hold=False, duration=float(steps))
        res = simulate_spec(replace(spec))
        readings = list(zip(res.t[:-1], res.depth_reading[:-1], res.actuator_reading[:-1], res.u_c[:-1],
                            strict=True))
        pilot.reset()
        for t, depth, act, _ in readings:
            t0 = time.perf_counter()
            pilot.step(t, depth, act, 10.0)
            times["pilot"].append(time.perf_counter() - t0)
        estimator.reset()
        held = readings[0][2]
        for t, depth, act, u_c in readings:
            t0 = time.perf_counter()
            x_hat = estimator.update(t, depth, act, held)
            times["estimator"].append(time.perf_counter() - t0)
            t1 = time.perf_counter()
            inner.step(t, x_hat, 10.0)
            times["controller"].append(time.perf_counter() - t1)
            held = u_c
        row = {"estimator": est}
        for key, values in times.items():
            stats = timing_statistics(values)
            row[f"{key}_median_ms"], row[f"{key}_p99_ms"] = 1e3 * stats["median_s"], 1e3 * stats["p99_s"]
        row["pilot_overhead_ms"] = row["pilot_median_ms"] - row["controller_median_ms"]
        rows.append(row)
    return rows


def estimator_settings() -> dict[str, Any]:
    """The default pilot's estimator's options (printed with the study)."""
    return make_estimator(DEFAULT_ESTIMATOR).settings()


def _judged(goal: str, values: Sequence[float], limit: float) -> dict[str, Any]:
    """A goal's row: the worst of ``values`` (which judges it), their median, the runs that meet it."""
    worst = max(values) if values else math.nan
    return {"goal": goal, "worst": worst, "median": float(np.median(values)) if values else math.nan,
            "runs_met": f"{sum(v <= limit for v in values)}/{len(values)}", "met": bool(worst <= limit)}


def summary(goal: Sequence[dict[str, Any]], budgets: Sequence[dict[str, Any]] = ()) -> list[dict[str, Any]]:
    """The goals, judged on the goal runs (and the budget runs): one row per goal with the
    measured worst case (which judges it), the median, and how many runs meet it."""
    def rows(actuator: str, names: Sequence[str]) -> list[dict[str, Any]]:
        return [g for g in goal if g["actuator"] == actuator and g["controller"] in names]

    ideal, real = rows("ideal", ("rate-mpc", "mccmpc")), rows("real", ("rate-mpc",))
    out = []
    for label, sel, key, limit in (
        ("ideal: steady RMSE [mm] <= 3", ideal, "rmse_mm", 3.0),
        ("ideal: starts per hour <= 30", ideal, "starts_per_h", 30.0),
        ("ideal: 5 % settling - T*5% [s] <= 15", ideal, "settling_margin_s", 15.0),
        ("ideal: overshoot [%] <= 2", ideal, "overshoot_pct", 2.0),
        ("real: p95 |error| [mm] <= 25", real, "p95_mm", 25.0),
        ("real: starts per hour <= 40", real, "starts_per_h", 40.0),
    ):
        out.append(_judged(label, [row[key] for row in sel], limit))
    for budget in dict.fromkeys(row["budget_per_h"] for row in budgets):
        sel = [row for row in budgets if row["budget_per_h"] == budget]
        key, limit = BUDGETS.get(budget, ("p95_mm", math.inf))
        out.append(_judged(f"budget {budget:g}/h: {key} <= {limit:g}", [row[key] for row in sel], limit))
        out.append(_judged(f"budget {budget:g}/h: starts per hour <= {1.1 * budget:g}",
                           [row["starts_per_h"] for row in sel], 1.1 * budget))
    return out
