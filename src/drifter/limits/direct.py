"""The direct solve: free-final-time multiple shooting in CasADi, solved by IPOPT.

Time is scaled by the free phase durations; the controls are piecewise-constant valve and
pump fractions ``a, b in [0, 1]``, with ``du/dt = a f(d) - b k_p`` inside an RK4
integrator, so the valve bound follows the depth within each interval. The band is
imposed at the phase-2 nodes. The dynamics are those of :mod:`drifter.physics`, the same
law as the plant's (``docs/model.md``); only the square root of the valve law is kept
off zero by a tiny floor, for IPOPT's derivatives.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from drifter import physics
from drifter.limits.model import check_problem, guess_duration, half_width
from drifter.params import DrifterParams

__all__ = ["SETTINGS", "DirectSettings", "solve_direct"]


@dataclass(frozen=True)
class DirectSettings:
    """Discretisation and solver settings of the direct solve (all part of the cache key).

    Attributes
    ----------
    n1, n2 : int
        Intervals of phase 1 (approach) and phase 2 (stay in the band, come to rest).
    h1_max : float
        Longest phase-1 interval [s]: a solution on ``n1`` intervals longer than this is
        solved again on more (in steps of 40, so that few problems are built). Moves up
        to ``n1 * h1_max`` = 108 s keep ``n1`` (every dive to 10 m). On 120 intervals a
        dive to 40 m misses the shooting value by more than the 0.1 s cross-check, and the
        valve filling the bladder to its stop on a deeper dive is a kink the
        piecewise-constant control meets only at a node, which costs up to a fraction of
        an interval (50 m: 243.19 s on 120 intervals, 243.10 on 240, against 243.05 s by
        shooting).
    h2_max : float
        Longest phase-2 interval [s]: the band holds at the nodes, so the nodes must be
        dense (the velocity time constant is about 2 s) for the path between them to stay
        inside.
    reg : float
        Weight on actuator use [s per unit fraction-second]: removes the non-uniqueness of
        ``(a, b)`` (both devices on at once) and of phase 2; small enough to move ``T`` by
        far less than the 0.1 s cross-check tolerance.
    substeps : int
        RK4 steps per interval.
    floor : float
        Smallest valve pressure difference [MPa] under the square root
        (:func:`drifter.physics.valve_pressure`); it adds ``k_pq sqrt(floor)``, about
        8e-6 unit/s, where no oil flows.
    ipopt_tol, max_iter : float, int
        IPOPT's convergence tolerance and iteration limit.
    """

    n1: int = 120
    n2: int = 80
    h1_max: float = 0.9
    h2_max: float = 1.0
    reg: float = 1e-5
    substeps: int = 4
    floor: float = 1e-12
    ipopt_tol: float = 1e-10
    max_iter: int = 3000


SETTINGS = DirectSettings()


@functools.lru_cache(maxsize=8)
def _integrator(params: DrifterParams, substeps: int, floor: float):
    """One RK4 interval ``x+ = F(x, a, b, h)`` as a CasADi function."""
    import casadi as ca

    p = params
    x = ca.MX.sym("x", 3)
    a = ca.MX.sym("a")
    b = ca.MX.sym("b")
    h = ca.MX.sym("h")

    def rhs(s):
        f = physics.valve_rate(s[0], p.k_pq, p.k_dp, p.dp0, floor=floor)
        return ca.vertcat(s[1], physics.acceleration(s[1], s[2], p.m, p.k, p.k_uF), a * f - b * p.k_p)

    s = x
    step = h / substeps
    for _ in range(substeps):
        k1 = rhs(s)
        k2 = rhs(s + step / 2 * k1)
        k3 = rhs(s + step / 2 * k2)
        k4 = rhs(s + step * k3)
        s = s + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, a, b, h], [s])


def solve_direct(
    r: float,
    band: float | None = None,
    params: DrifterParams | None = None,
    d0: float = 0.0,
    n1: int | None = None,
    n2: int = SETTINGS.n2,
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
        Intervals of phase 1 and (band only) phase 2; ``n1`` None: ``SETTINGS.n1``, or
        more for a long move (intervals of at most ``SETTINGS.h1_max``).

    Returns
    -------
    dict
        ``T`` [s] (phase-1 duration: the limit), ``T2`` [s], ``t`` (N + 1,), ``x``
        (N + 1, 3), ``u_rate`` (N,), ``valve``/``pump`` fractions (N,), ``success``.
    """
    p = params or DrifterParams()
    check_problem(r, band, d0, p)
    Tg = guess_duration(r, d0, p)
    out = _solve(p, r, band, d0, n1 or SETTINGS.n1, n2, Tg)
    if n1 is None and out["T"] > SETTINGS.n1 * SETTINGS.h1_max:
        out = _solve(p, r, band, d0, 40 * math.ceil(out["T"] / SETTINGS.h1_max / 40), n2, Tg)
    return out


