"""Step-response metrics, each with its exact definition.

All functions take the sampled response ``y`` [m] at times ``t`` [s] (1-D arrays of
equal length) for a step from ``y0`` (default ``y[0]``) to the setpoint ``r`` [m].
The paper defines neither its settling band nor its RMSE window; the definitions here
are ours and are printed beside every table (:data:`DEFINITIONS`).

Settling needs evidence: a record that ends shortly after the response entered the band
cannot tell a settled response from one that passes through the band (a slow limit
cycle). :func:`summarize`, whose numbers every table and report shows, therefore counts
a run as settled only if the response stayed in the band for at least the hold time
``hold`` before the end of the record, by default the steady window ``W``: the steady
metrics are then taken on a settled response. A run that has not settled reports
``inf`` ("not settled within T"), never a number; the same response recorded over a
longer run gives the same settling time, unless it leaves the band again after staying
in it for the whole hold time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from drifter.energy import actuator_energy, endurance_hours, starts_per_hour
from drifter.params import DrifterParams
from drifter.result import Result

__all__ = [
    "DEFINITIONS",
    "STEADY_WINDOW",
    "SURFACE_SETPOINT",
    "actuator_travel",
    "hold_metrics",
    "measured_depth",
    "overshoot",
    "rise_time",
    "settling_time",
    "steady_peak_to_peak",
    "steady_p95",
    "steady_rmse",
    "summarize",
    "surfaced",
    "switch_count",
    "timing_statistics",
]

DEFINITIONS = {
    "settling_time": (
        "first sample time after which |d - r| <= band for every later sample to the end of "
        "the run T, provided the response stayed in the band for at least the hold time H = the "
        "steady window W before T; band = fraction x |r - d0| (2 % or 5 %); otherwise "
        "'not settled within T' (inf)"
    ),
    "rise_time": "time from first reaching 10 % to first reaching 90 % of the step r - d0",
    "overshoot": "max excursion beyond r in the direction of the step, in % of |r - d0| (0 if none)",
    "steady_rmse": "sqrt(mean((d - r)^2)) over the samples in the steady window [t_end - W, t_end]",
    "steady_peak_to_peak": "max(d) - min(d) over the steady window",
    "steady_p95": "95th percentile of |d - r| over the steady window",
    "switches": "number of pump<->valve reversals (idle periods between them do not reset it)",
    "travel": "total actuator path length, integral of |du/dt| dt [unit]",
    "starts_per_h": ("device starts per hour over the steady window: a device beginning to move while "
                     "it was stopped or the other one ran"),
    "energy": ("electrical energy of the actuator over the run [J]: pump hydraulic work over its "
               "efficiency, motor and solenoid power, start costs (drifter.energy.EnergyModel)"),
    "surfaced": ("the drifter came back to the surface (d = 0) after having been deeper than 10 % of its "
                 "setpoint (at most 1 m), at a sample whose setpoint was deeper than 0.5 m"),
}

# The steady window W [s] at the end of a run, and the hold time of the settling times.
STEADY_WINDOW = 200.0
# A setpoint [m] this shallow or shallower asks for the surface: coming back there is no fault.
SURFACE_SETPOINT = 0.5
_DEEP_MAX = 1.0  # m: "having been deeper" needs at most this depth, whatever the setpoint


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
    hold: float = 0.0,
) -> float:
    """Settling time [s] into a band around ``r``.

    The first sample time ``ts`` after which ``|y - r| <= band_m`` holds at every later
    sample to the end of the record, with ``band_m = band * |r - y0|`` or ``band_m =
    absolute`` [m] when given; ``t[0]`` when the whole record is inside.

    Parameters
    ----------
    hold : float
        Hold time [s]: the response counts as settled only if ``t[-1] - ts >= hold``,
        i.e. it stayed in the band for at least ``hold`` seconds before the end of the
        record. The default 0 accepts a response that is inside at the last sample, whose
        settling time then depends on the record length if it has not settled;
        :func:`summarize` uses the steady window.

    Returns
    -------
    float
        ``ts`` [s], or ``inf`` when the response has not settled within the record
        (outside the band at the last sample, or inside for less than ``hold``).
    """
    t, y = _arrays(t, y)
    width = absolute if absolute is not None else band * _step_size(y, r, y0)
    if not width > 0:
        raise ValueError(f"settling band must be > 0 m, got {float(width):g} m (zero step?)")
    if not (math.isfinite(hold) and hold >= 0):
        raise ValueError(f"hold time must be >= 0 s, got {hold!r}")
    outside = np.flatnonzero(np.abs(y - r) > width)
    if outside.size == 0:
        settled = float(t[0])
    elif outside[-1] == len(t) - 1:
        return math.inf
    else:
        settled = float(t[outside[-1] + 1])
    return settled if t[-1] - settled >= hold else math.inf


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


def steady_rmse(t: Any, y: Any, r: float, window: float = STEADY_WINDOW) -> float:
    """Steady-state RMS error [m] over the last ``window`` seconds: ``sqrt(mean((y - r)^2))``."""
    t, y = _arrays(t, y)
    inside = _window(t, window)
    return float(np.sqrt(np.mean((y[inside] - r) ** 2)))


def steady_peak_to_peak(t: Any, y: Any, window: float = STEADY_WINDOW) -> float:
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
    result: Any, r: float | None = None, window: float = STEADY_WINDOW, y0: float | None = None,
    hold: float | None = None,
) -> dict[str, float]:
    """All metrics of a single-setpoint run, as a flat dict (units: s, %, m, count, unit).

    Parameters
    ----------
    result : Result
        The run (:class:`drifter.result.Result`).
    r : float, optional
        Setpoint [m]; default the last setpoint of the run.
    window : float
        Steady window [s] at the end of the run for RMSE and peak-to-peak.
    y0 : float, optional
        Start of the step [m]; default the first depth.
    hold : float, optional
        Hold time [s] of the settling times (:func:`settling_time`); default ``window``:
        a settled run is in the band throughout its steady window.
    """
    t, y = result.t, result.depth
    r = float(result.setpoint[-1]) if r is None else r
    hold = window if hold is None else hold
    return {
        "settling_2pct_s": settling_time(t, y, r, 0.02, y0, hold=hold),
        "settling_5pct_s": settling_time(t, y, r, 0.05, y0, hold=hold),
        "rise_time_s": rise_time(t, y, r, y0),
        "overshoot_pct": overshoot(y, r, y0),
        "steady_rmse_m": steady_rmse(t, y, r, window),
        "steady_p2p_m": steady_peak_to_peak(t, y, window),
        "steady_p95_m": steady_p95(t, y, r, window),
        "switches": switch_count(result),
        "travel_unit": actuator_travel(result),
        "starts_per_h": starts_per_hour(result, since=float(t[-1]) - window),
        "energy_j": actuator_energy(result, _plant_params(result)),
        "surfaced": surfaced(y, r),
    }


def _plant_params(result: Any) -> DrifterParams:
    params = getattr(result, "meta", {}).get("plant", {}).get("params")
    return DrifterParams.from_dict(params) if params else DrifterParams()


def steady_p95(t: Any, y: Any, r: float, window: float = STEADY_WINDOW) -> float:
    """95th percentile [m] of ``|y - r|`` over the last ``window`` seconds."""
    t, y = _arrays(t, y)
    return float(np.percentile(np.abs(y[_window(t, window)] - r), 95))


def surfaced(y: Any, r: Any) -> bool:
    """Whether the drifter came back to the surface while its setpoint was not there.

    ``y`` [m] the depths, ``r`` [m] the setpoint (a number, or one per sample): true
    when ``y <= 0`` at a sample whose setpoint is deeper than :data:`SURFACE_SETPOINT`,
    after the first sample deeper than 10 % of its setpoint (at most 1 m). A drifter that
    never left the surface did not come back to it: false.
    """
    y = np.asarray(y, dtype=float)
    r = np.broadcast_to(np.asarray(r, dtype=float), y.shape)
    deep = np.flatnonzero(y > np.minimum(0.1 * r, _DEEP_MAX)) if np.any(r > 0) else np.array([], dtype=int)
    if deep.size == 0:
        return False
    later = slice(int(deep[0]), None)
    return bool(np.any((y[later] <= 0.0) & (r[later] > SURFACE_SETPOINT)))


def timing_statistics(seconds: Any) -> dict[str, float]:
    """Median and 99th percentile [s] of per-step compute times ``seconds`` [s] (1-D)."""
    values = np.asarray(seconds, dtype=float)
    if values.size == 0:
        raise ValueError("no compute time to take statistics of")
    return {"median_s": float(np.median(values)), "p99_s": float(np.percentile(values, 99))}


def measured_depth(result: Any) -> np.ndarray:
    """The depth a pressure sensor measures [m], per sample: ``pressure_depth`` if recorded, else ``depth``.

    Under surface waves the pressure at the drifter is not that of its depth below the
    moving surface (:meth:`drifter.sea.Sea.pressure_depth`); a float holds a pressure.
    """
    return np.asarray(result.series.get("pressure_depth", result.depth))


def hold_metrics(result: Any, mask: np.ndarray, params: DrifterParams) -> dict[str, Any]:
    """Metrics of a hold: of :func:`measured_depth` against the setpoint over the samples of ``mask``.

    Parameters
    ----------
    result : Result
    mask : ndarray of bool, shape (n,)
        The samples of the hold (one per sample of ``result``).
    params : DrifterParams
        The drifter as it is (its actuator's energy).

    Returns
    -------
    dict
        ``p95_m`` (95th percentile of ``|d - r|``), ``rmse_m``, ``max_abs_m``;
        ``starts_per_h`` and ``energy_j_per_h`` over the intervals the masked samples
        begin; ``endurance_h``, the hours the battery lasts at that energy
        (:func:`drifter.energy.endurance_hours`); ``hold_h`` those intervals' length [h];
        ``surfaced`` (:func:`surfaced`, of the whole run).
    """
    n = len(result.t) - 1
    err = np.abs(measured_depth(result) - np.asarray(result.setpoint))[mask]
    if err.size == 0:
        raise ValueError("no sample to measure the hold on: the hold is shorter than a sample")
    inner = np.asarray(mask)[:n]
    hours = float(np.sum(np.diff(result.t)[inner])) / 3600.0
    part = Result({k: np.asarray(v)[:n][inner] for k, v in result.series.items()}, result.meta)
    energy = actuator_energy(part, params) / max(hours, 1e-12)
    return {
        "p95_m": float(np.percentile(err, 95)),
        "rmse_m": float(np.sqrt(np.mean(err**2))),
        "max_abs_m": float(err.max()),
        "starts_per_h": float(np.nansum(np.asarray(result.starts)[:n][inner])) / max(hours, 1e-12),
        "energy_j_per_h": energy,
        "endurance_h": endurance_hours(energy),
        "surfaced": surfaced(result.depth, result.setpoint),
        "hold_h": hours,
    }
