"""What every plant variant shares: the device codes, the actuator's state across samples,
the step report, input validation."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from drifter.params import DrifterParams

__all__ = ["IDLE", "PUMP", "VALVE", "ActuatorState", "ModeLog", "StepReport", "start_state"]

VALVE, PUMP, IDLE = 1, -1, 0


class ActuatorState(NamedTuple):
    """The devices at a sample boundary: which one is running, how long it must still run.

    A device that did not reach its target by the end of a sample keeps running into the
    next (not a new start); one that reached it stopped. ``remaining`` [s] is the part of
    a started device's minimum on-time not yet run; ``target`` [unit] the target it was
    started for: a minimum run that passes a target counts as reaching it, as long as
    that target is held (a stopped actuator past its target keeps it as ``target``).
    """

    device: int = 0
    remaining: float = 0.0
    target: float = math.nan


STOPPED = ActuatorState()


@dataclass(frozen=True, slots=True)
class StepReport:
    """What happened over one sample.

    Attributes
    ----------
    x : ndarray, shape (3,)
        State at the end of the sample: depth m, velocity m/s, actuator unit.
    pump_time, valve_time : float
        Time [s] the pump ran / the valve was open during the sample.
    travel : float
        Actuator path length ``integral |du/dt| dt`` over the sample [unit].
    switches : int
        Pump <-> valve reversals inside the sample.
    first_mode, last_mode : int
        First / last device active in the sample: +1 valve, -1 pump, 0 none.
    starts : int
        Devices started in the sample: a device beginning to move while it was stopped
        or while the other one ran (continuing from the previous sample is no start).
    actuator : ActuatorState
        The devices at the end of the sample, for the next call.
    """

    x: np.ndarray
    pump_time: float
    valve_time: float
    travel: float
    switches: int
    first_mode: int
    last_mode: int
    starts: int = 0
    actuator: ActuatorState = STOPPED


class ModeLog:
    """Running record of the devices over a sample: first, last, reversals, starts, the one on now."""

    __slots__ = ("first", "last", "on", "starts", "switches")

    def __init__(self, running: int = IDLE) -> None:
        self.first = self.last = IDLE
        self.switches = self.starts = 0
        self.on = running  # the device running as the sample begins

    def add(self, mode: int) -> None:
        """A piece of motion by ``mode`` (``IDLE``: nothing moved, every device is off)."""
        if mode == IDLE:
            self.on = IDLE
            return
        if self.first == IDLE:
            self.first = mode
        elif mode != self.last:
            self.switches += 1
        if mode != self.on:
            self.starts += 1
        self.last = self.on = mode

    def stop(self) -> None:
        """The running device stopped (it reached its target)."""
        self.on = IDLE


def _check_inputs(x: object, u_c: object, dt: object) -> tuple[float, float, float, float, float]:
    """Validate ``(x, u_c, dt)``; return ``d, v, u, u_c, dt`` as floats."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"state x must have shape (3,) [depth, velocity, actuator], got {arr.shape}")
    d, v, u = arr.tolist()  # plain floats: the integrators below are pure Python
    if not (math.isfinite(d) and math.isfinite(v) and math.isfinite(u)):
        raise ValueError(f"state x must be finite, got {[d, v, u]}")
    if d < 0.0:
        raise ValueError(f"depth x[0] must be >= 0 m (positive down), got {d!r}")
    try:
        uc = float(u_c)  # type: ignore[arg-type]
        step = float(dt)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"u_c and dt must be numbers, got u_c={u_c!r}, dt={dt!r}") from None
    if not math.isfinite(uc):
        raise ValueError(f"actuator target u_c must be finite, got {uc!r}")
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"time step dt must be a positive finite number [s], got {step!r}")
    return d, v, u, uc, step


def _check_actuator(u: float, p: DrifterParams) -> float:
    """An actuator output beyond the end stops is impossible: refuse it (tiny round-off is clipped)."""
    slack = 1e-9 * (p.u_max - p.u_min)
    if u < p.u_min - slack or u > p.u_max + slack:
        raise ValueError(
            f"actuator x[2] = {u!r} is outside the end stops [{p.u_min}, {p.u_max}] unit"
        )
    return min(max(u, p.u_min), p.u_max)



def start_state(x: object, u_c: object, dt: object,
                p: DrifterParams) -> tuple[float, float, float, float, float]:
    """Validated ``d, v, u, u_c, dt``; ``u_c`` clamped to the actuator's end stops."""
    d, v, u, uc, dt = _check_inputs(x, u_c, dt)
    return d, v, _check_actuator(u, p), min(max(uc, p.u_min), p.u_max), dt

