"""The physical limit T*(r): the minimum time to reach a depth under the actuator's rate limits.

For a drifter starting at rest at depth ``d0`` (default the surface: ``d = 0, v = 0,
u = 0``) and a setpoint ``r``, this module computes

* ``T*rest``: the minimum time to come to rest at ``r`` (``d = r, v = 0, u = 0``: the
  state where the drifter can stay, since ``u = 0`` is neutral buoyancy);
* ``T*band`` for a band (2 % or 5 %): the minimum *settling time*, i.e. the earliest
  time ``T1`` after which the drifter stays inside ``|d - r| <= band * |r - d0|`` forever.

Model (exact actuator, paper eq. 1-8; ``docs/model.md``)::

    dd/dt = v,   dv/dt = (k_uF u - k v|v|) / m,   du/dt = w,
    -k_p <= w <= f(d),   u_min <= u <= u_max,   d >= 0.

Every rate in ``[-k_p, f(d)]`` is realisable by one device alone (the valve at a fraction
of its flow, or the pump at a fraction of its time), so the rate bound is exact.

Definition of "enter and stay" (the terminal set)
--------------------------------------------------
A two-phase problem. Phase 1 runs from the start to ``T1`` with no path constraint;
phase 2 starts at ``T1``, keeps ``d`` inside the band and ends at rest (``v = 0, u = 0``)
somewhere in the band, after a free duration ``T2``. The objective is ``T1`` alone. At rest
with neutral buoyancy the drifter stays forever, so every feasible ``x(T1)`` is a state from
which the drifter can remain in the band forever; conversely we assume (and do not prove)
that a state which can remain in the band forever can also come to rest in it, so the
terminal set is not conservative. ``T1`` is then exactly the settling time of the
continuous trajectory in the sense of :func:`drifter.metrics.settling_time` (the last entry
into the band). Phase 2 is not unique (any way of coming to rest in the band will do); the
tiny actuator-use regularisation picks one.

Two solvers, cross-checked
--------------------------
1. **Direct** (:func:`solve_direct`): multiple shooting in CasADi, time scaled by the free
   phase durations, piecewise-constant valve and pump fractions ``a, b in [0, 1]``
   (``w = a f(d) - b k_p`` inside an RK4 integrator, so the valve bound follows the depth
   within each interval), solved by IPOPT. The band is imposed at the phase-2 nodes.
2. **Bang-bang shooting** (:func:`solve_shooting`): the control is bang-bang (valve wide
   open, pump on, alternately, starting with the valve for a dive); the unknowns are the arc
   durations, integrated exactly with scipy (switches at their exact times). The rest
   problem (3 arcs: valve, pump, valve) is a square root-finding problem; the band problem
   (5 arcs) minimises the band-entry time with SLSQP under the constraints that every local
   extremum of ``d`` after the entry (the zeros of ``v``) and the final depth are in the
   band and the final state is at rest. The band is thus imposed on the continuous path.
   Both get exact derivatives w.r.t. the arc durations (variational equation along the
   path plus the switching-time formula, see :func:`_simulate_arcs`), not finite
   differences: SLSQP then needs ~30-50 path integrations instead of up to ~1500.

:func:`minimum_time` returns the shooting value as ``T`` (exact switching) and the direct one
as ``T_direct``; ``agree`` says whether they agree within ``tol`` (0.1 s by default), and a
disagreement is warned about.

Results are deterministic and cached: in memory, and as JSON files keyed by a hash of the
parameters, ``r``, ``band``, ``d0`` and the discretisation, under ``$DRIFTER_CACHE_DIR`` or
``~/.cache/drifter/limits`` (pass ``cache=False`` to bypass).

Deviations and assumptions: the shooting solve assumes the actuator never reaches its end
stops (checked: it raises if it does; dives to 10 m use ``u`` up to about 160 of 460) and a
fixed arc sequence (checked against the direct solve, which has no such assumption).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize, root

from drifter.io import atomic_write
from drifter.parallel import map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress

__all__ = [
    "LimitResult",
    "limit_table",
    "minimum_time",
    "solve_direct",
    "solve_shooting",
    "valve_open_reach_time",
]

# Bump when the formulation, the discretisation or a solver changes: invalidates the file
# cache (3: exact-gradient shooting, whose SLSQP stops at slightly different points).
_CACHE_VERSION = 3
# Direct-method intervals: phase 1 (approach) and phase 2 (stay in the band, come to rest).
_N1 = 120
_N2 = 80
# Longest phase-2 interval [s]: the band holds at the nodes, so the nodes must be dense
# (the velocity time constant is about 2 s) for the path between them to stay inside.
_H2_MAX = 1.0
# Regularisation weight on actuator use [s per unit fraction-second]: removes the
# non-uniqueness of (a, b) (both devices on at once) and of phase 2; small enough to
# move T by far less than the 0.1 s cross-check tolerance.
_REG = 1e-5


@dataclass(frozen=True)
class LimitResult:
    """One physical limit.

    Attributes
    ----------
    r : float
        Setpoint [m].
    band : float or None
        Band as a fraction of ``|r - d0|`` (``None``: rest at ``r``).
    d0 : float
        Start depth [m] (at rest, neutral actuator).
    T : float
        The limit [s]: time to rest (``band=None``) or band-entry time, from the
        bang-bang shooting solve.
    T_direct : float
        The same limit from the direct (IPOPT) solve [s].
    agree : bool
        ``|T - T_direct| <= tol``.
    t : ndarray, shape (N + 1,)
        Node times of the direct solution [s] (both phases).
    x : ndarray, shape (N + 1, 3)
        States at the nodes: depth m, velocity m/s, actuator unit.
    u_rate : ndarray, shape (N,)
        Actuator rate over each interval [unit/s] (mean, ``(u_{j+1} - u_j) / h``).
    arcs : tuple of float
        Bang-bang arc durations [s] of the shooting solution, alternating valve/pump,
        starting with the valve for a dive (pump for an ascent).
    T_end : float
        Time at which the drifter finally rests in the band [s] (shooting solution).
    """

    r: float
    band: float | None
    d0: float
    T: float
    T_direct: float
    agree: bool
    t: np.ndarray
    x: np.ndarray
    u_rate: np.ndarray
    arcs: tuple[float, ...]
    T_end: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "r": self.r, "band": self.band, "d0": self.d0, "T": self.T,
            "T_direct": self.T_direct, "agree": self.agree, "t": self.t.tolist(),
            "x": self.x.tolist(), "u_rate": self.u_rate.tolist(), "arcs": list(self.arcs),
            "T_end": self.T_end,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LimitResult:
        return cls(
            r=d["r"], band=d["band"], d0=d["d0"], T=d["T"], T_direct=d["T_direct"],
            agree=d["agree"], t=np.asarray(d["t"]), x=np.asarray(d["x"]),
            u_rate=np.asarray(d["u_rate"]), arcs=tuple(d["arcs"]), T_end=d["T_end"],
        )


# -- the model, shared by both solvers ----------------------------------------------------


def _half_width(r: float, band: float | None, d0: float) -> float:
    if band is None:
        return 0.0
    return band * abs(r - d0)


def _bang_rhs(params: DrifterParams, direction: int):
    """Right-hand side with the actuator at full rate: +1 valve, -1 pump."""
    p = params

    def rhs(_t: float, x: np.ndarray) -> list[float]:
        d, v, u = x
        rate = p.valve_rate(d) if direction > 0 else -p.k_p
        return [v, (p.k_uF * u - p.k * v * abs(v)) / p.m, rate]

    return rhs


def valve_open_reach_time(r: float, params: DrifterParams | None = None) -> float:
    """First time [s] the drifter reaches ``r`` with the valve wide open from rest at the surface.

    A plain forward simulation (no control), for the statement "with the valve wide open
    from t = 0 the drifter first reaches 10 m only at 87.7 s". ``inf`` if never.
    """
    p = params or DrifterParams()

    def reached(_t: float, x: np.ndarray) -> float:
        return x[0] - r

    reached.terminal = True
    # The valve stops at the end stop u_max: integrate until then, then coast.
    def full(_t: float, x: np.ndarray) -> float:
        return x[2] - p.u_max

    full.terminal = True
    sol = solve_ivp(_bang_rhs(p, +1), (0.0, 1e5), [0.0, 0.0, 0.0], events=(reached, full),
                    rtol=1e-11, atol=1e-12, method="DOP853")
    if sol.t_events[0].size:
        return float(sol.t_events[0][0])
    if sol.t_events[1].size:  # at u_max: terminal velocity, reaches r linearly
        t1, (d1, v1, _) = sol.t_events[1][0], sol.y_events[1][0]
        coast = solve_ivp(lambda _t, x: [x[1], (p.k_uF * p.u_max - p.k * x[1] * abs(x[1])) / p.m],
                          (t1, t1 + 1e5), [d1, v1], events=lambda _t, x: x[0] - r,
                          rtol=1e-11, atol=1e-12)
        if coast.t_events[0].size:
            return float(coast.t_events[0][0])
    return math.inf


# -- direct method (CasADi + IPOPT) --------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _integrator(params: DrifterParams, substeps: int = 4):
    """One RK4 interval ``x+ = F(x, a, b, h)`` as a CasADi function."""
    import casadi as ca

    p = params
    x = ca.MX.sym("x", 3)
    a = ca.MX.sym("a")
    b = ca.MX.sym("b")
    h = ca.MX.sym("h")

    def rhs(s):
        f = p.k_pq * ca.sqrt(p.k_dp * ca.fmax(s[0], 0.0) + max(p.dp0, 0.0) + 1e-12)
        return ca.vertcat(s[1], (p.k_uF * s[2] - p.k * s[1] * ca.fabs(s[1])) / p.m,
                          a * f - b * p.k_p)

    s = x
    step = h / substeps
    for _ in range(substeps):
        k1 = rhs(s)
        k2 = rhs(s + step / 2 * k1)
        k3 = rhs(s + step / 2 * k2)
        k4 = rhs(s + step * k3)
        s = s + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, a, b, h], [s])


def _open_reach_time(r: float, d0: float, params: DrifterParams) -> float:
    """First time [s] the drifter reaches ``r`` from rest at ``d0`` with its device wide open."""
    direction = 1 if r > d0 else -1

    def reached(_t: float, x: np.ndarray) -> float:
        return x[0] - r

    reached.terminal = True
    sol = solve_ivp(_bang_rhs(params, direction), (0.0, 1e4), [d0, 0.0, 0.0], events=reached,
                    rtol=1e-8, atol=1e-10)
    return float(sol.t_events[0][0]) if sol.t_events[0].size else 1e4


def _guess_duration(r: float, d0: float, params: DrifterParams) -> float:
    """A travel time [s] for initial guesses: the wide-open reach time plus 40 % to stop."""
    return 1.4 * _open_reach_time(r, d0, params)


def solve_direct(
    r: float,
    band: float | None = None,
    params: DrifterParams | None = None,
    d0: float = 0.0,
    n1: int = _N1,
    n2: int = _N2,
) -> dict[str, Any]:
    """Free-final-time optimal control by multiple shooting in CasADi, solved with IPOPT.

    Parameters
    ----------
    r : float
        Setpoint [m].
    band : float or None
        Band fraction of ``|r - d0|``; ``None`` asks for rest at ``r``.
    params : DrifterParams, optional
    d0 : float
        Start depth [m], at rest with ``u = 0``.
    n1, n2 : int
        Intervals of phase 1 and (band only) phase 2.

    Returns
    -------
    dict
        ``T`` [s] (phase-1 duration: the limit), ``T2`` [s], ``t`` (N + 1,), ``x``
        (N + 1, 3), ``u_rate`` (N,), ``valve``/``pump`` fractions (N,), ``success``.
    """
    p = params or DrifterParams()
    _check_problem(r, band, d0)
    nlp = _direct_nlp(p, band is not None, n1, n2)
    opti, par, phases = nlp["opti"], nlp["par"], nlp["phases"]
    width = _half_width(r, band, d0)
    Tg = _guess_duration(r, d0, p)
    opti.set_value(par, [r, width, d0, Tg])
    # Every variable's initial value is set on every call: the problem object is reused.
    (T1, X1, a1, b1, _), *rest = phases
    opti.set_initial(T1, Tg)
    opti.set_initial(X1, np.vstack([np.linspace(d0, r, n1 + 1),
                                    np.full(n1 + 1, (r - d0) / Tg), np.zeros(n1 + 1)]))
    if rest:
        T2, X2 = rest[0][0], rest[0][1]
        opti.set_initial(T2, 0.5 * _H2_MAX * n2)
        opti.set_initial(X2, np.vstack([np.full(n2 + 1, r), np.zeros((2, n2 + 1))]))
    for _, _, a, b, _ in phases:
        opti.set_initial(a, 0.5 if r > d0 else 0.0)
        opti.set_initial(b, 0.0 if r > d0 else 0.5)
    try:
        sol = opti.solve()
        success = True
    except RuntimeError:  # IPOPT did not converge: report what it has, flagged
        sol = opti.debug
        success = False
    ts, xs, rates, valve, pump = [], [], [], [], []
    t0 = 0.0
    for T, X, a, b, n in phases:
        Tv, Xv = float(sol.value(T)), np.asarray(sol.value(X)).reshape(3, n + 1)
        grid = t0 + np.linspace(0.0, Tv, n + 1)
        ts.append(grid if not ts else grid[1:])
        xs.append(Xv.T if not xs else Xv.T[1:])
        rates.append(np.diff(Xv[2]) / (Tv / n))
        valve.append(np.atleast_1d(sol.value(a)))
        pump.append(np.atleast_1d(sol.value(b)))
        t0 += Tv
    return {
        "T": float(sol.value(T1)),
        "T2": float(sol.value(phases[-1][0])) if band is not None else 0.0,
        "t": np.concatenate(ts), "x": np.vstack(xs), "u_rate": np.concatenate(rates),
        "valve": np.concatenate(valve), "pump": np.concatenate(pump), "success": success,
    }


@functools.lru_cache(maxsize=8)
def _direct_nlp(p: DrifterParams, banded: bool, n1: int, n2: int) -> dict[str, Any]:
    """The direct problem, built once per process and reused with new parameter values.

    ``r``, the band half-width, ``d0`` and the guess duration are Opti parameters, so one
    build serves every setpoint (same NLP, same result). The dynamics are one mapped call
    of the interval function in scalar (SX) form: fast evaluations, and its derivatives are
    generated for one interval only (expanding the whole graph instead cost ~2 s per build,
    several times an IPOPT solve).
    """
    import casadi as ca

    F = _integrator(p).expand()
    opti = ca.Opti()
    par = opti.parameter(4)
    r, width, d0, Tg = par[0], par[1], par[2], par[3]
    T1 = opti.variable()
    X1 = opti.variable(3, n1 + 1)
    a1, b1 = opti.variable(n1), opti.variable(n1)
    phases = [(T1, X1, a1, b1, n1)]
    if banded:
        T2 = opti.variable()
        X2 = opti.variable(3, n2 + 1)
        a2, b2 = opti.variable(n2), opti.variable(n2)
        phases.append((T2, X2, a2, b2, n2))
        opti.subject_to(X2[:, 0] == X1[:, n1])
        opti.subject_to(opti.bounded(r - width, X2[0, :].T, r + width))
        opti.subject_to(X2[1:, n2] == 0)
        opti.subject_to(opti.bounded(0.5, T2, _H2_MAX * n2))
    else:
        opti.subject_to(X1[:, n1] == ca.vertcat(r, 0.0, 0.0))
    opti.subject_to(X1[:, 0] == ca.vertcat(d0, 0.0, 0.0))
    opti.subject_to(opti.bounded(0.1, T1, 20.0 * Tg))
    cost = T1
    for T, X, a, b, n in phases:
        # One mapped call of the scalar (SX) interval function: its derivatives are
        # generated once for one interval, not for a graph of n calls.
        opti.subject_to(X[:, 1:] == F.map(n)(X[:, :-1], a.T, b.T, ca.repmat(T / n, 1, n)))
        opti.subject_to(opti.bounded(0.0, a, 1.0))
        opti.subject_to(opti.bounded(0.0, b, 1.0))
        opti.subject_to(X[0, :] >= 0.0)
        opti.subject_to(opti.bounded(p.u_min, X[2, :], p.u_max))
        cost = cost + _REG * (ca.sum1(a) + ca.sum1(b)) * T / n
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "tol": 1e-10, "max_iter": 3000})
    return {"opti": opti, "par": par, "phases": phases}


# -- bang-bang shooting (scipy) ------------------------------------------------------------


# Actuator range [unit] seen by the last _simulate_arcs call (checked on the final arcs).
_last_u_range = [0.0, 0.0]


def _sens_rhs(params: DrifterParams, direction: int, n: int):
    """Full-rate arc (+1 valve, -1 pump) with the sensitivities to ``n`` arc durations.

    The state is ``[d, v, u, S (3 x n, row-major)]``, ``S = dx/dtau``; within an arc
    ``dS/dt = J(x) S`` with ``J`` the Jacobian of the arc's right-hand side (continuous
    across ``v = 0``: ``d(v|v|)/dv = 2|v|``, so no restart is needed there).
    """
    p = params
    c_v, c_u = 2.0 * p.k / p.m, p.k_uF / p.m

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        d, v, u = y[0], y[1], y[2]
        if direction > 0:
            q = p.k_dp * d + p.dp0
            rate = p.k_pq * math.sqrt(q) if q > 0.0 else 0.0
            drate = 0.5 * p.k_pq * p.k_dp / math.sqrt(q) if q > 0.0 else 0.0
        else:
            rate, drate = -p.k_p, 0.0
        s_d, s_v, s_u = y[3:3 + n], y[3 + n:3 + 2 * n], y[3 + 2 * n:]
        out = np.empty_like(y)
        out[0], out[1], out[2] = v, (p.k_uF * u - p.k * v * abs(v)) / p.m, rate
        out[3:3 + n] = s_v
        out[3 + n:3 + 2 * n] = c_u * s_u - c_v * abs(v) * s_v
        out[3 + 2 * n:] = drate * s_d
        return out

    return rhs


def _arc_field(params: DrifterParams, direction: int, x: np.ndarray) -> np.ndarray:
    """The arc's right-hand side at ``x`` (3,), for the switching-time sensitivities."""
    rate = params.valve_rate(x[0]) if direction > 0 else -params.k_p
    return np.array([x[1], (params.k_uF * x[2] - params.k * x[1] * abs(x[1])) / params.m, rate])


