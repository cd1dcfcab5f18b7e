"""The code lives in :mod:`drifter.missions.scenario` now; this module re-exports its public names."""

from drifter.missions.scenario import (
    NAME_PATTERN,
    SCENARIO_DIR,
    Scenario,
    hold_mask,
    hold_metrics,
    load_scenario,
    scenario_names,
    scenario_paths,
)

__all__ = [
    "NAME_PATTERN",
    "SCENARIO_DIR",
    "Scenario",
    "hold_mask",
    "hold_metrics",
    "load_scenario",
    "scenario_names",
    "scenario_paths",
]
