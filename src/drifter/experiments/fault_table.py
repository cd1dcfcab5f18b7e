"""Every fault against every supervised controller: when the supervisor saw it, how the dive ended.

Scenario (:class:`Scenario`): the drifter (the paper's, with a 5 N drop weight) starts
at rest at the surface and holds ``setpoint`` (10 m) through the default pilot with its
hold, on the default sensors (1 cm depth noise, 2 mm resolution, 0.5 unit flow noise),
under the supervisor with its default limits but for the mission time (``mission_time``
800 s: every dive ends with an ascent). Each preset fault of :mod:`drifter.safety.faults`
starts at ``onset`` (200 s); the run lasts ``duration`` (1,200 s). The sensors' noise is
that of their seed 1 and a random fault's that of its own seed; a scenario's ``seed``
reseeds both on their streams of that run seed (:func:`drifter.seeding.seed_run`).

Per run: the fault's **detection** (the first decision of the supervisor from the
onset on, other than the mission's end: its delay [s], rule and action; none when the
pilot rode the fault out until the mission's end), and the **outcome**: ``surfaced``
when the true depth at the end is within the surface band (0.5 m), with the weight
released or not; else the state it ended in, named ``UNSAFE``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from drifter.parallel import map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress
from drifter.runs import Agent, RunSpec, execute

__all__ = ["Scenario", "fault_table", "matrix", "run_scenario"]

SURFACE = 0.5  # m: the end state counts as surfaced above this true depth
SENSOR_SEED = 1  # the sensors' own seed (the base of their stream in a seeded run)


@dataclass(frozen=True)
class Scenario:
    """One fault (None: no fault) on one supervised controller; times in s, depths in m.

    ``seed``: the run's seed, reseeding the sensors and the fault (None: their own seeds).
    """

    controller: str
    fault: str | None
    setpoint: float = 10.0
    onset: float = 200.0
    mission_time: float = 800.0
    duration: float = 1200.0
    seed: int | None = None
    params: DrifterParams = field(default_factory=lambda: DrifterParams(drop_weight=5.0))

    def run_spec(self) -> RunSpec:
        """The run: the default pilot under the supervisor, on sensors of their own seed, the
        fault (if any) from its onset."""
        from drifter.safety.faults import make_fault
        from drifter.sensors import Sensors

        agent = Agent(self.controller, pilot={}, supervisor={"mission_time": self.mission_time})
        faults = (make_fault(self.fault, onset=self.onset),) if self.fault else ()
        return RunSpec(agent, self.setpoint, self.duration, self.params, sensors=Sensors.default(SENSOR_SEED),
                       faults=faults, seed=self.seed)


def run_scenario(scenario: Scenario) -> dict[str, Any]:
    """Simulate ``scenario``; its row of the table."""
    s = scenario
    result = execute(s.run_spec())
    events = result.meta["pilot"]["events"]
    seen = next((e for e in events if e["t"] >= s.onset and e["rule"] != "mission"), None)
    released = next((e["t"] for e in events if e["action"] == "release"), None)
    aborted = next((e["t"] for e in events if e["action"] in ("ascend", "release")), math.nan)
    end = float(result.depth[-1])
    after = result.t >= aborted
    surfaced_at = next((float(t) for t, d in zip(result.t[after], result.depth[after], strict=True)
                        if d <= SURFACE), math.nan)
    outcome = "surfaced" if end <= SURFACE else f"UNSAFE: at {end:.3g} m"
    return {
        "fault": s.fault or "none", "controller": s.controller,
        "detected_s": seen["t"] - s.onset if seen else math.nan,
        "rule": seen["rule"] if seen else "-", "action": seen["action"] if seen else "-",
        "surfaced_s": surfaced_at, "released": released is not None,
        "max_depth_m": float(result.depth.max()), "end_depth_m": end, "outcome": outcome,
    }


def fault_table(controllers: list[str], faults: list[str | None], base: Scenario | None = None,
                workers: int | None = None, progress: Progress | None = None) -> list[dict[str, Any]]:
    """A row per (fault, controller), scenarios like ``base`` (see the module docstring)."""
    base = base or Scenario("pid", None)
    jobs = [replace(base, controller=c, fault=f) for f in faults for c in controllers]
    return map_jobs(run_scenario, jobs, workers=workers, progress=progress, task="fault scenarios")


def matrix(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The table as one row a fault, one column a controller: ``"<delay> s <rule>-><action>, <outcome>"``."""
    table: dict[str, dict[str, Any]] = {}
    for row in rows:
        cell = "-" if math.isnan(row["detected_s"]) else \
            f"{row['detected_s']:.0f} s {row['rule']}->{row['action']}"
        outcome = row["outcome"] + (" (weight)" if row["released"] else "")
        table.setdefault(row["fault"], {"fault": row["fault"]})[row["controller"]] = f"{cell}; {outcome}"
    return list(table.values())
