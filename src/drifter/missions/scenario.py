"""Scenarios: a named sea, sensors, drifter and mission, as data.

A scenario is a TOML file with a ``[scenario]`` table::

    [scenario]
    name = "internal-waves"
    description = "..."
    mission = "hold-10m-1h"        # a built-in mission, a TOML file, or a [scenario.mission] table
    settle = 600.0                 # metrics skip this long after each segment's start [s]
    goal = { p95_m = 0.05, starts_per_h = 60.0 }   # optional: judged in drifter scenarios

    [scenario.drifter]             # the drifter as it is (DrifterParams keys over the user's params)
    neutral_offset = 30.0

    [scenario.sensors]             # over Sensors.default (drifter.sensors.Sensors.from_mapping)
    seed = 0

    [scenario.sea]                 # drifter.sea.Sea.from_mapping
    profile = "open-ocean"
    water = [{ model = "internal_waves", amplitude = 3.0, period = 600.0 }]

A ``water`` entry's ``model`` is a built-in water model's name or one registered
(:func:`drifter.sea.water.register_water_model`) before the scenario is loaded.

The pilot knows the user's params (not the scenario's ``[scenario.drifter]``): the
neutral offset, trapped air and the sea are for it to meet. Each run starts neutral at
the surface. Built-in scenarios live in the package (:func:`scenario_names`); a path to
a TOML file is a scenario of the user's own, and ``DRIFTER_SCENARIOS`` (a directory)
adds a directory of them.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drifter import metrics
from drifter.io import read_toml
from drifter.missions.mission import Mission, load_mission
from drifter.params import DrifterParams
from drifter.sea import Sea
from drifter.sensors import Sensors

if TYPE_CHECKING:
    from drifter.result import Result

__all__ = ["NAME_PATTERN", "SCENARIO_DIR", "Scenario", "hold_mask", "hold_metrics", "load_scenario",
           "scenario_names", "scenario_paths"]

SCENARIO_DIR = Path(__file__).parent / "data"
_KEYS = ("name", "description", "mission", "settle", "goal", "drifter", "sensors", "sea")
_GOALS = ("p95_m", "rmse_m", "starts_per_h")
# A scenario's name becomes part of file names (drifter scenario's outputs): letters,
# digits, spaces and ``._+-``, at most 64, starting with a letter or digit. No separator,
# no ``..``, no absolute path, so every output stays in the folder it is written to.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9 ._+-]{0,63}")


@dataclass(frozen=True)
class Scenario:
    """A sea, sensors, the drifter's truth and a mission (see the module docstring).

    Attributes
    ----------
    name, description : str
    mission : Mission
    sea : Sea
    sensors : Sensors
    drifter : dict
        ``DrifterParams`` values of the drifter as it is, over the user's params.
    settle : float
        Time [s] after each segment's start that the hold metrics skip.
    goal : dict
        Optional bounds on the hold metrics (``p95_m``, ``rmse_m``, ``starts_per_h``).
    """

    name: str
    mission: Mission
    sea: Sea = field(default_factory=Sea)
    sensors: Sensors = field(default_factory=Sensors.default)
    drifter: dict = field(default_factory=dict)
    settle: float = 600.0
    goal: dict = field(default_factory=dict)
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name):
            raise ValueError(f"scenario 'name' {self.name!r} is not a plain name: letters, digits, spaces "
                             "and ._+- only, at most 64, the first a letter or digit "
                             "(drifter.missions.scenario.NAME_PATTERN; it becomes a file name)")
        if not (math.isfinite(self.settle) and self.settle >= 0):
            raise ValueError(f"scenario {self.name!r}: 'settle' must be >= 0 s, got {self.settle!r}")
        bad = sorted(set(self.goal) - set(_GOALS))
        if bad:
            raise ValueError(f"scenario {self.name!r}: unknown goal(s) {bad}; known: {list(_GOALS)}")
        DrifterParams().replace(**self.drifter)  # names an unknown or bad key now, not mid-run

    def truth(self, params: DrifterParams | None = None) -> DrifterParams:
        """The drifter as it is: ``params`` (the user's, default the paper's) with ``drifter`` over it."""
        return (params or DrifterParams()).replace(**self.drifter)

    @property
    def duration(self) -> float:
        """Run length [s]: the mission's."""
        return self.mission.duration

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: Path | None = None) -> Scenario:
        """A scenario from its ``[scenario]`` table; paths inside resolve against ``base``."""
        unknown = sorted(set(values) - set(_KEYS))
        if unknown:
            raise ValueError(f"scenario: unknown key(s) {unknown}; known: {list(_KEYS)}")
        name = str(values.get("name", "scenario"))
        mission = values.get("mission")
        if mission is None:
            raise ValueError(f"scenario {name!r} needs a 'mission'")
        if isinstance(mission, str) and base is not None and (base / mission).exists():
            mission = base / mission
        return cls(name=name, mission=load_mission(mission),
                   sea=Sea.from_mapping(values.get("sea", {}), base),
                   sensors=Sensors.from_mapping(values.get("sensors", {})),
                   drifter=dict(values.get("drifter", {})), settle=float(values.get("settle", 600.0)),
                   goal=_goals(name, values.get("goal", {})),
                   description=str(values.get("description", "")))

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a ``[scenario]`` table."""
        return {"name": self.name, "description": self.description, "mission": self.mission.to_dict(),
                "settle": self.settle, "goal": dict(self.goal), "drifter": dict(self.drifter),
                "sensors": self.sensors.settings(), "sea": self.sea.to_dict()}


def _goals(name: str, table: Any) -> dict[str, float]:
    """The ``goal`` table: each bound a positive number [its metric's unit]."""
    if not isinstance(table, Mapping):
        raise ValueError(f"scenario {name!r}: 'goal' must be a table of bounds, got {table!r}")
    goals = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value > 0):
            raise ValueError(f"scenario {name!r}: goal {key!r} must be a positive number, got {value!r}")
        goals[key] = float(value)
    return goals


