"""The drifter's physical laws, written once: drag, buoyancy, valve and pump rates, the surface.

Every part of drifter (the plant, the controllers' models, identification, the physical
limit) calls these functions, so a changed law is changed here alone. The functions
take plain coefficients rather than a :class:`~drifter.params.DrifterParams`, because
identification evaluates them at trial values, and they accept Python floats, NumPy
arrays and CasADi symbols alike (the same expression serves the plant's integrator,
a vectorised prediction and a nonlinear program).

Laws (paper eq. 1-8; ``docs/model.md``)
---------------------------------------
- buoyancy: net downward force ``k_uF u`` [N] for actuator output ``u`` [unit];
- drag: ``k v |v|`` [N], quadratic in the velocity relative to the water;
- motion: ``m dv/dt = k_uF u - k v |v|``;
- valve (sink): oil flows back at ``f(d) = k_pq sqrt(max(0, k_dp d + dp0))`` [unit/s],
  driven by the pressure difference across the valve, which grows with depth;
- pump (rise): a constant rate ``k_p`` [unit/s];
- surface: depth is never negative; a drifter that rises to ``d = 0`` stops there;
- buoyancy realities: the neutral point is offset from ``u = 0``, and moves with depth as
  trapped air compresses (Boyle) and the hull is squeezed (:func:`depth_force`).

The closed-form mechanics of the exact plant (:mod:`drifter.plant.mechanics`) are the
solutions of this quadratic drag law; a different law would need the plant's numerical
branch alone.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

P_ATM = 0.101325  # atmospheric pressure [MPa]
G = 9.81  # gravitational acceleration [m/s^2]
# Steepness ks of the paper's sigmoid S(x) = tanh(ks x / 2) standing for sgn x (eq. 14-15)
# [1/unit in the actuator terms, s/m in the drag]: the smoothed plant's and the controllers'
# models' default.
SIGMOID_STEEPNESS = 100.0

__all__ = [
    "G",
    "P_ATM",
    "SIGMOID_STEEPNESS",
    "acceleration",
    "actuator_move",
    "air_force",
    "depth_force",
    "hull_force",
    "drag",
    "drag_on_branch",
    "drag_sigmoid",
    "drag_sigmoid_slope",
    "drag_slope",
    "project_surface",
    "valve_pressure",
    "valve_rate",
    "valve_rate_slope",
]


def drag(v: Any, k: float) -> Any:
    """Quadratic drag ``k v |v|`` [N] (or [m/s^2] with ``k`` per unit mass), signed like ``v``."""
    return k * v * abs(v)


def drag_on_branch(v: Any, k: float, sign: float) -> Any:
    """The drag law on a piece of motion where ``sign(v) = sign``: ``sign k v^2``.

    Equal to :func:`drag` wherever ``v`` has that sign, and continued smoothly through
    ``v = 0``; integrators use it between located velocity reversals, where the kink of
    ``v |v|`` would spoil their error control.
    """
    return sign * k * v * v


def drag_slope(v: Any, k: float) -> Any:
    """``d(drag)/dv = 2 k |v|`` [N s/m]."""
    return 2.0 * k * abs(v)


def drag_sigmoid(v: float, k: float, ks: float) -> float:
    """The paper's smoothed drag (eq. 15): ``k v^2 S(v)``, ``S(v) = tanh(ks v / 2)`` for ``sgn v``."""
    return k * v * v * math.tanh(0.5 * ks * v)


def drag_sigmoid_slope(v: float, k: float, ks: float) -> float:
    """``d(drag_sigmoid)/dv = k (2 v S(v) + v^2 S'(v))``, ``S' = (ks / 2)(1 - S^2)``."""
    s = math.tanh(0.5 * ks * v)
    return k * (2.0 * v * s + v * v * 0.5 * ks * (1.0 - s * s))


def acceleration(v: Any, u: Any, m: float, k: float, k_uF: float) -> Any:
    """``dv/dt = (k_uF u - k v|v|) / m`` [m/s^2], positive down."""
    return (k_uF * u - drag(v, k)) / m


def valve_pressure(depth: Any, k_dp: float, dp0: float, floor: float = 0.0) -> Any:
    """Pressure difference across the valve [MPa], ``max(floor, k_dp d + dp0)``.

    ``floor`` > 0 keeps the square root of :func:`valve_rate` differentiable for a
    nonlinear-program solver (the rate it adds, ``k_pq sqrt(floor)``, is negligible).
    """
    q = k_dp * depth + dp0
    if isinstance(q, float):  # Python or NumPy scalar
        return q if q > floor else floor
    if isinstance(q, np.ndarray):
        return np.maximum(q, floor)
    import casadi

    return casadi.fmax(q, floor)


