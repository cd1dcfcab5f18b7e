"""The drifter at full actuator rate: the bang-bang right-hand sides both solvers share.

The laws themselves are :mod:`drifter.physics` (``docs/model.md``); this module only
puts them together for one device running at its full rate, ``+1`` the valve
(``du/dt = f(d)``, sinking) or ``-1`` the pump (``du/dt = -k_p``, rising), and checks
that a limit is well posed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from drifter import physics
from drifter.params import DrifterParams

__all__ = [
    "PUMP",
    "VALVE",
    "arc_field",
    "arc_rhs",
    "check_problem",
    "device_rate",
    "first_device",
    "guess_duration",
    "half_width",
    "open_reach_time",
    "valve_open_reach_time",
]

VALVE = 1
PUMP = -1


def first_device(r: float, d0: float) -> int:
    """The device that starts the move: the valve for a dive, the pump for an ascent."""
    return VALVE if r > d0 else PUMP


def half_width(r: float, band: float | None, d0: float) -> float:
    """Half-width [m] of the band ``|d - r| <= band |r - d0|`` (0 for rest at ``r``)."""
    if band is None:
        return 0.0
    return band * abs(r - d0)


def device_rate(params: DrifterParams, device: int, depth: float) -> float:
    """``du/dt`` [unit/s] with ``device`` at full rate at ``depth`` [m]."""
    p = params
    return physics.valve_rate(depth, p.k_pq, p.k_dp, p.dp0) if device == VALVE else -p.k_p


def arc_field(params: DrifterParams, device: int, x: np.ndarray) -> np.ndarray:
    """``dx/dt`` (3,) at the state ``x = (d, v, u)`` with ``device`` at full rate."""
    p = params
    d, v, u = float(x[0]), float(x[1]), float(x[2])
    return np.array([v, physics.acceleration(v, u, p.m, p.k, p.k_uF), device_rate(p, device, d)])


def arc_rhs(params: DrifterParams, device: int) -> Callable[[float, np.ndarray], np.ndarray]:
    """:func:`arc_field` as a right-hand side ``f(t, x)`` for :func:`scipy.integrate.solve_ivp`."""
    return lambda _t, x: arc_field(params, device, x)


def open_reach_time(r: float, d0: float, params: DrifterParams) -> float:
    """First time [s] the drifter reaches ``r`` from rest at ``d0`` with its device wide open.

    For initial guesses only (the end stops are ignored); 1e4 s if never within 1e4 s.
    """
    def reached(_t: float, x: np.ndarray) -> float:
        return x[0] - r

    reached.terminal = True
    sol = solve_ivp(arc_rhs(params, first_device(r, d0)), (0.0, 1e4), [d0, 0.0, 0.0],
                    events=reached, rtol=1e-8, atol=1e-10)
    return float(sol.t_events[0][0]) if sol.t_events[0].size else 1e4


def guess_duration(r: float, d0: float, params: DrifterParams) -> float:
    """A travel time [s] for initial guesses: the wide-open reach time plus 40 % to stop."""
    return 1.4 * open_reach_time(r, d0, params)


def valve_open_reach_time(r: float, params: DrifterParams | None = None) -> float:
    """First time [s] the drifter reaches ``r`` [m] with the valve wide open from rest at the surface.

    A plain forward simulation (no control), for the statement "with the valve wide open
    from t = 0 the drifter first reaches 10 m only at 87.7 s". The valve stops at the end
    stop ``u_max``, after which the drifter coasts at constant buoyancy. ``inf`` if never.
    """
    p = params or DrifterParams()

    def reached(_t: float, x: np.ndarray) -> float:
        return x[0] - r

    def full(_t: float, x: np.ndarray) -> float:
        return x[2] - p.u_max

    reached.terminal = True
    full.terminal = True
    sol = solve_ivp(arc_rhs(p, VALVE), (0.0, 1e5), [0.0, 0.0, 0.0], events=(reached, full),
                    rtol=1e-11, atol=1e-12, method="DOP853")
    if sol.t_events[0].size:
        return float(sol.t_events[0][0])
    if sol.t_events[1].size:  # at u_max: terminal velocity, reaches r linearly
        t1, (d1, v1, _) = sol.t_events[1][0], sol.y_events[1][0]
        coast = solve_ivp(lambda _t, x: [x[1], physics.acceleration(x[1], p.u_max, p.m, p.k, p.k_uF)],
                          (t1, t1 + 1e5), [d1, v1], events=lambda _t, x: x[0] - r,
                          rtol=1e-11, atol=1e-12)
        if coast.t_events[0].size:
            return float(coast.t_events[0][0])
    return math.inf


def check_problem(r: float, band: float | None, d0: float, params: DrifterParams) -> None:
    """Refuse, with a ``ValueError`` saying why, a limit that is not defined or not reachable.

    A dive needs oil to flow through the valve at the start: from rest with ``u = 0`` at a
    depth where ``f(d0) = 0`` (``dp0 < 0``, ``d0 <= -dp0 / k_dp``) the actuator can only
    pump, the drifter can only rise, and no deeper setpoint is ever reached.
    """
    if not (math.isfinite(r) and r >= 0):
        raise ValueError(f"setpoint r must be finite and >= 0 m, got {r!r}")
    if not (math.isfinite(d0) and d0 >= 0):
        raise ValueError(f"start depth d0 must be finite and >= 0 m, got {d0!r}")
    for name, depth in (("setpoint r", r), ("start depth d0", d0)):
        if depth > params.max_depth:
            raise ValueError(f"{name} = {depth:g} m is beyond the drifter's rated depth "
                             f"(max_depth = {params.max_depth:g} m)")
    if r == d0:
        raise ValueError(f"setpoint r ({r}) equals the start depth: the minimum time is 0")
    if band is not None and not (0.0 < band < 1.0):
        raise ValueError(f"band must be a fraction in (0, 1) or None, got {band!r}")
    p = params
    if r > d0 and physics.valve_pressure(d0, p.k_dp, p.dp0) <= 0.0:
        raise ValueError(
            f"a dive from d0 = {d0:g} m is not reachable: with dp0 = {p.dp0:g} MPa the valve "
            f"passes no oil above {-p.dp0 / p.k_dp:.4g} m, so the drifter cannot start sinking "
            "(start deeper, d0 > that depth)")
