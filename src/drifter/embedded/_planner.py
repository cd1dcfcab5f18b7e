"""The C hold planner's configuration: the ``DRIFTER_PLANNER_*`` constants of a
:class:`~drifter.planner.HoldPlanner`.

The C (``csrc/drifter_planner.c``) is the planner in still and in moving water: its forecast
(``drifter_forecast``) carries the water's motion as the waves EKF forecasts it
(:class:`~drifter.estimators.ekf.EKF` with ``water = "waves"`` and the ``heave``: the water's
velocity and its quadrature, the waves' frequency and the push per metre of heave), and while
that forecast moves the C plans as the Python does (the moving band, the settings about the
neutral point the push moves, the finer search of ``HoldPlanner._refine``); still water is its
forecast of zero, and random ("ou") water a decaying forecast with the spread of its
unforecast motion (``random_spread``), in ``random_band``. The pilot's C fills the forecast
from its estimator's leading filter, which this module cannot see. Every option of
:class:`~drifter.planner.PlannerOptions` is ported, the starts budget included. The planner's
constant arrays (the net settings, the kicks) are written as NumPy computes them, and the
sizes of the C's working memory (the plans of one sample, the ring of start times, the holds
of up to a horizon's samples) are the largest the planner can need.
"""

from __future__ import annotations

import math

import numpy as np

from drifter import planner as hold

__all__ = ["SOURCES", "constants"]

SOURCES: tuple[str, ...] = ("drifter_planner.h", "drifter_planner.c", "drifter_physics.h")

_PREFIX = "DRIFTER_PLANNER_"
# The drifter's parameters the planner reads (its device rates and on-times, end stops, mechanics).
_PARAMS = ("m", "k", "k_uF", "k_p", "k_pq", "k_dp", "dp0", "u_min", "u_max", "pump_min_on", "valve_min_on")
_OPTIONS = ("band_min", "band_max", "pulse_factor", "smallest_move", "gain", "excursion", "recover",
            "capture", "capture_std", "min_hold", "release", "release_min", "adapt_gain", "window", "settle")


def _kick_count(planner: hold.HoldPlanner) -> int:
    """The most kicks a sample's plans can have: those of the smallest ``kick_min``.

    ``kick_min`` (the larger of the smallest pump and valve moves) is at least the pump's,
    and the valve's at the surface (its rate grows with depth); the kicks kept, ``kick_min
    * _KICKS`` up to at most ``max(_KICK_MAX, 2 kick_min)`` (:meth:`HoldPlanner._kick_ceiling
    <drifter.planner.HoldPlanner._kick_ceiling>`), are fewer the larger ``kick_min`` is.
    """
    o, p = planner.options, planner.params
    least = max(hold.safe_move(p, -1.0, 0.0, o.pulse_factor, o.smallest_move),
                hold.safe_move(p, 1.0, 0.0, o.pulse_factor, o.smallest_move))
    kicks = np.asarray(hold._KICKS, dtype=float)
    count = int(np.count_nonzero(least * kicks <= max(hold._KICK_MAX, 2.0 * least)))
    # One more against the rounding of single precision at the limit.
    return min(count + 1, kicks.size)


def constants(planner: object) -> dict[str, float | int | bool | tuple[float, ...]]:
    """The ``DRIFTER_PLANNER_*`` macros of ``planner``, a :class:`~drifter.planner.HoldPlanner`.

    Parameters
    ----------
    planner : HoldPlanner
        The pilot's planner (``make_pilot(...).planner``): its params, sample time and
        effective options.

    Returns
    -------
    dict
        Macro name -> value (the arrays as tuples), for :func:`drifter.embedded.build.write_config`.

    Raises
    ------
    ValueError
        For another planner, or a horizon, sample time or candidate set the C cannot size.
    """
    if type(planner) is not hold.HoldPlanner:
        raise ValueError(f"the C planner is drifter.planner.HoldPlanner; {type(planner).__name__} is not "
                         f"implemented in C")
    o, p, dt = planner.options, planner.params, float(planner.dt)
    steps = int(math.ceil(o.horizon / dt))
    if not (math.isfinite(dt) and dt > 0.0 and steps >= 1):
        raise ValueError(f"planner sample time dt = {dt!r} s with horizon = {o.horizon!r} s is not "
                         f"implemented in C")
    net = tuple(float(x) for x in np.asarray(hold._NET, dtype=float))
    kicks = tuple(float(x) for x in np.asarray(hold._KICKS, dtype=float))
    # A plan keeps its target and its kick in a byte each.
    if len(net) > 255 or 2 * len(kicks) > 127:
        raise ValueError(f"{len(net)} net settings and {len(kicks)} kicks are not implemented in C "
                         "(at most 255 and 63)")
    budget = o.starts_per_hour is not None
    band = o.band if o.band is not None else hold.default_band(p, dt, o.pulse_factor, o.smallest_move)
    values: dict[str, float | int | bool | tuple[float, ...]] = {
        "DT": dt,
        # A sample time of 1 s: a product by it is the number itself.
        "UNIT_DT": dt == 1.0,
        "STEPS": steps,
        "HORIZON": float(o.horizon),
        "DEFAULT_BAND": o.band is None,
        "BAND": float(band),
        # The effective band while the forecast carries moving water.
        "MOVING_BAND": float(planner.moving_band),
        # The band in random water, and the capture's wider gate on the net's std there.
        "RANDOM_BAND": float(o.random_band),
        "RANDOM_STD_FACTOR": float(hold.RANDOM_STD_FACTOR),
        # The effective look-ahead (the device's default, or the option).
        "REPLAN": float(planner.replan),
        # The effective capture and release speeds (the device's defaults, or the options).
        "CAPTURE_SPEED": float(planner.capture_speed),
        "RELEASE_SPEED": float(planner.release_speed),
        "CYCLE": float(hold.CYCLE),
        "BAND_LOW": float(hold.BAND_RANGE[0]),
        "BAND_HIGH": float(hold.BAND_RANGE[1]),
        "BUDGET": budget,
        "STARTS_PER_HOUR": float(o.starts_per_hour) if budget else 0.0,
        "NET": net,
        "NET_N": len(net),
        "KICKS": kicks,
        "KICKS_N": len(kicks),
        "KICK_SPAN": float(hold._KICK_SPAN),
        "KICK_MAX": float(hold._KICK_MAX),
        "NOMINAL": float(hold._NOMINAL),
        "TIE": float(hold._TIE),
        "TOP": int(hold._TOP),
        # The settings of the finer grid of a search in moving water (HoldPlanner._refine).
        "FINE": int(hold._FINE),
        # Single moves and, per kick, the returns: each at most one per net setting.
        "PLANS": len(net) * (1 + 2 * _kick_count(planner)),
        # The last moves a budget's rate is measured on, one more while a new one is counted.
        "COUNT": int(o.count),
        "MEASURED": int(hold._MEASURED),
        "RING": int(o.count) + 1 if budget else 1,
    }
    values.update({name.upper(): float(getattr(o, name)) for name in _OPTIONS})
    values.update({name.upper(): float(getattr(p, name)) for name in _PARAMS})
    return {_PREFIX + name: value for name, value in values.items()}