def _solve(p: DrifterParams, r: float, band: float | None, d0: float, n1: int, n2: int,
           Tg: float) -> dict[str, Any]:
    """One solve of the direct problem on ``n1`` (+ ``n2``) intervals from the guess duration ``Tg``."""
    nlp = _direct_nlp(p, band is not None, n1, n2)
    opti, par, phases = nlp["opti"], nlp["par"], nlp["phases"]
    opti.set_value(par, [r, half_width(r, band, d0), d0, Tg])
    _set_initial(opti, phases, r, d0, Tg)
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
        "T": float(sol.value(phases[0][0])),
        "T2": float(sol.value(phases[-1][0])) if band is not None else 0.0,
        "t": np.concatenate(ts), "x": np.vstack(xs), "u_rate": np.concatenate(rates),
        "valve": np.concatenate(valve), "pump": np.concatenate(pump), "success": success,
    }


def _set_initial(opti: Any, phases: list[tuple], r: float, d0: float, Tg: float) -> None:
    """Set every variable's initial value: the problem object is reused between solves."""
    (T1, X1, _, _, n1), *rest = phases
    opti.set_initial(T1, Tg)
    opti.set_initial(X1, np.vstack([np.linspace(d0, r, n1 + 1),
                                    np.full(n1 + 1, (r - d0) / Tg), np.zeros(n1 + 1)]))
    if rest:
        T2, X2, _, _, n2 = rest[0]
        opti.set_initial(T2, 0.5 * SETTINGS.h2_max * n2)
        opti.set_initial(X2, np.vstack([np.full(n2 + 1, r), np.zeros((2, n2 + 1))]))
    for _, _, a, b, _ in phases:
        opti.set_initial(a, 0.5 if r > d0 else 0.0)
        opti.set_initial(b, 0.0 if r > d0 else 0.5)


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

    s = SETTINGS
    F = _integrator(p, s.substeps, s.floor).expand()
    opti = ca.Opti()
    par = opti.parameter(4)
    r, width, d0, Tg = par[0], par[1], par[2], par[3]
    T1 = opti.variable()
    X1 = opti.variable(3, n1 + 1)
    phases = [(T1, X1, opti.variable(n1), opti.variable(n1), n1)]
    if banded:
        T2 = opti.variable()
        X2 = opti.variable(3, n2 + 1)
        phases.append((T2, X2, opti.variable(n2), opti.variable(n2), n2))
        opti.subject_to(X2[:, 0] == X1[:, n1])
        opti.subject_to(opti.bounded(r - width, X2[0, :].T, r + width))
        opti.subject_to(X2[1:, n2] == 0)
        opti.subject_to(opti.bounded(0.5, T2, s.h2_max * n2))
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
        cost = cost + s.reg * (ca.sum1(a) + ca.sum1(b)) * T / n
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "tol": s.ipopt_tol, "max_iter": s.max_iter})
    return {"opti": opti, "par": par, "phases": phases}