def valve_rate(depth: Any, k_pq: float, k_dp: float, dp0: float, floor: float = 0.0) -> Any:
    """Valve flow rate ``f(d) = k_pq sqrt(max(0, k_dp d + dp0))`` [unit/s] at ``depth`` [m].

    Parameters
    ----------
    depth : float, ndarray or CasADi expression
        Depth [m], positive down.
    k_pq : float
        Pressure-flow coefficient [unit/s/sqrt(MPa)].
    k_dp : float
        Depth-pressure conversion [MPa/m].
    dp0 : float
        Pressure difference at the surface [MPa]; negative: no flow above ``-dp0 / k_dp``.
    floor : float
        Smallest pressure difference [MPa] under the root (see :func:`valve_pressure`).
    """
    q = k_dp * depth + dp0
    if isinstance(q, float):  # the plants' hot path (Python or NumPy scalars): inline
        return k_pq * math.sqrt(q if q > floor else floor)
    q = valve_pressure(depth, k_dp, dp0, floor)
    if isinstance(q, np.ndarray):
        return k_pq * np.sqrt(q)
    import casadi

    return k_pq * casadi.sqrt(q)


def valve_rate_slope(depth: float, k_pq: float, k_dp: float, dp0: float) -> float:
    """``df/dd`` [unit/s/m] of :func:`valve_rate`; 0 where no oil flows."""
    q = k_dp * depth + dp0
    return k_pq * k_dp / (2.0 * math.sqrt(q)) if q > 0.0 else 0.0


def project_surface(depth: Any, velocity: Any) -> tuple[Any, Any]:
    """The surface as a constraint: a drifter above ``d = 0``, or rising at it, rests on it.

    Floats or arrays of equal shape; returns ``(depth, velocity)``. Used where the
    surface is enforced after each integrator step (the paper-style plant variants,
    identification); the exact plant locates the contact instead.
    """
    if isinstance(depth, np.ndarray):
        out = (depth < 0.0) | ((depth == 0.0) & (velocity < 0.0))
        return np.where(out, 0.0, depth), np.where(out, 0.0, velocity)
    if depth < 0.0 or (depth == 0.0 and velocity < 0.0):
        return 0.0, 0.0
    return depth, velocity


def air_force(depth: Any, k_dp: float, air_volume: float) -> Any:
    """Downward force [N] from trapped air compressed at ``depth`` [m] (isothermal Boyle).

    ``air_volume`` [mL] at the surface shrinks to ``V0 p_atm / (p_atm + k_dp d)``; the
    buoyancy lost is ``rho g (V0 - V(d))`` with ``rho g = k_dp`` [MPa/m = 1e6 N/m^3], so
    ``k_dp [MPa/m] * V [mL]`` is in N. 15 mL lose about 0.074 N (9 units) by 10 m.
    """
    return k_dp * air_volume * (1.0 - P_ATM / (P_ATM + k_dp * depth))


def hull_force(depth: Any, k_dp: float, hull_volume: float, compressibility: float) -> Any:
    """Downward force [N] from the hull squeezed at ``depth`` [m].

    The hull of ``hull_volume`` [L] loses ``compressibility`` [1/MPa] of its volume per
    MPa of gauge pressure ``k_dp d``: ``rho g V_h gamma k_dp d`` = ``1e3 k_dp^2 V_h gamma d``
    [N]. (The water's own compressibility enters with the sea's density profile.)
    """
    return 1e3 * k_dp * k_dp * hull_volume * compressibility * depth


def depth_force(depth: Any, k_dp: float, air_volume: float, hull_volume: float,
                compressibility: float) -> Any:
    """The downward force [N] a drifter gains with depth: :func:`air_force` + :func:`hull_force`."""
    return air_force(depth, k_dp, air_volume) + hull_force(depth, k_dp, hull_volume, compressibility)


def actuator_move(u: float, u_c: float, dt: float, up_rate: float, down_rate: float,
                  up_min: float = 0.0, down_min: float = 0.0) -> tuple[float, float]:
    """The actuator's law over ``dt`` [s]: the device runs at full rate toward ``u_c`` and stops there.

    ``up_rate`` is the valve's rate [unit/s] (raising ``u``), ``down_rate`` the pump's;
    ``up_min`` and ``down_min`` [s] their minimum on-times: a started device runs at least
    that long, past a closer target. Returns ``(u at the end, time the device ran [s])``.
    The valve's depth dependence within the interval is left to the caller (the exact
    plant integrates it). CasADi expressions give the same law as an expression (for a
    filter's Jacobian).
    """
    gap = u_c - u
    if not isinstance(gap, int | float):
        return _actuator_move_expression(u, gap, dt, up_rate, down_rate, up_min, down_min)
    if gap == 0.0:
        return u, 0.0
    rate, least = (up_rate, up_min) if gap > 0.0 else (down_rate, down_min)
    if rate <= 0.0:
        return u, dt
    run = min(max(abs(gap) / rate, least), dt)
    return u + math.copysign(rate * run, gap), run


def _actuator_move_expression(u: Any, gap: Any, dt: Any, up_rate: Any, down_rate: Any, up_min: Any,
                              down_min: Any) -> tuple[Any, Any]:
    """:func:`actuator_move` on CasADi expressions: its branches as ``if_else``."""
    import casadi

    up = gap > 0.0
    rate, least = casadi.if_else(up, up_rate, down_rate), casadi.if_else(up, up_min, down_min)
    run = casadi.fmin(casadi.fmax(casadi.fabs(gap) / casadi.fmax(rate, 1e-300), least), dt)
    run = casadi.if_else(gap == 0.0, 0.0, casadi.if_else(rate <= 0.0, dt, run))
    return u + casadi.sign(gap) * rate * run, run
