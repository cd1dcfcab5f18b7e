"""The bang-bang shooting solve: arc durations as unknowns, switches at their exact times.

The control is bang-bang (valve wide open, pump on, alternately, starting with the valve
for a dive); each arc is integrated with scipy on the laws of :mod:`drifter.physics`
(:mod:`drifter.limits.model`). An arc whose device drives the actuator into its end stop
(the valve filling the bladder to ``u_max`` on a dive deeper than about 48 m, the pump
emptying it to ``u_min`` on a long ascent) goes on at the stop: the device runs, the
actuator stays, the drifter coasts. That is the time-optimal control there (the actuator
pressed against the bound it pushes towards), and the same arc sequence still holds.

The rest problem (3 arcs: valve, pump, valve) is a square root-finding problem; the band
problem (5 arcs) minimises the band-entry time with SLSQP under the constraints that every
local extremum of ``d`` after the entry (the zeros of ``v``) and the final depth are in the
band (its shallow half cut at the surface) and the final state is at rest: the band holds
on the continuous path. Both use exact derivatives w.r.t. the arc durations (see
:func:`simulate_arcs`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize, root

from drifter import physics
from drifter.limits.model import (
    VALVE,
    arc_field,
    check_problem,
    device_rate,
    first_device,
    guess_duration,
    half_width,
)
from drifter.params import DrifterParams

__all__ = ["SETTINGS", "ArcPath", "ShootingSettings", "arcs_from_direct", "simulate_arcs",
           "solve_shooting"]


@dataclass(frozen=True)
class ShootingSettings:
    """Integrator and optimiser settings of the shooting solve (all part of the cache key).

    Attributes
    ----------
    rtol, atol : float
        DOP853 tolerances of the path and its sensitivities.
    root_xtol : float
        Step tolerance [s] of the rest problem's root finder.
    ftol, maxiter : float, int
        SLSQP's tolerance and iteration limit for the band problem.
    stall_iterates, stall_T : int, float
        SLSQP ends once ``T`` is unchanged to ``stall_T`` [s] over ``stall_iterates``
        feasible iterates.
    """

    rtol: float = 1e-10
    atol: float = 1e-11
    root_xtol: float = 1e-13
    ftol: float = 1e-9
    maxiter: int = 100
    stall_iterates: int = 6
    stall_T: float = 1e-11


SETTINGS = ShootingSettings()


def _sens_rhs(params: DrifterParams, device: int, n: int, stopped: bool = False):
    """Full-rate arc of ``device`` with the sensitivities to ``n`` arc durations.

    The state is ``[d, v, u, S (3 x n, row-major)]``, ``S = dx/dtau``; within an arc
    ``dS/dt = J(x) S`` with ``J`` the Jacobian of the arc's right-hand side (continuous
    across ``v = 0``: ``d(v|v|)/dv = 2|v|``, so no restart is needed there). ``stopped``:
    the actuator is at the end stop the device drives it to, so ``u`` and its
    sensitivities stay.
    """
    p = params
    c_u = p.k_uF / p.m

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        d, v, u = float(y[0]), float(y[1]), float(y[2])
        drate = physics.valve_rate_slope(d, p.k_pq, p.k_dp, p.dp0) if device == VALVE else 0.0
        s_d, s_v, s_u = y[3:3 + n], y[3 + n:3 + 2 * n], y[3 + 2 * n:]
        out = np.empty_like(y)
        out[0], out[1] = v, physics.acceleration(v, u, p.m, p.k, p.k_uF)
        out[3:3 + n] = s_v
        out[3 + n:3 + 2 * n] = c_u * s_u - physics.drag_slope(v, p.k / p.m) * s_v
        if stopped:
            out[2], out[3 + 2 * n:] = 0.0, 0.0
        else:
            out[2], out[3 + 2 * n:] = device_rate(p, device, d), drate * s_d
        return out

    return rhs


def _stop(params: DrifterParams, device: int) -> float:
    """The end stop [unit] ``device`` drives the actuator towards."""
    return params.u_max if device == VALVE else params.u_min


def _at_stop(params: DrifterParams, device: int, u: float) -> bool:
    return u >= params.u_max if device == VALVE else u <= params.u_min


def _field(params: DrifterParams, device: int, x: np.ndarray, stopped: bool) -> np.ndarray:
    """:func:`~drifter.limits.model.arc_field`, with ``du/dt = 0`` when at the device's stop."""
    f = arc_field(params, device, x)
    if stopped:
        f[2] = 0.0
    return f


