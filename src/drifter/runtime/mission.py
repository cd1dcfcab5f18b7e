"""A mission file for ``drifter run --mission``: the setpoint profile and the mission's time limit.

A TOML file with a ``[mission]`` table::

    [mission]
    setpoint = [[0, 5.0], [600, 10.0]]   # (t_start s, depth m) pairs from t = 0, or one depth
    timeout = 1800                       # optional: the supervisor's mission_time [s]

Every depth is checked against the drifter's rated depth before the run starts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from drifter.io import read_toml
from drifter.params import DrifterParams
from drifter.simulate import as_setpoint

__all__ = ["Mission", "read_mission"]


@dataclass(frozen=True)
class Mission:
    """A setpoint profile (``setpoint(t)`` [m] at mission time ``t`` [s]), its deepest depth [m]
    and the mission's time limit [s] (None: the supervisor's default)."""

    setpoint: Callable[[float], float]
    deepest: float
    timeout: float | None = None


def read_mission(path: str | Path, params: DrifterParams) -> Mission:
    """The mission of ``path``; ``ValueError`` naming the file for anything wrong in it."""
    data = read_toml(path)
    table = data.get("mission")
    if set(data) != {"mission"} or not isinstance(table, dict):
        raise ValueError(f"{path}: expected one [mission] table")
    unknown = sorted(set(table) - {"setpoint", "timeout"})
    if unknown or "setpoint" not in table:
        raise ValueError(f"{path}: [mission] takes setpoint (required) and timeout, got {sorted(table)}")
    profile = table["setpoint"]
    try:
        steps = [(0.0, float(profile))] if isinstance(profile, (int, float)) else \
            [(float(t), float(r)) for t, r in profile]
        setpoint = as_setpoint(steps, params)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: setpoint: {exc}") from None
    timeout = table.get("timeout")
    if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"{path}: timeout must be a positive number of seconds, got {timeout!r}")
    return Mission(setpoint, max(r for _, r in steps), None if timeout is None else float(timeout))
