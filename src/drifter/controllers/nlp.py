"""The MCCMPC step solved as one generic nonlinear program (the paper's fmincon comparison, Fig. 17).

Same problem as :meth:`drifter.controllers.mccmpc.MCCMPC.solve`, from the same
:class:`~drifter.controllers.mccmpc.StepProblem` (same state, memory, linearization,
cost and linear constraints), but with the complementarity kept as the nonlinear
equality of eq. (21) instead of being split into three QPs::

    min_{dU_v, dU_p}  |e0 - Phi_v dU_v - Phi_p dU_p|^2 + R (|dU_v|^2 + |dU_p|^2)
    s.t.  x3 <= u_v(k+i) <= u_max,  u_min <= u_p(k+i) <= x3,  move bounds,
          s_v * s_p = 0,  s_v = sum_i (u_v(k+i) - x3),  s_p = sum_i (x3 - u_p(k+i)).

(Each sum is >= 0 under the bounds, so ``s_v s_p = 0`` says one device is idle over the
whole horizon, exactly the union of cases a-c; the three-QP answer is its global
optimum, so a local NLP solver can only match it or do worse.)

Solvers: CasADi + IPOPT (default; the NLP is built once per horizon and solved with
parameters) or SciPy SLSQP. Both start from the all-idle point (case c), which is
feasible (SLSQP from a point a hair's breadth along the valve branch: at the all-idle
point the equality's gradient vanishes and SLSQP's subproblem is singular).
:func:`drifter.experiments.compute_time.compute_time_comparison` times both on the states
of one MCCMPC run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from drifter.controllers.incremental import cumulative_matrix
from drifter.controllers.mccmpc import StepProblem

__all__ = ["ComplementarityNLP", "NLPSolution"]


@dataclass(frozen=True)
class NLPSolution:
    """Result of one NLP solve.

    Attributes
    ----------
    u_c : float
        Actuator target [unit], eq. (23) applied to the device that moves more.
    cost : float
        ``J`` of eq. (20) at the returned point [m^2] (``inf`` when failed).
    dU_v, dU_p : ndarray, shape (Nc,)
    ok : bool
        Solver reported success and the point satisfies the constraints to 1e-6.
    status : str
    """

    u_c: float
    cost: float
    dU_v: np.ndarray
    dU_p: np.ndarray
    ok: bool
    status: str


class ComplementarityNLP:
    """Generic NLP solver for MCCMPC steps of control horizon ``Nc``.

    Parameters
    ----------
    Nc : int
        Control horizon (number of moves per device).
    method : str
        "ipopt" (CasADi) or "slsqp" (SciPy).
    """

    def __init__(self, Nc: int, method: str = "ipopt") -> None:
        if method not in ("ipopt", "slsqp"):
            raise ValueError(f"unknown NLP method {method!r}; use 'ipopt' or 'slsqp'")
        self.Nc, self.method = int(Nc), method
        self._L = cumulative_matrix(self.Nc)
        self._w = self._L.sum(axis=0)  # sum_i (L z)_i = w' z
        if method == "ipopt":
            self._build_ipopt()

    def _build_ipopt(self) -> None:
        import casadi as ca

        n = self.Nc
        z = ca.SX.sym("z", 2 * n)
        Q = ca.SX.sym("Q", 2 * n, 2 * n)
        q = ca.SX.sym("q", 2 * n)
        a = ca.SX.sym("a", 2)  # s_v = a0 + w'z_v, s_p = a1 - w'z_p
        L = ca.DM(self._L)
        w = ca.DM(self._w)
        zv, zp = z[:n], z[n:]
        s_v = a[0] + ca.dot(w, zv)
        s_p = a[1] - ca.dot(w, zp)
        g = ca.vertcat(ca.mtimes(L, zv), ca.mtimes(L, zp), s_v * s_p)
        f = ca.dot(z, ca.mtimes(Q, z)) - 2 * ca.dot(q, z)
        nlp = {"x": z, "p": ca.vertcat(ca.vec(Q), q, a), "f": f, "g": g}
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                "ipopt.max_iter": 500}
        self._ipopt = ca.nlpsol("mccmpc_nlp", "ipopt", nlp, opts)

    def _pieces(self, prob: StepProblem) -> dict[str, Any]:
        n = self.Nc
        Phi = np.hstack([prob.Phi_v, prob.Phi_p])
        Q = Phi.T @ Phi + prob.R * np.eye(2 * n)
        q = Phi.T @ prob.e0
        a = np.array([n * (prob.u_prev_v - prob.x3), n * (prob.x3 - prob.u_prev_p)])
        lbx = np.full(2 * n, -prob.rate_down)  # inf (literal mode) is no bound for both solvers
        ubx = np.full(2 * n, prob.rate_up)
        v_lo, v_hi = prob.x3 - prob.u_prev_v, prob.u_max - prob.u_prev_v
        p_lo, p_hi = prob.u_min - prob.u_prev_p, prob.x3 - prob.u_prev_p
        lbg = np.concatenate([np.full(n, v_lo), np.full(n, p_lo), [0.0]])
        ubg = np.concatenate([np.full(n, v_hi), np.full(n, p_hi), [0.0]])
        x0 = np.concatenate([prob.pinned("v"), prob.pinned("p")])
        return {"Q": Q, "q": q, "a": a, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "x0": x0}

    def solve(self, prob: StepProblem) -> NLPSolution:
        """Solve the step's NLP; never raises on solver failure (``ok`` is then false)."""
        if prob.Nc != self.Nc:
            raise ValueError(f"problem has Nc = {prob.Nc}, this NLP was built for Nc = {self.Nc}")
        pc = self._pieces(prob)
        if self.method == "ipopt":
            res = self._ipopt(
                x0=pc["x0"], p=np.concatenate([pc["Q"].ravel(order="F"), pc["q"], pc["a"]]),
                lbx=pc["lbx"], ubx=pc["ubx"], lbg=pc["lbg"], ubg=pc["ubg"],
            )
            z = np.asarray(res["x"]).ravel()
            stats = self._ipopt.stats()
            ok, status = bool(stats["success"]), str(stats["return_status"])
        else:
            z, ok, status = self._slsqp(pc)
        n = self.Nc
        dU_v, dU_p = z[:n], z[n:]
        ok = ok and self._feasible(prob, pc, z)
        cost = prob.cost(dU_v, dU_p) if ok else math.inf
        u_v, u_p = prob.u_prev_v + dU_v[0], prob.u_prev_p + dU_p[0]
        u_c = u_v if (u_v - prob.x3) > (prob.x3 - u_p) else u_p
        return NLPSolution(float(u_c), cost, dU_v, dU_p, ok, status)

    def _slsqp(self, pc: dict[str, Any]) -> tuple[np.ndarray, bool, str]:
        from scipy.optimize import minimize

        n, L, w = self.Nc, self._L, self._w
        Q, q, a = pc["Q"], pc["q"], pc["a"]
        G = np.zeros((2 * n, 2 * n))
        G[:n, :n] = L
        G[n:, n:] = L

        def comp(z: np.ndarray) -> np.ndarray:
            return np.array([(a[0] + w @ z[:n]) * (a[1] - w @ z[n:])])

        cons = [
            {"type": "ineq", "fun": lambda z: G @ z - pc["lbg"][:-1], "jac": lambda z: G},
            {"type": "ineq", "fun": lambda z: pc["ubg"][:-1] - G @ z, "jac": lambda z: -G},
            {"type": "eq", "fun": comp},
        ]
        # At the all-idle start both sums are 0 and the complementarity's gradient vanishes
        # (SLSQP: "singular matrix"); nudge the first valve move to a feasible point nearby.
        x0 = pc["x0"].copy()
        x0[0] += 1e-3 * max(0.0, min(pc["ubx"][0], pc["ubg"][0]) - x0[0])
        res = minimize(
            lambda z: z @ Q @ z - 2 * q @ z, x0, jac=lambda z: 2 * Q @ z - 2 * q,
            method="SLSQP", bounds=list(zip(pc["lbx"], pc["ubx"], strict=True)),
            constraints=cons, options={"ftol": 1e-12, "maxiter": 500},
        )
        return np.asarray(res.x), bool(res.success), str(res.message)

    def _feasible(self, prob: StepProblem, pc: dict[str, Any], z: np.ndarray, tol: float = 1e-6) -> bool:
        n = self.Nc
        if not np.all(np.isfinite(z)):
            return False
        Lz = np.concatenate([self._L @ z[:n], self._L @ z[n:]])
        s_v = pc["a"][0] + self._w @ z[:n]
        s_p = pc["a"][1] - self._w @ z[n:]
        return bool(
            np.all(z >= pc["lbx"] - tol) and np.all(z <= pc["ubx"] + tol)
            and np.all(Lz >= pc["lbg"][:-1] - tol) and np.all(Lz <= pc["ubg"][:-1] + tol)
            and abs(s_v * s_p) <= tol * max(1.0, abs(s_v) + abs(s_p))
        )
