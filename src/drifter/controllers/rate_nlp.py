"""``rate-nlp``: the nonlinear reference of ``rate-mpc`` (the same problem, CasADi + IPOPT).

Same decision (actuator rates ``w_j`` over the horizon), same cost, same one-sided
overshoot soft constraint, same actuator model as :mod:`drifter.controllers.rate_mpc`,
but nothing is linearised: the drag ``k v|v|`` is kept, the valve bound
``w_j <= f(d)`` holds at the predicted depths at both ends of every sample (nonlinear
constraints), and the problem is solved to convergence by IPOPT every step
(multiple shooting, exact Hessian, warm-started from the previous solution shifted by
one sample, primal and dual).

Actuator model inside a sample, as the plant does it: the device runs at full rate
``R`` for ``tau = |w| h / R`` and then holds (two RK4 pieces per sample). ``|w|`` is
smoothed as ``sqrt(w^2 + eps^2)`` (``eps = 1e-3`` unit/s) so the NLP is twice
differentiable; the move ``u_{j+1} = u_j + w_j h`` is exact.

It exists to show what the QP version gives away: run both side by side
(``drifter rate-study`` / ``benchmarks/bench_rate_mpc.py``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from drifter.controllers.rate_mpc import RateMPC, RateMPCOptions
from drifter.params import DrifterParams
from drifter.physics import acceleration, valve_rate

__all__ = ["RateNLP", "RateNLPOptions"]

_EPS_ABS = 1e-3  # smoothing of |w| [unit/s]


def _mechanics(p: DrifterParams):
    def rhs(v: ca.SX, u: ca.SX) -> ca.SX:
        return acceleration(v, u, p.m, p.k, p.k_uF)

    return rhs


def _piece(d, v, u, rate, length, rhs, substeps=2):
    """RK4 over ``length`` with ``du/dt = rate`` (symbolic)."""
    h = length / substeps
    for _ in range(substeps):
        k1v = rhs(v, u)
        k2v = rhs(v + h / 2 * k1v, u + rate * h / 2)
        k3v = rhs(v + h / 2 * k2v, u + rate * h / 2)
        k4v = rhs(v + h * k3v, u + rate * h)
        d = d + h / 6 * (v + 2 * (v + h / 2 * k1v) + 2 * (v + h / 2 * k2v) + (v + h * k3v))
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        u = u + rate * h
    return d, v, u


@functools.lru_cache(maxsize=8)
def _build_solver(params: DrifterParams, grid: tuple[float, ...], dt: float, q: float,
                  q_terminal: float, rho: float, rho_slack: float, v_scale: float,
                  u_scale: float, max_iter: int):
    """The NLP as a CasADi ``nlpsol`` (IPOPT) with parameters ``[x0, r, dir, allow]``."""
    p = params
    n = len(grid)
    rhs = _mechanics(p)
    W = ca.SX.sym("w", n)
    X = ca.SX.sym("x", 3, n)  # states at samples 1..N
    s = ca.SX.sym("s")
    P = ca.SX.sym("p", 6)
    x0, r, direction, allow = P[0:3], P[3], P[4], P[5]

    def f_valve(d):
        return valve_rate(ca.fmax(d, 0.0), p.k_pq, p.k_dp, p.dp0, floor=1e-9)

    g, lbg, ubg = [], [], []
    cost = 0
    prev = x0
    for j in range(n):
        d, v, u = prev[0], prev[1], prev[2]
        w, h = W[j], grid[j]
        rate_full = ca.if_else(w > 0, f_valve(d), p.k_p)
        mag = ca.sqrt(w * w + _EPS_ABS**2)
        tau = ca.fmin(mag * h / rate_full, h)
        # Full-rate piece (the sign of w at full rate), then hold; more RK4 substeps on
        # the long coarse intervals.
        sub = max(2, int(round(2 * h / dt)))
        d1, v1, u1 = _piece(d, v, u, w * h / ca.fmax(tau, 1e-9), tau, rhs, sub)
        d2, v2, _ = _piece(d1, v1, u1, 0.0, h - tau, rhs, sub)
        nxt = ca.vertcat(d2, v2, u + w * h)
        g.append(X[:, j] - nxt)
        lbg += [0.0] * 3
        ubg += [0.0] * 3
        # Valve bound at both ends of the sample; pump bound is a simple bound on w.
        g.append(f_valve(d) - w)
        g.append(f_valve(X[0, j]) - w)
        lbg += [0.0, 0.0]
        ubg += [ca.inf, ca.inf]
        # One-sided overshoot: dir (d - r) <= allow + s.
        g.append(allow + s - direction * (X[0, j] - r))
        lbg.append(0.0)
        ubg.append(ca.inf)
        # End stops.
        g.append(X[2, j])
        lbg.append(p.u_min)
        ubg.append(p.u_max)
        cost += q * (h / dt) * (X[0, j] - r) ** 2 + rho * w * w
        prev = X[:, j]
    cost += q_terminal * ((X[1, -1] / v_scale) ** 2 + (X[2, -1] / u_scale) ** 2)
    cost += rho_slack * (s + s * s)
    z = ca.vertcat(W, ca.vec(X), s)
    nlp = {"x": z, "p": P, "f": cost, "g": ca.vertcat(*g)}
    opts = {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8, "max_iter": max_iter,
                      "warm_start_init_point": "yes", "mu_init": 1e-4},
            "print_time": False}
    solver = ca.nlpsol("rate_nlp", "ipopt", nlp, opts)
    return solver, np.array(lbg, dtype=float), np.array(ubg, dtype=float)


@dataclass(frozen=True)
class RateNLPOptions(RateMPCOptions):
    """Options of :class:`RateNLP`: those of :class:`~drifter.controllers.rate_mpc.RateMPCOptions`.

    ``cold_iterations`` is unused (IPOPT iterates to convergence) and ``adapt`` defaults
    to False and is not used: the reference solves the nominal problem exactly.

    Attributes
    ----------
    max_iter : int
        IPOPT's iteration limit per step; a step that reaches it has failed.
    """

    adapt: bool = False
    max_iter: int = 200

    def validate(self) -> None:
        super().validate()
        if self.max_iter < 1:
            raise ValueError(f"option 'max_iter' must be >= 1, got {self.max_iter!r}")


class RateNLP(RateMPC):
    """Nonlinear reference of ``rate-mpc``: the same MPC problem solved by IPOPT each step.

    Options: :class:`RateNLPOptions`. A step whose IPOPT solve does not report success
    holds the actuator under the failure policy
    (:meth:`drifter.controllers.base.Controller.solver_failed`); its answer is never applied.
    """

    name = "rate-nlp"
    Options = RateNLPOptions

    def _setup(self) -> None:
        super()._setup()
        o, params = self.options, self.params
        self._solver, self._lbg, self._ubg = _build_solver(
            params, tuple(float(h) for h in self._h_grid), self.dt, o.q, o.q_terminal,
            o.rho, o.rho_slack, o.v_scale, o.u_scale, o.max_iter)
        n = self.n
        self._lbx = np.concatenate([np.full(n, -params.k_p), np.full(3 * n, -np.inf), [0.0]])
        self._ubx = np.concatenate([np.full(n, np.inf), np.full(3 * n, np.inf), [np.inf]])

    def _reset(self) -> None:
        super()._reset()
        self._z: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None

    def _drop_warm_start(self) -> None:
        super()._drop_warm_start()
        self._z = self._lam_g = self._lam_x = None

    def plan(self, x: np.ndarray, r: float) -> np.ndarray | None:
        """Solve the NLP from the measured state; the planned rates (N,) [unit/s], ``None`` if it failed."""
        n = self.n
        x = np.asarray(x, dtype=float)
        allow = self.options.overshoot_allow * self._step_size
        par = np.concatenate([x, [r, self._dir, allow]])
        kwargs = {}
        if self._z is None:
            # Cold start: hold the actuator, drift with the measured velocity.
            states = np.tile(x[:, None], (1, n))
            states[0] = x[0] + x[1] * self._t_nodes
            z0 = np.concatenate([np.zeros(n), states.T.ravel(), [0.0]])
        else:
            z0 = self._shifted(self._z)
            kwargs = {"lam_g0": self._lam_g, "lam_x0": self._lam_x}
        sol = self._solver(x0=z0, p=par, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg,
                           ubg=self._ubg, **kwargs)
        stats = self._solver.stats()
        z = np.asarray(sol["x"]).ravel()
        self.last_info = {"status": str(stats.get("return_status", "unknown")),
                          "iterations": float(stats.get("iter_count", -1)), "slack": float(z[-1])}
        if not (stats["success"] and np.all(np.isfinite(z))):
            return None
        self._z = z
        self._lam_g = np.asarray(sol["lam_g"]).ravel()
        self._lam_x = np.asarray(sol["lam_x"]).ravel()
        w = z[:n]
        # The bounds are met by IPOPT to its tolerance; clip to be exact on the first move.
        hi = self.params.valve_rate(float(x[0]))
        w = np.clip(w, -self.params.k_p, None)
        w[0] = min(w[0], hi)
        self._w = w
        return w

    def _shifted(self, z: np.ndarray) -> np.ndarray:
        """The previous solution one sample on, interpolated on the (non-uniform) grid."""
        n, tn, h = self.n, self._t_nodes, self._h_grid
        states = z[n:4 * n].reshape(n, 3)
        later = tn + self.dt
        states_s = np.column_stack([np.interp(later, tn, states[:, i]) for i in range(3)])
        idx = np.minimum(np.searchsorted(tn, later - h, side="right"), n - 1)
        return np.concatenate([z[:n][idx], states_s.ravel(), z[-1:]])
