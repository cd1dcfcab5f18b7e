"""What every plant variant shares: the device codes, the step report, input validation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drifter.params import DrifterParams

__all__ = ["IDLE", "PUMP", "VALVE", "StepReport", "start_state"]

VALVE, PUMP, IDLE = 1, -1, 0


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
        Pump <-> valve reversals inside the sample (0 for the exact plant).
    first_mode, last_mode : int
        First / last device active in the sample: +1 valve, -1 pump, 0 none.
    """

    x: np.ndarray
    pump_time: float
    valve_time: float
    travel: float
    switches: int
    first_mode: int
    last_mode: int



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