def scenario_paths() -> dict[str, Path]:
    """Every known scenario's file by name: the built-in ones, then ``DRIFTER_SCENARIOS``'s."""
    dirs = [SCENARIO_DIR]
    extra = os.environ.get("DRIFTER_SCENARIOS")
    if extra:
        dirs.append(Path(extra))
    paths = {}
    for folder in dirs:
        for path in sorted(folder.glob("*.toml")):
            paths[path.stem] = path
    return paths


def scenario_names() -> list[str]:
    """Names of the known scenarios."""
    return list(scenario_paths())


def load_scenario(source: str | Path) -> Scenario:
    """A scenario by name (:func:`scenario_names`) or from a TOML file."""
    paths = scenario_paths()
    path = paths.get(str(source), Path(source))
    if not path.is_file():
        raise ValueError(f"unknown scenario {str(source)!r}: not one of {list(paths)} nor a file")
    data = read_toml(path)
    if "scenario" not in data:
        raise ValueError(f"{path}: no [scenario] table")
    try:
        return Scenario.from_mapping({"name": path.stem, **data["scenario"]}, base=path.parent)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def hold_mask(result: Result, scenario: Scenario) -> np.ndarray:
    """Samples at least ``scenario.settle`` s into their mission segment (bool, per sample)."""
    t = np.asarray(result.t)
    starts = np.array([s for s, _ in scenario.mission.schedule()])
    begun = starts[np.maximum(np.searchsorted(starts, t, side="right") - 1, 0)]
    return t - begun >= scenario.settle


def hold_metrics(result: Result, mask: np.ndarray, params: DrifterParams) -> dict[str, Any]:
    """:func:`drifter.metrics.hold_metrics` over the samples of ``mask`` (a scenario's :func:`hold_mask`).

    A mask with no sample is a ``ValueError`` that says why: the mission's segments are
    shorter than the scenario's ``settle``.
    """
    if not np.any(mask):
        raise ValueError("no sample to measure the hold on: the mission's segments are shorter than 'settle'")
    return metrics.hold_metrics(result, mask, params)