@dataclass
class ArcPath:
    """Events and end of a bang-bang arc sequence, with derivatives w.r.t. the durations.

    ``turns``: ``(time, state (3,), dstate/dtau (3, n))`` at the zeros of ``v``;
    ``t_edge`` and ``dt_edge`` (n,): first crossing of the edge depth (inf, zeros if none);
    ``x`` (3,) and ``dx`` (3, n): the final state; ``u_range``: the lowest and highest
    actuator value [unit] on the path (within the end stops: an arc stops at them).
    """

    turns: list[tuple[float, np.ndarray, np.ndarray]]
    t_edge: float
    dt_edge: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    u_range: tuple[float, float]


def simulate_arcs(arcs: Sequence[float], first: int, x0: Sequence[float],
                  params: DrifterParams, edge: float | None = None) -> ArcPath:
    """Integrate alternating full-rate arcs, locating events on the exact path.

    The derivatives w.r.t. the arc durations come from forward sensitivities
    ``S = dx/dtau`` (variational equation within an arc) and the switching-time formula:
    at the end ``s_k`` of arc ``k`` the field jumps from ``f_k`` to ``f_{k+1}``, which adds
    ``(f_k - f_{k+1})(x(s_k))`` to the columns ``i <= k`` (duration ``i`` moves every later
    switch). Exact gradients replace finite differences in the optimiser. Reaching an end
    stop is a state event ``u = u_stop``: its time moves with the durations, and the same
    jump rule applies there (the field loses ``du/dt``), which zeroes ``du/dtau`` from then on.

    Parameters
    ----------
    arcs : sequence of float
        Arc durations [s] (negative ones count as 0).
    first : int
        Device of the first arc, +1 valve or -1 pump; the devices alternate.
    x0 : sequence of float
        Start state ``(d, v, u)``.
    params : DrifterParams
    edge : float, optional
        Depth [m] whose first crossing is located (the band's near edge).
    """
    n = len(arcs)
    y = np.concatenate([np.asarray(x0, dtype=float), np.zeros(3 * n)])
    path = ArcPath([], math.inf, np.zeros(n), y[:3], y[3:].reshape(3, n), (float(y[2]), float(y[2])))
    t, device = 0.0, first
    for j, tau in enumerate(arcs):
        stopped = _at_stop(params, device, y[2])
        end = t + max(float(tau), 0.0)
        while t < end:
            y, t, stopped = _integrate(params, device, n, stopped, y, t, end, edge, path)
        # Switch j: the field jumps (the end of the last arc is the end time, field -> 0).
        after = np.zeros(3)
        if j < n - 1:
            after = _field(params, -device, y[:3], _at_stop(params, -device, y[2]))
        jump = _field(params, device, y[:3], stopped) - after
        y[3:].reshape(3, n)[:, :j + 1] += jump[:, None]
        device = -device
    path.x, path.dx = y[:3].copy(), y[3:].reshape(3, n).copy()
    return path


def _integrate(params: DrifterParams, device: int, n: int, stopped: bool, y: np.ndarray, t: float,
               end: float, edge: float | None, path: ArcPath) -> tuple[np.ndarray, float, bool]:
    """One piece of an arc from ``t`` towards ``end`` [s]: to ``end``, or to the end stop
    (then stopped, the state-event jump applied). Records turns, the edge and ``u``'s range."""

    def v_zero(_t: float, s: np.ndarray) -> float:
        return s[1]

    def at_edge(_t: float, s: np.ndarray) -> float:
        return s[0] - (edge if edge is not None else -1.0)

    def at_stop(_t: float, s: np.ndarray) -> float:
        return s[2] - _stop(params, device)

    at_stop.terminal = True
    events = (v_zero, at_edge) if stopped else (v_zero, at_edge, at_stop)
    sol = solve_ivp(_sens_rhs(params, device, n, stopped), (t, end), y, method="DOP853",
                    rtol=SETTINGS.rtol, atol=SETTINGS.atol, events=events)
    path.turns += [(float(te), ye[:3], ye[3:].reshape(3, n)) for te, ye in
                   zip(sol.t_events[0], sol.y_events[0], strict=True) if te > t]
    if edge is not None and math.isinf(path.t_edge) and sol.t_events[1].size:
        ye = sol.y_events[1][0]
        path.t_edge = float(sol.t_events[1][0])
        path.dt_edge = -ye[3:3 + n] / ye[1]
    y = sol.y[:, -1].copy()
    lo, hi = path.u_range
    path.u_range = (min(lo, float(sol.y[2].min())), max(hi, float(sol.y[2].max())))
    if stopped or sol.status != 1:  # to the end of the arc
        return y, end, stopped
    # At the stop at t_s: dt_s/dtau = -S_u / (du/dt), and S += (f_before - f_after) dt_s/dtau.
    y[2] = _stop(params, device)
    S = y[3:].reshape(3, n)
    before = _field(params, device, y[:3], False)
    S += np.outer(before - _field(params, device, y[:3], True), -S[2] / before[2])
    return y, float(sol.t[-1]), True


