"""MCCMPC (Sec. III-B, Algorithm 1): MPC with the complementarity handled by three QPs.

Each step: linearize the two-input smooth model of eq. (15) at the measured state,
discretize it by exact ZOH (eq. 16-17), form the incremental output-augmented model
(eq. 18), its prediction ``Y = F xi + Phi_v dU_v + Phi_p dU_p`` (eq. 19), and minimize
``J = |Rs - Y|^2 + R |dU|^2`` (eq. 20-21) three times (eq. 22):

    a) valve idle ``u_v = x3``, pump free ``u_min <= u_p <= x3``
    b) pump idle ``u_p = x3``, valve free ``x3 <= u_v <= u_max``
    c) both idle.

The case of least cost wins and is mapped to ``u_c`` by eq. (23). The bounds of (22)
hold at every one of the ``Nc`` moves with ``x3`` the measured actuator output. Cases
a and b are QPs solved by DAQP; case c has no free variable (its cost is evaluated).

Deviations from the paper (``literal=False``, the default) and why
-------------------------------------------------------------------
The printed reading (``literal=True``) linearizes the full eq. (15) with ``ks = 100``
at the previous two-input command ``u(k-1)``. That linearization is degenerate: the
sigmoid slope ``S'`` is ``ks/2 = 50`` at 0 and ~1e-41 one unit away, so

- the device that moved last step (its target now about 1 unit or more from ``x3``,
  or reached) has its gain either at the maximum or collapsed to zero: the model
  alternately says "the pump/valve does nothing" and "the actuator jumps";
- at an idle actuator both slopes are maximal, and the idle input, pinned at
  ``x3(k)``, acts as a spring: the linear model lets ``x3`` jump to
  ``(f u_v + k_p u_p) / (f + k_p)`` within one sample, about 0.12-0.25 of a valve
  command and 0.75-0.88 of a pump command, instead of moving to the command;
- nothing in it knows the rate limits (valve ``f(d)``, pump ``k_p``), which are what
  binds in a dive.

The default keeps the method (two-input model, three QPs, least cost, eq. 23) and
fixes the model:

1. Linearization point ``u* = (x3, x3)``: the measured actuator output. The actuator
   stops at its target, so with the rate constraints of item 3 the previous target
   *is* ``x3`` (up to the margin); the measurement stays right when it was not
   reached (end stop, a fallback step).
2. Branch models: on case a the valve is idle at every instant (``u_v == x3``), so
   its sigmoid term and every derivative of it vanish; the pump's forced response
   ``Phi_p`` comes from eq. (15) without the valve term, ``Phi_v`` likewise from the
   valve branch. The free response ``F xi`` (no move on either channel, case c) comes
   from the full eq. (15) at ``(x3, x3)``, where both idle inputs hold the actuator
   in place. With ``ks = 100`` each branch's actuator pole is ``-ks/2 * rate``
   (-56 to -470 /s): the linear model moves the actuator to its target within the
   sample, which is what the exact actuator does when the target is reachable.
   Discretized by the closed-form ZOH of :func:`drifter.model.discretize_chain`
   (the same matrices as ``scipy.linalg.expm``, checked in the tests, in a few
   microseconds instead of 0.1-0.9 ms).
3. Rate limits as linear constraints on every predicted move:
   ``-k_p dt (1 - margin) <= du <= f(d') dt (1 - margin)`` with ``d' = max(0, d - |v| dt)``
   (the valve is slowest at the shallowest depth the drifter can reach within the
   sample). Every issued target is then reached inside its sample.
4. ``dx(k)`` of the first step is 0 (the drifter starts at rest).
5. A move smaller than ``min_move`` (0.01 unit) is not issued: the actuator holds
   (case c). The simulated plant and sensors are exact, so at rest every controller
   otherwise keeps correcting 1e-9 m errors with 1e-12 unit moves, each a pump/valve
   reversal: hundreds of "switches" that no real valve could make and that say
   nothing about the controller. (Only ``_step`` applies it; :meth:`solve` is eq. 22-23.)

If a QP fails (an exception, infeasible, an iteration limit, an answer that
does not solve the problem: :class:`~drifter.controllers.qp.DenseQP`), the
step holds the actuator (case c, ``u_c = x3``, which needs no solver), under the failure
policy of :meth:`drifter.controllers.base.Controller.solver_failed`: counted, warned once
per run, warm starts dropped. A step never raises for a solver failure and never returns NaN.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from drifter.controllers.base import Controller, register_controller
from drifter.controllers.incremental import (
    CondensedCost,
    IncrementalMPCOptions,
    MoveQP,
    augment,
    move_scale,
    output_rows,
    single_input_phi,
)
from drifter.model import discretize, discretize_chain, jacobian
from drifter.physics import SIGMOID_STEEPNESS

__all__ = ["MCCMPC", "MCCMPCOptions", "StepProblem", "StepSolution"]

# An ascent keeps within the valve's braking envelope (MCCMPCOptions.ascent_envelope) until this
# close to its setpoint [m]: a hold's noise around the setpoint is no ascent.
ENVELOPE_FROM = 0.5
CASES = ("a", "b", "c")  # a: valve idle (pump moves), b: pump idle (valve moves), c: both idle


@dataclass(frozen=True)
class StepProblem:
    """One MCCMPC step's optimization problem in the two-input form (eq. 19-21).

    ``J(dU_v, dU_p) = |e0 - Phi_v dU_v - Phi_p dU_p|^2 + R (|dU_v|^2 + |dU_p|^2)`` with
    ``u_v(k+i) = u_prev_v + sum_{j<=i} dU_v[j]`` (likewise ``u_p``), subject to
    ``x3 <= u_v <= u_max``, ``u_min <= u_p <= x3`` at every move, the move bounds
    ``-rate_down <= dU <= rate_up`` on both channels, and the complementarity
    ``sum_i (u_v(k+i) - x3) * sum_i (x3 - u_p(k+i)) = 0`` (eq. 11 over the horizon:
    each sum is >= 0, so it is zero only if that device is idle at every move).

    Attributes
    ----------
    Phi_v, Phi_p : ndarray, shape (Np, Nc)
        Forced output response [m/unit] of valve / pump moves.
    e0 : ndarray, shape (Np,)
        ``Rs - F xi`` [m]: tracking error of the free response.
    x3, u_prev_v, u_prev_p, u_min, u_max : float
        Actuator output, previous inputs and end stops [unit].
    rate_up, rate_down : float
        Largest move per sample up (valve) and down (pump) [unit]; ``inf`` if none.
    R : float
        Move weight per unit^2 (the controller's ``R / move_scale^2``) [m^2/unit^2].
    """

    Phi_v: np.ndarray
    Phi_p: np.ndarray
    e0: np.ndarray
    x3: float
    u_prev_v: float
    u_prev_p: float
    u_min: float
    u_max: float
    rate_up: float
    rate_down: float
    R: float

    @property
    def Nc(self) -> int:
        return self.Phi_v.shape[1]

    def pinned(self, channel: str) -> np.ndarray:
        """Moves that hold an idle channel at ``x3`` for the whole horizon."""
        z = np.zeros(self.Nc)
        z[0] = self.x3 - (self.u_prev_v if channel == "v" else self.u_prev_p)
        return z

    def cost(self, dU_v: np.ndarray, dU_p: np.ndarray) -> float:
        """``J`` of eq. (20) [m^2] for given moves."""
        err = self.e0
        if dU_v.any():
            err = err - self.Phi_v @ dU_v
        if dU_p.any():
            err = err - self.Phi_p @ dU_p
        return float(err @ err + self.R * (dU_v @ dU_v + dU_p @ dU_p))


@dataclass(frozen=True)
class StepSolution:
    """Result of one MCCMPC step.

    Attributes
    ----------
    case : str
        Winning case, "a", "b" or "c" (``c`` also when a QP failed).
    u_c : float
        Actuator target [unit] (eq. 23).
    u_v, u_p : float
        First valve / pump input of the winning case [unit].
    costs : dict
        Cost of each case (``inf`` where the QP failed).
    dU_v, dU_p : ndarray, shape (Nc,)
        Winning move sequences.
    failure : str
        Why a case's QP failed ("" if none did); the step then holds (case c).
    """

    case: str
    u_c: float
    u_v: float
    u_p: float
    costs: dict
    dU_v: np.ndarray
    dU_p: np.ndarray
    failure: str = ""


@dataclass(frozen=True)
class MCCMPCOptions(IncrementalMPCOptions):
    """Options of :class:`MCCMPC`: those of every incremental MPC
    (:class:`~drifter.controllers.incremental.IncrementalMPCOptions`) and the method's own.

    The defaults of ``Np``, ``Nc`` and ``R`` are the picks of ``drifter tune mccmpc``.

    Attributes
    ----------
    ks : float
        Sigmoid steepness of eq. (14) [1/unit; s/m in the drag term]; default
        :data:`drifter.physics.SIGMOID_STEEPNESS` (the paper's 100).
    literal : bool
        The printed reading (full eq. 15 linearized at ``u(k-1)``, no rate limits).
    rate_margin : float
        Fraction kept in reserve below the physical rates (default 2 %).
    descent_factor : float or None
        With a number ``c``, a step toward a setpoint ``r`` deeper than the drifter (a
        descent) predicts ``c Np f(r) / k_p`` samples, within ``[Nc, Np]``: a descent is
        braked by the pump (``k_p``), an ascent by the valve (``f``, slowest near the surface),
        and the horizon follows the braking device's time (an ascent keeps ``Np``, which
        must see the valve's braking). A shorter horizon lands a descent sooner. None (the
        controller's default): ``Np`` both ways. A pilot's default
        (:attr:`MCCMPC.pilot_defaults`) is 1.75: 26 samples to 3 m and 40 to 10 m for the
        paper's drifter, whose pump is 3-5 times its valve (25-40 landed its noisy dives within
        15 s of the time-optimal settling, 20 overshot by 5 %); ``Np`` for a pump as slow as
        the valve. The rule knows the devices' rates, not the drifter's inertia: for a
        drifter twice as heavy a 3 m dive overshoots by 3.4 % (1.3 % with ``Np`` both ways):
        retune with ``drifter tune mccmpc``.
    ascent_envelope : float
        With a number ``c > 0``, an ascent more than :data:`ENVELOPE_FROM` m from its setpoint
        keeps the actuator no lighter than ``c n`` [unit] below the neutral offset, ``n = (2 (d -
        r) f'(r) sqrt(k / k_uF))^(2/3)``: the net setting whose return at the valve's rate
        ``f'(r)`` (the rate the plan relies on) the remaining rise absorbs, rising at its
        terminal speed ``sqrt(k_uF n / k)`` while the valve returns it (a bound on the pump
        moves' positions, never above the actuator as it is). The valve brakes an ascent
        slowly, and the QPs' ``Nc`` moves do not see that braking: without it a 10 -> 2 m
        ascent drove the actuator to 113 units light and surfaced on a drifter with 20 % more
        drag and a gain, pump and valve 20 % weaker. 0 (the controller's default): no bound. A
        pilot's default is 0.5.
    """

    Np: int = 70
    Nc: int = 10
    R: float = 1.0
    ks: float = SIGMOID_STEEPNESS
    literal: bool = False
    rate_margin: float = 0.02
    descent_factor: float | None = None
    ascent_envelope: float = 0.0

    def validate(self) -> None:
        super().validate()
        self.check_positive("ks")
        self.check_positive("ascent_envelope", allow_zero=True)
        if self.descent_factor is None:
            object.__setattr__(self, "descent_factor", 0.0)  # TOML holds no None: 0 is off
        self.check_positive("descent_factor", allow_zero=True)
        if not 0 <= self.rate_margin < 1:
            raise ValueError(f"option 'rate_margin' must be in [0, 1), got {self.rate_margin!r}")


@register_controller("mccmpc")
class MCCMPC(Controller):
    """Modified complementary-constrained MPC (Algorithm 1), see the module docstring.

    Options: :class:`MCCMPCOptions`.
    """

    name = "mccmpc"
    Options = MCCMPCOptions
    # A pilot lands its descents with a horizon of the pump's braking (MCCMPCOptions.descent_factor):
    # on noisy estimates the 70-sample one settles up to 27 s past the time-optimal 5 % settling.
    # Its ascents keep within the valve's braking envelope (ascent_envelope): on the 16 plants 20 %
    # off their datasheet a noisy 10 -> 2 m ascent overshot by 15-25 % on 6, 2 to the surface,
    # without; with 0.5 by 1.14 % at most (drifter sensing-study, "corner ascents").
    pilot_defaults = {"descent_factor": 1.75, "ascent_envelope": 0.5}

    def _setup(self) -> None:
        o = self.options
        self.Np, self.Nc, self.R, self.ks = o.Np, o.Nc, o.R, o.ks
        self.literal, self.rate_margin = o.literal, o.rate_margin
        # One QP per case, each warm-started from its own previous solution.
        self._qp = {"a": MoveQP(o.Nc, o.qp_solver), "b": MoveQP(o.Nc, o.qp_solver)}

    def _drop_warm_start(self) -> None:
        for qp in self._qp.values():
            qp.drop_warm_start()

    def _reset(self) -> None:
        self._x_prev: np.ndarray | None = None
        self._u_prev: tuple[float, float] | None = None  # literal mode: (u_v, u_p) of k-1

    # -- the step, split so that another solver can work on the same problem ----------

    def problem(self, x: np.ndarray, r: float) -> StepProblem:
        """The optimization problem of this step from ``x`` and the internal memory.

        Does not change the memory (call :meth:`commit` for that).
        """
        x = np.asarray(x, dtype=float)
        dx = np.zeros(3) if self._x_prev is None else x - self._x_prev
        xi = np.append(dx, x[0])
        if self.literal:
            return self._literal_problem(x, xi, r)
        return self._branch_problem(x, xi, r)

    def _branch_problem(self, x: np.ndarray, xi: np.ndarray, r: float) -> StepProblem:
        p, dt, x3 = self.params, self.dt, x[2]
        Ac, Bc = jacobian(x, x3, x3, p, self.ks)
        a, b = Ac[1, 1], Ac[1, 2]
        g_v, g_p = Bc[2, 0], Bc[2, 1]
        A = np.zeros((3, 4, 4))  # augmented eq. (18): idle (free response), valve, pump branch
        B = np.zeros((3, 4))
        for i, g in enumerate((g_v + g_p, g_v, g_p)):
            Ad, Bd = discretize_chain(a, b, g, dt)
            A[i, :3, :3] = Ad
            A[i, 3, :3] = Ad[0]
            B[i, :3] = Bd
            B[i, 3] = Bd[0]
        A[:, 3, 3] = 1.0
        K = output_rows(A, self.horizon(x, r))  # (3, Np+1, 4): rows C A^i
        e0 = r - K[0, 1:] @ xi
        h_v = K[1, :-1] @ B[1]
        h_p = K[2, :-1] @ B[2]
        keep = 1.0 - self.rate_margin
        rate_up = keep * p.valve_rate(max(0.0, x[0] - abs(x[1]) * dt)) * dt
        return StepProblem(
            Phi_v=single_input_phi(h_v, self.Nc), Phi_p=single_input_phi(h_p, self.Nc), e0=e0,
            x3=x3, u_prev_v=x3, u_prev_p=x3, u_min=self._lightest(x, r), u_max=p.u_max,
            rate_up=rate_up, rate_down=keep * p.k_p * dt, R=self.R / move_scale(p, dt) ** 2,
        )

    def _lightest(self, x: np.ndarray, r: float) -> float:
        """The lightest actuator setting [unit] the step may plan (:class:`MCCMPCOptions`
        ``ascent_envelope``; ``u_min`` otherwise)."""
        c, p = self.options.ascent_envelope, self.params
        if not (c > 0.0 and x[0] - r > ENVELOPE_FROM):
            return p.u_min
        valve = (1.0 - self.rate_margin) * p.valve_rate(r)
        net = (2.0 * (x[0] - r) * valve * math.sqrt(p.k / p.k_uF)) ** (2.0 / 3.0)
        return max(p.u_min, min(p.neutral_offset - c * net, float(x[2])))

    def horizon(self, x: np.ndarray, r: float) -> int:
        """The prediction horizon [samples] of a step from ``x`` to ``r`` [m] (see
        :class:`MCCMPCOptions` ``descent_factor``)."""
        factor, p = self.options.descent_factor, self.params
        if not (factor > 0.0 and r > x[0]):
            return self.Np
        samples = math.ceil(factor * self.Np * p.valve_rate(r) / p.k_p)
        return min(max(samples, self.Nc), self.Np)

    def _literal_problem(self, x: np.ndarray, xi: np.ndarray, r: float) -> StepProblem:
        p, x3 = self.params, x[2]
        u_v, u_p = self._u_prev if self._u_prev is not None else (x3, x3)
        Ac, Bc = jacobian(x, u_v, u_p, p, self.ks)
        Ad, Bd = discretize(Ac, Bc, self.dt)
        A_aug, B_aug = augment(Ad, Bd)
        K = output_rows(A_aug, self.horizon(x, r))
        h = K[:-1] @ B_aug
        return StepProblem(
            Phi_v=single_input_phi(h[:, 0], self.Nc), Phi_p=single_input_phi(h[:, 1], self.Nc),
            e0=r - K[1:] @ xi, x3=x3, u_prev_v=u_v, u_prev_p=u_p, u_min=p.u_min,
            u_max=p.u_max, rate_up=math.inf, rate_down=math.inf,
            R=self.R / move_scale(p, self.dt) ** 2,
        )

    def solve(self, prob: StepProblem) -> StepSolution:
        """Solve cases a, b (QPs) and c (no freedom), take the least cost (eq. 22-23).

        A failed QP makes the answer case c (hold), with the reason in ``failure``.
        """
        pin_v, pin_p = prob.pinned("v"), prob.pinned("p")
        costs = {"c": prob.cost(pin_v, pin_p)}
        moves = {"c": (pin_v, pin_p)}
        failed = []
        for case, Phi, Phi_idle, pin_idle, u_prev, lo, hi in (
            ("a", prob.Phi_p, prob.Phi_v, pin_v, prob.u_prev_p, prob.u_min, prob.x3),
            ("b", prob.Phi_v, prob.Phi_p, pin_p, prob.u_prev_v, prob.x3, prob.u_max),
        ):
            e = prob.e0 - Phi_idle @ pin_idle if pin_idle[0] != 0.0 else prob.e0
            cost = CondensedCost.build(Phi, e, prob.R, prob.R * pin_idle[0] ** 2)
            res = self._qp[case].solve(cost.H, cost.f, -prob.rate_down, prob.rate_up,
                                       lo - u_prev, hi - u_prev)
            if not res.ok:
                failed.append(f"QP of case {case} failed ({res.status}) at x3 = {prob.x3:.6g}")
                continue
            moves[case] = (pin_v, res.z) if case == "a" else (res.z, pin_p)
            costs[case] = cost.cost(res.z)
        x3 = prob.x3
        if failed:
            return StepSolution("c", x3, x3, x3, costs, pin_v, pin_p, "; ".join(failed))
        case = min(CASES, key=lambda c: costs[c])  # ties: a, b, c in the paper's order
        dU_v, dU_p = moves[case]
        # The idle input is x3 exactly (eq. 22); the solver meets bounds to its tolerance
        # (1e-6), so eq. (12) is enforced exactly here.
        u_v = max(prob.u_prev_v + dU_v[0], x3) if case == "b" else x3
        u_p = min(prob.u_prev_p + dU_p[0], x3) if case == "a" else x3
        u_c = u_p if case == "a" else u_v  # eq. (23); case c: u_v = u_p = x3
        return StepSolution(case, float(u_c), float(u_v), float(u_p), costs, dU_v, dU_p)

    def commit(self, x: np.ndarray, sol: StepSolution) -> None:
        """Store the memory the next step needs (previous state; literal: previous inputs)."""
        self._x_prev = np.array(x, dtype=float)
        x3 = float(x[2])
        if sol.case == "a":
            self._u_prev = (x3, sol.u_p)
        elif sol.case == "b":
            self._u_prev = (sol.u_v, x3)
        else:
            self._u_prev = (x3, x3)

    def memory(self) -> tuple:
        """Snapshot of the internal memory (previous state and inputs) for :meth:`restore`."""
        x_prev = None if self._x_prev is None else self._x_prev.copy()
        return (x_prev, self._u_prev)

    def restore(self, memory: tuple) -> None:
        """Set the internal memory from a :meth:`memory` snapshot (e.g. to re-solve a step)."""
        x_prev, u_prev = memory
        self._x_prev = None if x_prev is None else np.array(x_prev, dtype=float)
        self._u_prev = u_prev

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        sol = self.solve(self.problem(x, r))
        if sol.case != "c" and abs(sol.u_c - x[2]) < self.options.min_move:
            x3 = float(x[2])
            sol = dataclasses.replace(sol, case="c", u_c=x3, u_v=x3, u_p=x3)
        self.commit(x, sol)
        if sol.failure:
            return self.solver_failed(sol.failure, x)
        return sol.u_c
