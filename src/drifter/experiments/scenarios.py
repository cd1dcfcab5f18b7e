"""``drifter scenario`` and ``drifter scenarios``: controllers in the seas of :mod:`~drifter.missions`.

Every controller runs through the on-board pilot (:func:`drifter.make_pilot`: the EKF
and the hold, their defaults) on the scenario's sensors, in its sea, on the drifter as
the scenario makes it (an unknown neutral offset, trapped air), knowing the user's
params. Hold metrics (:func:`~drifter.missions.scenario.hold_metrics`) are of the true
pressure depth (the ``pressure_depth`` series, :func:`measured_depth`: what the pressure
sensor reads before its noise; the depth itself except under surface waves) against the
setpoint over the samples at least ``settle`` s into their mission segment
(:func:`~drifter.missions.scenario.hold_mask`):

- ``p95_m`` (95th percentile of ``|d - r|``), ``rmse_m``, ``max_abs_m``;
- ``starts_per_h`` and ``energy_j_per_h`` over those samples (:mod:`drifter.energy`);
- ``surfaced`` (:func:`drifter.metrics.surfaced`): once deeper than 10 % of its setpoint
  (at most 1 m), the drifter came back to the surface while its setpoint was deeper than
  0.5 m (a mission's own 0 m segment does not count).

Pilots (:data:`PILOTS`, the presets of :data:`drifter.pilot.PRESETS`): ``"default"`` is
:func:`drifter.make_pilot`'s defaults (the bank of EKFs, ``"bank"``: one for still water, one
for turbulence and four for internal waves, the best-fitting one leading, under the hold planner); ``"still"``
its still-water EKF alone; ``"moving-water"`` carries the water's velocity in the EKF as an
Ornstein-Uhlenbeck state (:class:`~drifter.estimators.ekf.EKFOptions` ``water = "ou"``), so
the neutral point it reports carries the water's push, lets the controller hold (no
planner), and issues no move smaller than 1 unit
(``deadband``): one start per unit of push followed. ``"waves"`` carries internal waves in EKFs (``water =
"waves"`` with the isopycnals' heave, from four priors: the bank's ``"waves-drag"``,
``"waves-0"``, ``"waves-120"`` and ``"waves-240"``) and plans the hold's moves against the
forecast push of the one that fits, in a 3 cm band.

Reference lines (field platforms, for the tables and plots): UW-APL's muFloat holds about
+-0.2 m in calm and +-0.5 m in energetic water; ArduSub's depth-hold test demands +-0.3 m
under a 10 N push.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from drifter.metrics import measured_depth
from drifter.missions.scenario import Scenario, hold_mask, hold_metrics, load_scenario
from drifter.parallel import map_jobs
from drifter.params import DrifterParams
from drifter.pilot import PRESETS as PILOTS
from drifter.planner import PlannerOptions
from drifter.progress import Progress
from drifter.result import Result
from drifter.runs import Agent, RunSpec, execute

__all__ = ["PILOTS", "REFERENCES", "Passive", "ScenarioRun", "best_per_scenario", "hold_mask", "hold_metrics",
           "measured_depth", "passive_run", "run_scenario", "scenario_table", "simulate_run", "tradeoff"]

# Half-widths [m] of the depth bands field platforms hold (see the module docstring).
REFERENCES = {"muFloat calm": 0.2, "ArduSub test": 0.3, "muFloat energetic": 0.5}


@dataclass(frozen=True)
class ScenarioRun:
    """One controller in one scenario: what to run (picklable, for worker processes).

    Attributes
    ----------
    scenario : str
        A scenario name or TOML path (:func:`drifter.missions.scenario.load_scenario`).
    controller : str
        A controller name.
    params : DrifterParams
        The user's drifter (the pilot's knowledge).
    seed : int or None
        The run's seed: the scenario's sensors and its sea's random water models are
        reseeded on their streams of it, their own seeds the base
        (:func:`drifter.seeding.seed_run`). None: the scenario's own seeds, as they are.
    pilot : str or dict
        A name in :data:`PILOTS` (:func:`drifter.pilot.register_pilot_preset` adds one),
        or options of :func:`drifter.make_pilot` beyond the controller (``estimator``,
        ``hold``, ``follow``, ``deadband``, ``pilot_options``, controller options) and
        ``estimator_options`` (the estimator's).
    backend : str
        ``"python"``, or ``"c"``: the pilot as generated C (:attr:`drifter.runs.Agent.backend`).
    """

    scenario: str
    controller: str = "rate-mpc"
    params: DrifterParams = field(default_factory=DrifterParams)
    seed: int | None = None
    pilot: str | dict = "default"
    backend: str = "python"

    @property
    def pilot_options(self) -> dict[str, Any]:
        """The options of :func:`drifter.make_pilot`."""
        return dict(PILOTS[self.pilot] if isinstance(self.pilot, str) else self.pilot)

    @property
    def pilot_name(self) -> str:
        return self.pilot if isinstance(self.pilot, str) else "custom"

    def run_spec(self, scenario: Scenario | None = None) -> RunSpec:
        """The run: the pilot knowing the user's params, on the scenario's drifter, sensors and
        sea, through its mission from rest at the surface (neutral there)."""
        scenario = scenario or load_scenario(self.scenario)
        agent = Agent(self.controller, pilot=self.pilot_options, backend=self.backend)
        return RunSpec(agent, scenario.mission, scenario.duration, scenario.truth(self.params), self.params,
                       scenario.sensors, scenario.sea, seed=self.seed)


def simulate_run(run: ScenarioRun, progress: Progress | None = None) -> tuple[Result, Scenario]:
    """The run's result and its scenario."""
    scenario = load_scenario(run.scenario)
    return execute(run.run_spec(scenario), progress), scenario


@dataclass(frozen=True)
class Passive:
    """A drifter left alone: the actuator held at ``u`` [unit], never moved (a controller).

    Attributes
    ----------
    params : DrifterParams
    u : float
        The actuator's setting [unit].
    dt : float
        Sample time [s].
    """

    params: DrifterParams
    u: float
    dt: float = 1.0
    name: str = "passive"

    def reset(self) -> None:
        """Nothing to forget: a passive drifter keeps no state."""

    def step(self, t: float, x: Any, r: float) -> float:
        return self.u

    def settings(self) -> dict[str, Any]:
        return {"dt": self.dt, "u": self.u}


def passive_run(scenario: str | Scenario, params: DrifterParams | None = None,
                progress: Progress | None = None) -> tuple[Result, Scenario]:
    """The scenario's drifter left alone at its mission's first depth: the floor of a hold.

    It starts at the pressure depth of the mission's setpoint at ``t = 0``, moving with
    the water, its actuator at the drifter's true neutral point there (trapped air and
    hull at that pressure, the water's density) and never moved: what is left of its
    :func:`~drifter.missions.scenario.hold_metrics` is the water's doing and its own
    inertia and drag against it.
    Meant for missions that hold one depth.
    """
    scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    truth, sea = scenario.truth(params), scenario.sea
    setpoint = scenario.mission.setpoint(sea, 0.0, truth)
    target = setpoint(0.0)
    d0 = sea.depth_of_pressure(0.0, target)
    neutral = truth.neutral_point(target) - sea.buoyancy_force(0.0, d0, truth.hull_volume) / truth.k_uF
    x0 = [d0, sea.velocity(0.0, d0), neutral]
    result = execute(RunSpec(Passive(truth, neutral), setpoint, scenario.duration, truth, sea=sea, x0=x0),
                     progress)
    return result, scenario


def run_scenario(run: ScenarioRun) -> dict[str, Any]:
    """One row: the run's configuration and its hold metrics (and goals, where the scenario sets them)."""
    result, scenario = simulate_run(run)
    row: dict[str, Any] = {"scenario": scenario.name, "controller": run.controller, "pilot": run.pilot_name}
    row.update(hold_metrics(result, hold_mask(result, scenario), scenario.truth(run.params)))
    for key, bound in scenario.goal.items():
        row[f"goal_{key}"] = bound
    if scenario.goal:
        row["goal_met"] = all(row[key] <= bound for key, bound in scenario.goal.items())
    row["solver_failures"] = result.meta["solver_failures"]
    return row


def scenario_table(scenarios: Sequence[str], controllers: Sequence[str],
                   params: DrifterParams | None = None, seed: int | None = None,
                   pilots: Sequence[str] | None = None,
                   progress: Progress | None = None) -> list[dict[str, Any]]:
    """Every controller through every pilot (None: every preset but ``"bank"``, the default's
    estimator) in every scenario (rows in scenario order)."""
    pilots = pilots if pilots is not None else [name for name in PILOTS.names() if name != "bank"]
    params = params or DrifterParams()
    runs = [ScenarioRun(s, c, params, seed, pilot) for s in scenarios for pilot in pilots
            for c in controllers]
    return map_jobs(_recorded, runs, progress=progress, task="scenarios")


def _recorded(run: ScenarioRun) -> dict[str, Any]:
    """:func:`run_scenario`, or a row that names the error (a table never loses its other runs)."""
    try:
        return {**run_scenario(run), "error": ""}
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        names = ("p95_m", "rmse_m", "max_abs_m", "starts_per_h", "energy_j_per_h", "endurance_h")
        metrics = dict.fromkeys(names, math.nan)
        return {"scenario": run.scenario, "controller": run.controller, "pilot": run.pilot_name, **metrics,
                "surfaced": True, "error": f"{type(exc).__name__}: {exc}"}


def best_per_scenario(rows: Sequence[dict[str, Any]]) -> dict[str, str]:
    """The controller and pilot with the smallest p95 in each scenario (surfacing disqualifies)."""
    best: dict[str, tuple[float, str]] = {}
    for row in rows:
        score = math.inf if row["surfaced"] else row["p95_m"]
        if row["scenario"] not in best or score < best[row["scenario"]][0]:
            best[row["scenario"]] = (score, f"{row['controller']} ({row['pilot']} pilot)")
    return {name: label for name, (_, label) in best.items()}


def tradeoff(scenarios: Sequence[str] = ("internal-waves", "turbulence"), controller: str = "rate-mpc",
             deadbands: Sequence[float] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0),
             bands: Sequence[float] = (0.015, 0.03, 0.045, 0.06, 0.15, 0.25),
             params: DrifterParams | None = None, progress: Progress | None = None) -> list[dict[str, Any]]:
    """p95 error against starts per hour: over the moving-water pilot's ``deadband`` [unit]
    (its controller holds) and over the default pilot's hold ``band`` [m] (its planner holds,
    the band the same in still, moving and random water).

    Rows name the ``pilot`` and its ``deadband_unit`` or ``band_m`` (NaN for the other's).
    """
    params = params or DrifterParams()
    swept = [("moving-water", band, math.nan) for band in deadbands]
    swept += [("default", math.nan, band) for band in bands]
    settings = [(s, *setting) for s in scenarios for setting in swept]
    runs = [ScenarioRun(s, controller, params, pilot=_swept(pilot, deadband, band))
            for s, pilot, deadband, band in settings]
    rows = map_jobs(run_scenario, runs, progress=progress, task="trade-off")
    keys = ("scenario", "controller", "p95_m", "starts_per_h", "energy_j_per_h", "endurance_h")
    return [{"pilot": pilot, "deadband_unit": deadband, "band_m": band, **{k: row[k] for k in keys}}
            for (_, pilot, deadband, band), row in zip(settings, rows, strict=True)]


def _swept(pilot: str, deadband: float, band: float) -> dict[str, Any]:
    """The preset ``pilot`` with its ``deadband`` [unit] or hold ``band`` [m] (the one not NaN)."""
    if math.isnan(band):
        return {**PILOTS[pilot], "deadband": deadband}
    widest = max(band, PlannerOptions.band_max)
    return {**PILOTS[pilot], "hold": {"band": band, "random_band": band, "band_max": widest}}
