"""Missions and scenarios: what a drifter is sent to do, and the seas it is sent into, as data.

- :mod:`drifter.missions.mission`: a mission, a setpoint profile of holds, ramps and
  isopycnals (:class:`Mission`, :func:`load_mission`, the built-in :data:`MISSIONS`);
- :mod:`drifter.missions.scenario`: a scenario, a named sea, sensors, drifter and
  mission (:class:`Scenario`, :func:`load_scenario`), and the samples of its hold
  (:func:`~drifter.missions.scenario.hold_mask`) the hold metrics are taken over;
- ``data/``: the built-in scenarios, one TOML file each (:func:`scenario_names`).
"""

from __future__ import annotations

from drifter.missions.mission import MISSIONS, Mission, Segment, load_mission, mission_names
from drifter.missions.scenario import Scenario, hold_mask, hold_metrics, load_scenario, scenario_names

__all__ = ["MISSIONS", "Mission", "Scenario", "Segment", "hold_mask", "hold_metrics", "load_mission",
           "load_scenario", "mission_names", "scenario_names"]