def solve_shooting(
    r: float,
    band: float | None,
    params: DrifterParams | None = None,
    d0: float = 0.0,
    guess: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Bang-bang shooting over arc durations, switches at exact times.

    Parameters
    ----------
    r, band, params, d0
        As in :func:`drifter.limits.solve_direct`.
    guess : sequence of float, optional
        Initial arc durations [s]: 3 for rest, 5 for a band (alternating, starting with
        the valve for a dive, the pump for an ascent).

    Returns
    -------
    dict
        ``T`` [s] (the limit), ``arcs``, ``T_end`` [s], ``success``, ``x_end`` (3,).
    """
    p = params or DrifterParams()
    check_problem(r, band, d0, p)
    first = first_device(r, d0)
    x0 = [d0, 0.0, 0.0]
    n_arcs = 3 if band is None else 5
    g = np.asarray(guess if guess is not None else _default_arcs(r, d0, p, n_arcs), dtype=float)
    if g.size != n_arcs:
        raise ValueError(f"guess must have {n_arcs} arc durations, got {g.size}")
    if band is None:
        arcs, success = _shoot_rest(g, first, x0, r, p)
        T = float(arcs.sum())
    else:
        arcs, success, T = _shoot_band(g, first, x0, r, half_width(r, band, d0), d0, p)
    path = simulate_arcs(arcs, first, x0, p)
    return {"T": T, "arcs": tuple(float(a) for a in arcs), "T_end": float(arcs.sum()),
            "success": success, "x_end": path.x}


def _shoot_rest(g: np.ndarray, first: int, x0: list[float], r: float,
                p: DrifterParams) -> tuple[np.ndarray, bool]:
    """Solve ``x(sum tau) = (r, 0, 0)`` for 3 arc durations; returns arcs, converged."""
    scale = np.array([1.0, 10.0, 0.1])

    def residual(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        path = simulate_arcs(np.abs(tau), first, x0, p)
        return scale * (path.x - [r, 0.0, 0.0]), scale[:, None] * path.dx * np.sign(tau)

    sol = root(residual, g, jac=True, method="hybr", options={"xtol": SETTINGS.root_xtol})
    success = bool(sol.success) and float(np.max(np.abs(residual(sol.x)[0]))) < 1e-7
    return np.abs(sol.x), success


def _shoot_band(g: np.ndarray, first: int, x0: list[float], r: float, width: float, d0: float,
                p: DrifterParams) -> tuple[np.ndarray, bool, float]:
    """Minimise the band-entry time over 5 arc durations (SLSQP); returns arcs, ok, T.

    The band's shallow half is cut at the surface (``d >= 0``): a wide band near the
    surface would otherwise let the path turn above it.
    """
    edge = r - width if r > d0 else r + width
    above = min(width, r)  # the half-width above r, to the surface at most

    def evaluate(tau: np.ndarray) -> tuple[tuple[float, np.ndarray], ...]:
        path = simulate_arcs(tau, first, x0, p, edge)
        x, dx = path.x, path.dx
        t_in, dt_in = path.t_edge, path.dt_edge
        if not math.isfinite(t_in):  # never entered: steer towards r
            t_in = float(np.sum(tau)) + abs(r - x[0])
            dt_in = 1.0 - np.sign(r - x[0]) * dx[0]
        ext = [(s[0], ds[0]) for te, s, ds in path.turns if te >= t_in] + [(x[0], dx[0])]
        depth = np.array([e[0] for e in ext])
        ddepth = np.array([e[1] for e in ext])
        ineq = np.where(depth >= r, width, above) - np.abs(depth - r)
        dineq = -np.sign(depth - r)[:, None] * ddepth
        # Pad to a fixed length: SLSQP needs a constant number of constraints.
        order = np.argsort(ineq, kind="stable")[:6]
        pad = max(0, 6 - order.size)
        ineq = np.concatenate([ineq[order], np.full(pad, width)])
        dineq = np.vstack([dineq[order], np.zeros((pad, tau.size))])
        scale = np.array([10.0, 0.1])
        return (t_in, dt_in), (ineq, dineq), (scale * x[1:], scale[:, None] * dx[1:])

    memo: dict[bytes, tuple[tuple[float, np.ndarray], ...]] = {}

    def cached(tau: np.ndarray) -> tuple[tuple[float, np.ndarray], ...]:
        key = np.asarray(tau, dtype=float).tobytes()
        if key not in memo:
            memo[key] = evaluate(np.asarray(tau, dtype=float))
        return memo[key]

    recent: list[float] = []

    def stop_when_stalled(tau: np.ndarray) -> None:
        """End SLSQP once it stalls at a feasible point.

        On this degenerate problem (the last arcs barely move ``T``) SLSQP often never
        meets its own test and runs to ``maxiter`` at an unchanged point; the stop is
        stricter than ``ftol``: ``T`` unchanged over the last few feasible iterates.
        """
        (t_in, _), (ineq, _), (eq, _) = cached(np.asarray(tau, dtype=float))
        ok = bool(np.all(ineq >= -1e-8) and np.all(np.abs(eq) < 1e-7))
        recent[:] = ([*recent, t_in] if ok else [])[-SETTINGS.stall_iterates:]
        if len(recent) == SETTINGS.stall_iterates and max(recent) - min(recent) < SETTINGS.stall_T:
            raise StopIteration

    res = minimize(
        lambda tau: cached(tau)[0][0], g, jac=lambda tau: cached(tau)[0][1], method="SLSQP",
        callback=stop_when_stalled,
        bounds=[(0.0, 3.0 * float(np.sum(g)))] * g.size,
        constraints=[{"type": "ineq", "fun": lambda tau: 100.0 * cached(tau)[1][0],
                      "jac": lambda tau: 100.0 * cached(tau)[1][1]},
                     {"type": "eq", "fun": lambda tau: cached(tau)[2][0],
                      "jac": lambda tau: cached(tau)[2][1]}],
        options={"ftol": SETTINGS.ftol, "maxiter": SETTINGS.maxiter},
    )
    (t_in, _), (ineq, _), (eq, _) = cached(res.x)
    # Judged on the constraints, not on SLSQP's flag (it may stop on a flat objective).
    feasible = bool(np.all(ineq >= -1e-6) and np.all(np.abs(eq) < 1e-5))
    return np.asarray(res.x), feasible, t_in


def _default_arcs(r: float, d0: float, p: DrifterParams, n: int) -> np.ndarray:
    # Typical shares of a dive's arcs (open, brake, return; then small corrections).
    T = guess_duration(r, d0, p)
    shares = [0.55, 0.13, 0.32] if n == 3 else [0.47, 0.12, 0.39, 0.02, 0.01]
    return np.asarray(shares) * T


# Both devices on for less than this fraction of an interval that starts at an end stop
# (within _AT_STOP units): a coast there (IPOPT's interior point leaves them at 1e-6 or
# so, not at 0).
_COAST = 0.01
_AT_STOP = 1e-3


def arcs_from_direct(direct: dict[str, Any], first: int, n: int,
                     params: DrifterParams | None = None) -> np.ndarray:
    """Durations [s] of ``n`` alternating arcs read off a direct solution.

    The initial guess of :func:`solve_shooting` from :func:`drifter.limits.solve_direct`'s
    ``t``, ``valve`` and ``pump``; missing arcs are 0.5 s, every arc at least 0.05 s. An
    interval at an end stop of ``params`` (default the paper's drifter) with both devices
    (almost) off is a coast there (the direct solve lets the device go once the actuator
    is at the stop) and counts whole to the current arc.
    """
    p = params or DrifterParams()
    h = np.diff(direct["t"])
    u = direct["x"][:-1, 2]
    stopped = (u >= p.u_max - _AT_STOP) | (u <= p.u_min + _AT_STOP)
    device_time = np.where(first > 0, direct["valve"], direct["pump"]) * h
    other_time = np.where(first > 0, direct["pump"], direct["valve"]) * h
    arcs: list[float] = []
    current = 0  # index parity: even = first device
    acc = 0.0
    for step, dev, oth, at_stop in zip(h, device_time, other_time, stopped, strict=True):
        if at_stop and dev + oth < _COAST * step:  # a coast: the device's residue is no switch
            acc += step
            continue
        on_first, on_other = dev > 1e-6, oth > 1e-6
        if (current % 2 == 0 and on_other and not on_first) or (
                current % 2 == 1 and on_first and not on_other):
            arcs.append(acc)
            acc = 0.0
            current += 1
        acc += dev if current % 2 == 0 else oth
    arcs.append(acc)
    arcs = (arcs + [0.5] * n)[:n]
    return np.asarray([max(a, 0.05) for a in arcs])