@dataclass
class _ArcPath:
    """Events and end of a bang-bang arc sequence, with derivatives w.r.t. the durations.

    ``turns``: ``(time, state (3,), dstate/dtau (3, n))`` at the zeros of ``v``;
    ``t_edge`` and ``dt_edge`` (n,): first crossing of the edge depth (inf, zeros if none);
    ``x`` (3,) and ``dx`` (3, n): the final state.
    """

    turns: list[tuple[float, np.ndarray, np.ndarray]]
    t_edge: float
    dt_edge: np.ndarray
    x: np.ndarray
    dx: np.ndarray


def _simulate_arcs(arcs: Sequence[float], first: int, x0: Sequence[float],
                   params: DrifterParams, edge: float | None = None) -> _ArcPath:
    """Integrate alternating full-rate arcs, locating events on the exact path.

    The derivatives w.r.t. the arc durations come from forward sensitivities
    ``S = dx/dtau`` (variational equation within an arc) and the switching-time formula:
    at the end ``s_k`` of arc ``k`` the field jumps from ``f_k`` to ``f_{k+1}``, which adds
    ``(f_k - f_{k+1})(x(s_k))`` to the columns ``i <= k`` (duration ``i`` moves every later
    switch). Exact gradients replace finite differences in the optimiser.
    """
    n = len(arcs)
    y = np.concatenate([np.asarray(x0, dtype=float), np.zeros(3 * n)])
    t = 0.0
    direction = first
    turns: list[tuple[float, np.ndarray, np.ndarray]] = []
    t_edge, dt_edge = math.inf, np.zeros(n)
    u_range = [0.0, 0.0]

    def v_zero(_t: float, s: np.ndarray) -> float:
        return s[1]

    def at_edge(_t: float, s: np.ndarray) -> float:
        return s[0] - (edge if edge is not None else -1.0)

    for j, tau in enumerate(arcs):
        tau = max(float(tau), 0.0)
        if tau > 0.0:
            sol = solve_ivp(_sens_rhs(params, direction, n), (t, t + tau), y, method="DOP853",
                            rtol=1e-10, atol=1e-11, events=(v_zero, at_edge))
            turns += [(float(te), ye[:3], ye[3:].reshape(3, n)) for te, ye in
                      zip(sol.t_events[0], sol.y_events[0], strict=True) if te > t]
            if edge is not None and math.isinf(t_edge) and sol.t_events[1].size:
                ye = sol.y_events[1][0]
                t_edge = float(sol.t_events[1][0])
                dt_edge = -ye[3:3 + n] / ye[1]
            y = sol.y[:, -1].copy()
            u_range[0], u_range[1] = min(u_range[0], sol.y[2].min()), max(u_range[1], sol.y[2].max())
            t += tau
        # Switch j: the field jumps (the end of the last arc is the end time, field -> 0).
        after = _arc_field(params, -direction, y[:3]) if j < n - 1 else np.zeros(3)
        jump = _arc_field(params, direction, y[:3]) - after
        y[3:].reshape(3, n)[:, :j + 1] += jump[:, None]
        direction = -direction
    _last_u_range[:] = u_range
    return _ArcPath(turns, t_edge, dt_edge, y[:3].copy(), y[3:].reshape(3, n).copy())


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
        As in :func:`solve_direct`.
    guess : sequence of float, optional
        Initial arc durations [s]: 3 for rest, 5 for a band (alternating, starting with
        the valve for a dive, the pump for an ascent).

    Returns
    -------
    dict
        ``T`` [s] (the limit), ``arcs``, ``T_end`` [s], ``success``, ``x_end`` (3,).
    """
    p = params or DrifterParams()
    _check_problem(r, band, d0)
    first = 1 if r > d0 else -1
    x0 = [d0, 0.0, 0.0]
    n_arcs = 3 if band is None else 5
    g = np.asarray(guess if guess is not None else _default_arcs(r, d0, p, n_arcs), dtype=float)
    if g.size != n_arcs:
        raise ValueError(f"guess must have {n_arcs} arc durations, got {g.size}")
    if band is None:
        scale = np.array([1.0, 10.0, 0.1])

        def residual(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            path = _simulate_arcs(np.abs(tau), first, x0, p)
            res = scale * (path.x - [r, 0.0, 0.0])
            return res, scale[:, None] * path.dx * np.sign(tau)

        sol = root(residual, g, jac=True, method="hybr", options={"xtol": 1e-13})
        arcs = np.abs(sol.x)
        success = bool(sol.success) and float(np.max(np.abs(residual(sol.x)[0]))) < 1e-7
        T = T_end = float(arcs.sum())
    else:
        width = _half_width(r, band, d0)
        arcs, success, T = _shoot_band(g, first, x0, r, width, d0, p)
        T_end = float(arcs.sum())
    x_end = _simulate_arcs(arcs, first, x0, p).x
    if _last_u_range[0] < p.u_min or _last_u_range[1] > p.u_max:
        raise RuntimeError("bang-bang shooting reached an actuator end stop; "
                           "the arc model assumes it does not")
    return {"T": T, "arcs": tuple(float(a) for a in arcs), "T_end": T_end,
            "success": success, "x_end": x_end}


def _shoot_band(g: np.ndarray, first: int, x0: list[float], r: float, width: float, d0: float,
                p: DrifterParams) -> tuple[np.ndarray, bool, float]:
    """Minimise the band-entry time over 5 arc durations (SLSQP); returns arcs, ok, T."""
    edge = r - width if r > d0 else r + width

    def evaluate(tau: np.ndarray) -> tuple[tuple[float, np.ndarray], ...]:
        path = _simulate_arcs(tau, first, x0, p, edge)
        x, dx = path.x, path.dx
        t_in, dt_in = path.t_edge, path.dt_edge
        if not math.isfinite(t_in):  # never entered: steer towards r
            t_in = float(np.sum(tau)) + abs(r - x[0])
            dt_in = 1.0 - np.sign(r - x[0]) * dx[0]
        ext = [(s[0], ds[0]) for te, s, ds in path.turns if te >= t_in] + [(x[0], dx[0])]
        depth = np.array([e[0] for e in ext])
        ddepth = np.array([e[1] for e in ext])
        ineq = width - np.abs(depth - r)
        dineq = -np.sign(depth - r)[:, None] * ddepth
        # Pad to a fixed length: SLSQP needs a constant number of constraints.
        order = np.argsort(ineq, kind="stable")[:6]
        pad = max(0, 6 - order.size)
        ineq = np.concatenate([ineq[order], np.full(pad, width)])
        dineq = np.vstack([dineq[order], np.zeros((pad, tau.size))])
        scale = np.array([10.0, 0.1])
        return (t_in, dt_in), (ineq, dineq), (scale * x[1:], scale[:, None] * dx[1:])

    cache: dict[bytes, tuple[tuple[float, np.ndarray], ...]] = {}

    def cached(tau: np.ndarray) -> tuple[tuple[float, np.ndarray], ...]:
        key = np.asarray(tau, dtype=float).tobytes()
        if key not in cache:
            cache[key] = evaluate(np.asarray(tau, dtype=float))
        return cache[key]

    recent: list[float] = []

    def stop_when_stalled(tau: np.ndarray) -> None:
        """End SLSQP once it stalls at a feasible point.

        On this degenerate problem (the last arcs barely move ``T``) SLSQP often never
        meets its own test and runs to ``maxiter`` at an unchanged point; the stop is
        stricter than ``ftol``: ``T`` unchanged to 1e-11 s over 6 feasible iterates.
        """
        (t_in, _), (ineq, _), (eq, _) = cached(np.asarray(tau, dtype=float))
        ok = bool(np.all(ineq >= -1e-8) and np.all(np.abs(eq) < 1e-7))
        recent[:] = ([*recent, t_in] if ok else [])[-6:]
        if len(recent) == 6 and max(recent) - min(recent) < 1e-11:
            raise StopIteration

    res = minimize(
        lambda tau: cached(tau)[0][0], g, jac=lambda tau: cached(tau)[0][1], method="SLSQP",
        callback=stop_when_stalled,
        bounds=[(0.0, 3.0 * float(np.sum(g)))] * g.size,
        constraints=[{"type": "ineq", "fun": lambda tau: 100.0 * cached(tau)[1][0],
                      "jac": lambda tau: 100.0 * cached(tau)[1][1]},
                     {"type": "eq", "fun": lambda tau: cached(tau)[2][0],
                      "jac": lambda tau: cached(tau)[2][1]}],
        options={"ftol": 1e-9, "maxiter": 100},
    )
    (t_in, _), (ineq, _), (eq, _) = cached(res.x)
    # Judged on the constraints, not on SLSQP's flag (it may stop on a flat objective).
    feasible = bool(np.all(ineq >= -1e-6) and np.all(np.abs(eq) < 1e-5))
    return np.asarray(res.x), feasible, t_in


def _default_arcs(r: float, d0: float, p: DrifterParams, n: int) -> np.ndarray:
    # Typical shares of a dive's arcs (open, brake, return; then small corrections).
    T = _guess_duration(r, d0, p)
    shares = [0.55, 0.13, 0.32] if n == 3 else [0.47, 0.12, 0.39, 0.02, 0.01]
    return np.asarray(shares) * T


def _arcs_from_direct(direct: dict[str, Any], first: int, n: int) -> np.ndarray:
    """Durations of alternating arcs from the direct solution (coasts are dropped)."""
    h = np.diff(direct["t"])
    device_time = np.where(first > 0, direct["valve"], direct["pump"]) * h
    other_time = np.where(first > 0, direct["pump"], direct["valve"]) * h
    arcs: list[float] = []
    current = 0  # index parity: even = first device
    acc = 0.0
    for dev, oth in zip(device_time, other_time, strict=True):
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


def _check_problem(r: float, band: float | None, d0: float) -> None:
    if not (math.isfinite(r) and r >= 0):
        raise ValueError(f"setpoint r must be finite and >= 0 m, got {r!r}")
    if not (math.isfinite(d0) and d0 >= 0):
        raise ValueError(f"start depth d0 must be finite and >= 0 m, got {d0!r}")
    if r == d0:
        raise ValueError(f"setpoint r ({r}) equals the start depth: the minimum time is 0")
    if band is not None and not (0.0 < band < 1.0):
        raise ValueError(f"band must be a fraction in (0, 1) or None, got {band!r}")


# -- the public entry point, with caching --------------------------------------------------


def _cache_dir() -> Path:
    env = os.environ.get("DRIFTER_CACHE_DIR")
    base = Path(env) if env else Path.home() / ".cache" / "drifter"
    return base / "limits"


def _cache_key(r: float, band: float | None, d0: float, p: DrifterParams) -> str:
    blob = json.dumps({"v": _CACHE_VERSION, "r": r, "band": band, "d0": d0, "n1": _N1,
                       "n2": _N2, "h2": _H2_MAX, "reg": _REG, "params": p.to_dict()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def minimum_time(
    r: float,
    band: float | None = None,
    params: DrifterParams | None = None,
    d0: float = 0.0,
    tol: float = 0.1,
    cache: bool = True,
) -> LimitResult:
    """The physical limit for one setpoint: direct solve, shooting cross-check, cached.

    Parameters
    ----------
    r : float
        Setpoint [m].
    band : {None, 0.02, 0.05} or float
        ``None``: time to rest at ``r``; a fraction: band-entry (settling) time for the
        band ``|d - r| <= band * |r - d0|``.
    params : DrifterParams, optional
        Paper values by default.
    d0 : float
        Start depth [m], at rest with neutral actuator (default: the surface).
    tol : float
        Cross-check tolerance [s] between the two solvers; beyond it a warning is issued.
    cache : bool
        Read and write the JSON file cache (the in-memory cache is always used).

    Returns
    -------
    LimitResult
    """
    p = params or DrifterParams()
    _check_problem(r, band, d0)
    return _minimum_time_cached(float(r), None if band is None else float(band), p,
                                float(d0), float(tol), bool(cache))


@functools.lru_cache(maxsize=256)
def _minimum_time_cached(r: float, band: float | None, p: DrifterParams, d0: float,
                         tol: float, cache: bool) -> LimitResult:
    path = _cache_dir() / f"{_cache_key(r, band, d0, p)}.json"
    if cache and path.exists():
        try:
            return LimitResult.from_dict(json.loads(path.read_text()))
        except (ValueError, KeyError):
            pass  # a corrupt cache entry is recomputed and overwritten
    result = _compute(r, band, p, d0, tol)
    if cache:
        try:
            atomic_write(path, json.dumps(result.to_dict()))
        except OSError as exc:
            warnings.warn(f"could not write the limits cache {path}: {exc}", stacklevel=3)
    return result


def _compute(r: float, band: float | None, p: DrifterParams, d0: float, tol: float) -> LimitResult:
    direct = solve_direct(r, band, p, d0)
    first = 1 if r > d0 else -1
    n_arcs = 3 if band is None else 5
    shoot = solve_shooting(r, band, p, d0, guess=_arcs_from_direct(direct, first, n_arcs))
    agree = bool(direct["success"] and shoot["success"] and abs(shoot["T"] - direct["T"]) <= tol)
    if not agree:
        warnings.warn(
            f"physical limit r={r} band={band} d0={d0}: direct {direct['T']:.3f} s "
            f"(converged: {direct['success']}) and shooting {shoot['T']:.3f} s "
            f"(converged: {shoot['success']}) disagree beyond {tol} s", stacklevel=3)
    return LimitResult(
        r=r, band=band, d0=d0, T=float(shoot["T"]), T_direct=float(direct["T"]), agree=agree,
        t=direct["t"], x=direct["x"], u_rate=direct["u_rate"], arcs=shoot["arcs"],
        T_end=float(shoot["T_end"]),
    )


_BANDS = (("rest", None), ("2pct", 0.02), ("5pct", 0.05))


def _limit_job(job: tuple[float, float | None, DrifterParams, float]) -> LimitResult:
    r, band, p, d0 = job
    return minimum_time(r, band, p, d0)


def limit_table(
    setpoints: Sequence[float] = tuple(range(1, 11)),
    params: DrifterParams | None = None,
    d0: float = 0.0,
    progress: Progress | None = None,
    workers: int = 1,
) -> list[dict[str, Any]]:
    """The limits for several setpoints, one row each.

    Parameters
    ----------
    setpoints : sequence of float
        Setpoints [m].
    params : DrifterParams, optional
    d0 : float
        Start depth [m].
    progress : Progress, optional
        Told of every limit done.
    workers : int
        Processes for the limits not yet cached (each writes its own cache file; the
        results do not depend on the number of workers).

    Returns
    -------
    list of dict
        ``r_m``, ``T_rest_s``, ``T_2pct_s``, ``T_5pct_s`` (shooting), the direct values
        ``*_direct_s``, ``agree`` (all three cross-checks within 0.1 s) and
        ``valve_open_reach_s`` (the first time ``r`` is reached with the valve wide open from
        the surface; dives only).
    """
    p = params or DrifterParams()
    jobs = [(float(r), band, p, float(d0)) for r in setpoints for _, band in _BANDS]
    results = map_jobs(_limit_job, jobs, workers, progress, "limits")
    rows = []
    for k, r in enumerate(setpoints):
        res = {key: results[3 * k + j] for j, (key, _) in enumerate(_BANDS)}
        row: dict[str, Any] = {"r_m": float(r)}
        row.update({f"T_{key}_s": v.T for key, v in res.items()})
        row.update({f"T_{key}_direct_s": v.T_direct for key, v in res.items()})
        row["agree"] = all(v.agree for v in res.values())
        row["valve_open_reach_s"] = valve_open_reach_time(r, p) if d0 == 0.0 else math.nan
        rows.append(row)
    return rows
