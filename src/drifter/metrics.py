"""Step-response metrics, each with its exact definition.

All functions take the sampled response ``y`` [m] at times ``t`` [s] (1-D arrays of
equal length) for a step from ``y0`` (default ``y[0]``) to the setpoint ``r`` [m].
The paper defines neither its settling band nor its RMSE window; the definitions here
are ours and are printed beside every table (:data:`DEFINITIONS`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "DEFINITIONS",
    "actuator_travel",
    "overshoot",
    "rise_time",
    "settling_time",
    "steady_peak_to_peak",
    "steady_rmse",
    "summarize",
    "switch_count",
]

DEFINITIONS = {
    "settling_time": (
        "first sample time after which |d - r| <= band for every later sample to the end of "
        "the run; band = fraction x |r - d0| (2 % or 5 %) or an absolute band in m; inf if the "
        "response is outside the band at the last sample"
    ),
    "rise_time": "time from first reaching 10 % to first reaching 90 % of the step r - d0",
    "overshoot": "max excursion beyond r in the direction of the step, in % of |r - d0| (0 if none)",
    "steady_rmse": "sqrt(mean((d - r)^2)) over the samples in the steady window [t_end - W, t_end]",
    "steady_peak_to_peak": "max(d) - min(d) over the steady window",
    "switches": "number of pump<->valve reversals (idle periods between them do not reset it)",
    "travel": "total actuator path length, integral of |du/dt| dt [unit]",
}


def _arrays(t: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size == 0:
        raise ValueError(f"t and y must be 1-D arrays of equal, non-zero length, got {t.shape}, {y.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t and y must be finite")
    return t, y


def _step_size(y: np.ndarray, r: float, y0: float | None) -> float:
    start = y[0] if y0 is None else y0
    return abs(r - start)


def settling_time(
    t: Any,
    y: Any,
    r: float,
    band: float = 0.02,
    y0: float | None = None,
    absolute: float | None = None,
) -> float:
    """Settling time [s] into a band around ``r``.

    The first sample time after which ``|y - r| <= band_m`` holds at every later sample
    to the end of the record, with ``band_m = band * |r - y0|`` or ``band_m = absolute``
    [m] when given. Returns ``inf`` when the last sample is outside the band, and ``t[0]``
    when the whole record is inside.
    """
    t, y = _arrays(t, y)
    width = absolute if absolute is not None else band * _step_size(y, r, y0)
    if not width > 0:
        raise ValueError(f"settling band must be > 0 m, got {width!r} (zero step?)")
    outside = np.flatnonzero(np.abs(y - r) > width)
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return math.inf if last == len(t) - 1 else float(t[last + 1])


def rise_time(
    t: Any, y: Any, r: float, y0: float | None = None, low: float = 0.1, high: float = 0.9
) -> float:
    """Rise time [s]: first time the response covers ``high`` minus first time ``low`` of the step.

    ``inf`` if it never reaches ``high``.
    """
    t, y = _arrays(t, y)
    start = y[0] if y0 is None else y0
    step = r - start
    if step == 0:
        raise ValueError("rise time of a zero step is undefined")
    progress = (y - start) / step
    reach_low = np.flatnonzero(progress >= low)
    reach_high = np.flatnonzero(progress >= high)
    if reach_high.size == 0:
        return math.inf
    return float(t[reach_high[0]] - t[reach_low[0]])


def overshoot(y: Any, r: float, y0: float | None = None) -> float:
    """Overshoot [%]: largest excursion beyond ``r`` in the step's direction over ``|r - y0|``."""
    y = np.asarray(y, dtype=float)
    start = y[0] if y0 is None else y0
    step = r - start
    if step == 0:
        raise ValueError("overshoot of a zero step is undefined")
    beyond = (y - r) * math.copysign(1.0, step)
    return float(max(0.0, beyond.max()) / abs(step) * 100.0)


def _window(t: np.ndarray, window: float) -> np.ndarray:
    if not window > 0:
        raise ValueError(f"steady window must be > 0 s, got {window!r}")
    return t >= t[-1] - window


def steady_rmse(t: Any, y: Any, r: float, window: float = 200.0) -> float:
    """Steady-state RMS error [m] over the last ``window`` seconds: ``sqrt(mean((y - r)^2))``."""
    t, y = _arrays(t, y)
    inside = _window(t, window)
    return float(np.sqrt(np.mean((y[inside] - r) ** 2)))


def steady_peak_to_peak(t: Any, y: Any, window: float = 200.0) -> float:
    """Steady-state peak-to-peak [m] over the last ``window`` seconds."""
    t, y = _arrays(t, y)
    inside = y[_window(t, window)]
    return float(inside.max() - inside.min())


def switch_count(result: Any) -> int:
    """Pump/valve reversals over a run (:class:`drifter.simulate.Result`)."""
    return int(np.nansum(result.switches))


def actuator_travel(result: Any) -> float:
    """Actuator path length [unit] over a run."""
    return float(np.nansum(result.travel))


def summarize(
    result: Any, r: float | None = None, window: float = 200.0, y0: float | None = None
) -> dict[str, float]:
    """All metrics of a single-setpoint run, as a flat dict (units: s, %, m, count, unit)."""
    t, y = result.t, result.depth
    r = float(result.setpoint[-1]) if r is None else r
    return {
        "settling_2pct_s": settling_time(t, y, r, 0.02, y0),
        "settling_5pct_s": settling_time(t, y, r, 0.05, y0),
        "rise_time_s": rise_time(t, y, r, y0),
        "overshoot_pct": overshoot(y, r, y0),
        "steady_rmse_m": steady_rmse(t, y, r, window),
        "steady_p2p_m": steady_peak_to_peak(t, y, window),
        "switches": switch_count(result),
        "travel_unit": actuator_travel(result),
    }
