"""``rate-mpc``: an MPC whose decision is the actuator's rate, one small QP a step.

The binding constraint of this drifter is the rate of its actuator: the valve raises
``u`` at most at ``f(d)``, the pump lowers it at most at ``k_p``, never both at once.
Any rate ``w`` in ``[-k_p, f(d)]`` is realised by one device alone (the valve, or the
pump, running for part of the sample and stopping at the target), so with ``w`` as the
decision the model is exact about the actuator, and the paper's complementarity
constraint becomes the sign of one variable: ``w > 0`` valve, ``w < 0`` pump.

Model and prediction
--------------------
Horizon: ``horizon`` samples of ``dt`` then ``coarse`` intervals of ``coarse_dt``
(default 25 x 1 s + 15 x 5 s = 100 s: braking an ascent with the slow valve takes over a
minute). The rate ``w_j`` is constant per interval, ``u_{j+1} = u_j + w_j h_j`` exactly.
Each step (real-time iteration, one linearisation per sample):

1. the previous prediction, moved on by one sample, gives the linearisation velocities
   (interval midpoints), the depths for the valve bounds and the nominal rates;
2. :func:`predict`: the drag ``k v|v|`` linearised at those velocities, each interval's
   linear ODE discretised exactly (:func:`interval_coefficients`), the actuator moving as
   the plant's does, full device rate then hold (:func:`actuator_forcing`, closed form,
   linearised in ``w``); condensed to ``d = d_c + G w`` without a Python loop;
3. one QP in the rates and one slack (:class:`~drifter.controllers.qp.DenseQP`, DAQP by
   default), warm-started with the previous multipliers shifted by one sample;
4. ``u_c = x3 + w_0 dt``. The plant's actuator stops exactly at ``u_c``; ``w_0`` within
   its bounds means the target is reached inside the sample. A fractional ``w_0`` (the
   device running for part of the sample) is how a 1 Hz controller places a switch
   between samples.

The QP
------
Decision ``z = [w_0 .. w_{N-1}, s]``::

    min  sum_j q (h_j / dt) (d_j - r)^2 + q_t (v_N^2 / v_s^2 + u_N^2 / u_s^2)
         + rho sum_j w_j^2 + rho_s (s + s^2)        (rho_s: rho_slack_down going down)
    s.t. -k_p' <= w_j <= f'_j                               (rate bounds)
         dir * (d_j - r) <= delta + s,   s >= 0             (one-sided overshoot bound)
         u_min <= u_j <= u_max                              (end stops, when reachable)

``f'_j`` is the valve rate at the shallower end of interval ``j`` along the predicted
depth (``f`` grows with depth, so the bound holds over the whole interval; for ``j = 0``
also at most ``f`` at the measured depth); ``k_p'`` and ``f'`` are the rates the
:class:`OnlineEstimator` lets the plan rely on, and in an ascent (``dir < 0``) ``f'_j`` of
the intervals after the first is ``1 - ascent_margin`` of it (the valve brakes an ascent).
``dir`` is the direction of the current depth change (``sign(r - d)`` when the setpoint
changes) and ``delta`` the allowance ``overshoot_allow * |step|``, never less than the
excursion already there: crossing ``r`` in the direction of travel is a soft constraint
with an exact (L1) penalty, crossing back is only the quadratic cost. That asymmetry lands
the approach without bouncing back.

Online estimation (``adapt=True``): :class:`OnlineEstimator` learns ``k_uF / m`` and
``k / m`` (recursive least squares) and the device rates (from targets not reached);
devices not yet verified are planned at ``1 - rate_margin`` of their model rate, with a
full-rate probe on their first full-rate command.

Deviations and choices (see ``docs/rate_mpc.md``)
-------------------------------------------------
- A failed solve (an exception, infeasible, an iteration limit, an answer that
  does not solve the problem: :class:`~drifter.controllers.qp.DenseQP`)
  holds the actuator under the failure policy of
  :meth:`drifter.controllers.base.Controller.solver_failed`, and the next step starts
  from scratch (no previous prediction, no warm start): a bad answer never seeds the next.
- The surface is not in the model: a step to ``r = 0`` is braked like any other (a soft
  arrival); the plant's stop at the surface is not used as a brake.
- A move ``|w_0| dt`` below ``min_move`` (default 0.005 unit) is not issued (the actuator
  holds): the simulated sensors are exact, and without it the controller keeps correcting
  1e-9 m errors with 1e-12 unit reversals that no valve could make. It leaves a steady
  error below 0.1 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drifter.controllers.base import Controller, ControllerOptions, register_controller
from drifter.controllers.qp import INFINITY, MAX_QP_VARIABLES, DenseQP
from drifter.controllers.rate_learning import OnlineEstimator
from drifter.controllers.rate_model import Prediction, predict
from drifter.physics import valve_rate

__all__ = ["RateMPC", "RateMPCOptions"]


@dataclass(frozen=True)
class RateMPCOptions(ControllerOptions):
    """Options of :class:`RateMPC`.

    Attributes
    ----------
    horizon : int or None
        Fine part of the horizon [samples of ``dt``]; ``None``: 25 s worth (resolved to
        that number, so :meth:`~drifter.controllers.base.Controller.settings` shows it).
    coarse : int
        Coarse intervals appended to the horizon...
    coarse_dt : float
        ... of this length [s]: the braking of an ascent by the slow valve takes over a
        minute, so the plan must see that far; rates are constant over each coarse
        interval. The first intervals (what is applied) stay at ``dt``.
    q : float
        Weight on the squared depth error [1/m^2].
    q_terminal : float
        Weight on the terminal velocity and actuator (scaled by ``v_scale``, ``u_scale``).
    rho : float
        Weight on the squared rates [s^2/unit^2] (regularisation).
    overshoot_allow : float
        Allowed crossing of ``r`` in the direction of travel, as a fraction of the step.
    rho_slack : float
        Exact penalty on exceeding it [1/m] (plus ``rho_slack`` times the square [1/m^2]).
    rho_slack_down : float or None
        The penalty in a descent (``None``: ``rho_slack``). The slow valve recovers both a
        descent braked too hard and an ascent that overshoots, and a heavy penalty makes a
        plan on noisy estimates brake hard: a pilot keeps it light going down only.
    min_move : float
        Smallest actuator move issued [unit].
    v_scale, u_scale : float
        Scales of the terminal velocity [m/s] and actuator [unit] in the terminal cost.
    cold_iterations : int
        Linearisation passes on the first step after a reset (no previous prediction).
    adapt : bool
        Learn mechanics and device rates online
        (:class:`~drifter.controllers.rate_learning.OnlineEstimator`).
    adapt_mechanics : bool
        With ``adapt``, learn the mechanics (``k_uF / m``, ``k / m``) as well as the device
        rates; False: the rates only (a pilot's estimator tracks the mechanics).
    rate_margin : float
        Fraction of an unverified device's model rate the plan does not rely on (only
        with ``adapt``).
    ascent_margin : float
        Fraction of the valve's rate an ascent's plan does not rely on beyond its first
        interval: the valve brakes an ascent, slowly, and a drifter whose buoyancy gain is
        weaker than its model's (or whose drag is stronger) brakes later than planned; the
        first interval keeps the full rate, so the plan brakes earlier and the braking,
        when it comes, has the valve's whole rate.
    qp_solver : str
        QP backend (:func:`drifter.controllers.qp.available_solvers`).
    dt : float
        Sample time [s]; also the first prediction intervals.
    """

    horizon: int | None = None
    coarse: int = 15
    coarse_dt: float = 5.0
    q: float = 1.0
    q_terminal: float = 0.1
    rho: float = 1e-4
    overshoot_allow: float = 0.0045
    rho_slack: float = 1e3
    rho_slack_down: float | None = None
    min_move: float = 0.005
    v_scale: float = 0.05
    u_scale: float = 20.0
    cold_iterations: int = 3
    adapt: bool = True
    adapt_mechanics: bool = True
    rate_margin: float = 0.2
    ascent_margin: float = 0.0
    qp_solver: str = "daqp"

    def validate(self) -> None:
        if self.horizon is None:
            object.__setattr__(self, "horizon", max(2, int(round(25.0 / self.dt))))
        if self.horizon < 2:
            raise ValueError(f"option 'horizon' must be >= 2 samples, got {self.horizon!r}")
        if self.horizon + self.coarse + 1 > MAX_QP_VARIABLES:  # the rates and one slack
            raise ValueError(f"options 'horizon' + 'coarse' + 1 (the QP's variables) must be at most "
                             f"{MAX_QP_VARIABLES} (drifter.controllers.qp.MAX_QP_VARIABLES), got "
                             f"{self.horizon} + {self.coarse} + 1")
        if self.coarse < 0 or self.cold_iterations < 1:
            raise ValueError("options 'coarse' must be >= 0 and 'cold_iterations' >= 1, got "
                             f"{self.coarse!r}, {self.cold_iterations!r}")
        self.check_positive("q", "rho", "v_scale", "u_scale", "coarse_dt")
        self.check_positive("q_terminal", "overshoot_allow", "rho_slack", "min_move", allow_zero=True)
        if self.rho_slack_down is None:
            object.__setattr__(self, "rho_slack_down", self.rho_slack)
        self.check_positive("rho_slack_down", allow_zero=True)
        for name in ("rate_margin", "ascent_margin"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"option {name!r} must be in [0, 1), got {getattr(self, name)!r}")


@register_controller("rate-mpc")
class RateMPC(Controller):
    """Rate-decision MPC, one DAQP QP per step (real-time iteration).

    Options: :class:`RateMPCOptions`.
    """

    name = "rate-mpc"
    Options = RateMPCOptions
    # In a pilot the estimator tracks the drifter; learning the mechanics again from its
    # estimates fights it (sensing-study: settling within T*5% + 15 s in 46 % of the goal
    # runs with it, 79 % without); the device rates are still learned. On estimates the
    # exact penalty on crossing r hedges against their noise by braking early and hard, and a
    # dive braked too hard rises back on the slow valve: in a pilot the penalty is light going
    # down (goal runs at 3 and 10 m, offsets 5-60, seeds 0-5: 5 % settling within T*5% + 15 s
    # in 33 of 36 with 3, 15 of 36 with 1e3; overshoot up to 1.75 %). Going up it stays: light
    # there too, 10 -> 2 m ascents overshot by 9-13 % against 2.5-6 %. A pilot weighs the rates
    # ten times more (rho): on a drifter livelier than its datasheet (drag 20 % lower, buoyancy
    # gain 20 % higher, both devices 20 % slower) the estimated neutral point swings with the
    # unexpected accelerations, and with rho = 1e-4 the controller followed it into a limit
    # cycle of +-0.5 m (3 of 4 noise seeds); with 1e-3 all hold within 1 cm, and the goal runs'
    # dives at 3 m that settled 24 s late on one seed land in time. A pilot's ascents plan
    # their braking on half the valve's rate (ascent_margin): noisy 10 -> 2 m ascents of this
    # drifter overshot by 2.5-6.0 % without, and on the +-20 % corners (drag, gain, devices)
    # 8 of 16 by 15-25 %, 4 of them to the surface; with 0.5 they overshoot by 0.2-0.5 %
    # (settling in 86 s against 69-94 s), the corners by 2.6 % at most.
    pilot_defaults = {"adapt_mechanics": False, "rho_slack_down": 3.0, "rho": 1e-3, "ascent_margin": 0.5}

    def _setup(self) -> None:
        o = self.options
        self.n = o.horizon + o.coarse
        self._h_grid = np.array([self.dt] * o.horizon + [o.coarse_dt] * o.coarse)
        self._t_nodes = np.cumsum(self._h_grid)  # node times from now [s]
        self._weights = self._h_grid / self.dt  # depth-error weight ~ time represented
        self.rate_margin = o.rate_margin if o.adapt else 0.0
        self._reg = 2.0 * o.rho * np.eye(self.n)
        # Decision z = [w (n), s]: rates and the overshoot slack.
        self._nz = self.n + 1
        self._qp = DenseQP(self._nz, o.qp_solver, equalities=False)
        self.last_info: dict[str, float] = {}

    def _reset(self) -> None:
        self._w = np.zeros(self.n)
        self._d_pred: np.ndarray | None = None
        self._v_pred: np.ndarray | None = None
        self._dual: np.ndarray | None = None
        self._r: float | None = None
        self._dir = 1.0
        self._step_size = 1.0
        self._estimator = OnlineEstimator(self.params, margin=self.rate_margin,
                                          mechanics=self.options.adapt_mechanics)
        self._model = self._estimator.model()
        self._last: tuple[float, np.ndarray, float] | None = None  # (t, x, u_c)

    def _drop_warm_start(self) -> None:
        # Neither the prediction nor the multipliers of a failed solve may seed the next.
        self._w = np.zeros(self.n)
        self._d_pred = self._v_pred = None
        self._dual = None
        self._qp.drop_warm_start()

    # -- one step ----------------------------------------------------------------------

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        o = self.options
        if o.adapt and self._last is not None and abs(t - self._last[0] - self.dt) < 1e-9:
            self._estimator.update(self._last[1], self._last[2], x, self.dt)
            self._model = self._estimator.model()
        if self._r is None or r != self._r:
            self._on_new_setpoint(x, r)
        w = self.plan(x, r)
        if w is None:
            u_c = self.solver_failed(f"QP failed ({self.last_info['status']}) at x = {x.tolist()}", x)
        else:
            move = self._probe(w[0], float(x[0])) * self.dt
            u_c = float(x[2]) if abs(move) < o.min_move else float(x[2] + move)
        self._last = (t, x.copy(), u_c)
        return u_c

    def reframe(self, shift: float) -> None:
        if self._last is not None and shift:
            t, x, u_c = self._last
            x = x.copy()
            x[2] -= shift
            self._last = (t, x, u_c - shift)

    def _probe(self, w0: float, depth: float) -> float:
        """A full-rate move of a device not yet verified is issued at its model rate."""
        est = self._estimator
        if not self.options.adapt or w0 == 0.0:
            return w0
        device = "valve" if w0 > 0 else "pump"
        if est.verified[device]:
            return w0
        model_rate = self.params.valve_rate(depth) if w0 > 0 else self.params.k_p
        planned_full = est.planning_scale(device) * model_rate
        if abs(w0) >= (1.0 - 1e-6) * planned_full:
            return math.copysign(model_rate, w0)
        return w0

    def _on_new_setpoint(self, x: np.ndarray, r: float) -> None:
        gap = r - float(x[0])
        if gap != 0.0:
            self._dir = math.copysign(1.0, gap)
        self._step_size = max(abs(gap), 1e-3)
        self._r = r
        self._dual = None  # the old active set belongs to another problem

    def plan(self, x: np.ndarray, r: float) -> np.ndarray | None:
        """Solve the QP from the measured state; the planned rates (N,) [unit/s], ``None`` if it failed.

        Stores the plan and its prediction (the next step's linearisation) in the
        controller, and solver facts in ``last_info``.
        """
        x = np.asarray(x, dtype=float)
        passes = 1
        if self._v_pred is None:
            # Cold start: no previous prediction; linearise at the measured velocity and
            # iterate a few times on this first step.
            self._v_pred = np.full(self.n, float(x[1]))
            self._d_pred = np.full(self.n, float(x[0]))
            passes = self.options.cold_iterations
            shift = 0.0
        else:
            shift = self.dt
        for i in range(passes):
            planned = self._iterate(x, r, shift if i == 0 else 0.0)
            if planned is None:
                return None
            w, pred = planned
            self._d_pred = pred.d_c + pred.d_G @ w
            self._v_pred = pred.v_c + pred.v_G @ w
            self._w = w
        return self._w

    def _iterate(self, x: np.ndarray, r: float, shift: float) -> tuple[np.ndarray, Prediction] | None:
        n, model, tn = self.n, self._model, self._t_nodes
        # Previous prediction moved on by ``shift`` [s] (one sample, or 0 when iterating
        # on the same step): velocities at the interval midpoints (the linearisation),
        # depths at the nodes (the valve bounds), rates at the interval starts.
        later = tn + shift
        v_b = np.concatenate([[x[1]], np.interp(later, tn, self._v_pred)])
        d_b = np.concatenate([[x[0]], np.interp(later, tn, self._d_pred)])
        v_lin = 0.5 * (v_b[:-1] + v_b[1:])
        hi = self._valve_bounds(d_b)
        lo = np.full(n, -model.pump_rate)
        idx = np.minimum(np.searchsorted(tn, later - self._h_grid, side="right"), n - 1)
        w_lin = np.clip(self._w[idx], lo, hi)
        pred = predict(x, v_lin, w_lin, hi, model, self._h_grid)
        H, f = self._cost(pred, r)
        A, b_lo, b_hi = self._constraints(pred, x, r)
        lower = np.concatenate([lo, [0.0], b_lo])
        bound = hi
        if self._dir < 0.0:  # an ascent: its braking planned on less than the valve's rate
            bound = np.concatenate([hi[:1], hi[1:] * (1.0 - self.options.ascent_margin)])
        upper = np.concatenate([bound, [INFINITY], b_hi])
        # Warm start: the previous multipliers shifted by one sample.
        res = self._qp.solve(H, f, lower, upper, A, dual_start=self._dual)
        self.last_info = {"status": res.status, "slack": float(res.z[n]) if res.ok else math.nan}
        if not res.ok:
            return None
        self._dual = self._shift(res.duals)
        return np.clip(res.z[:n], lo, bound), pred

    # -- QP data -------------------------------------------------------------------------

    def _valve_bounds(self, d_path: np.ndarray) -> np.ndarray:
        """Valve rate bound per sample [unit/s]: ``f`` at the shallower end of the sample."""
        p = self.params
        shallow = np.maximum(np.minimum(d_path[:-1], d_path[1:]), 0.0)
        return valve_rate(shallow, self._model.valve_scale * p.k_pq, p.k_dp, p.dp0)

    def _cost(self, pred: Prediction, r: float) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        G, e = pred.d_G, pred.d_c - r
        gv, cv = pred.v_G[-1], pred.v_c[-1]
        gu, cu = pred.u_G[-1], pred.u_c[-1]
        o = self.options
        qv = o.q_terminal / o.v_scale**2
        qu = o.q_terminal / o.u_scale**2
        Gq = G * (o.q * self._weights)[:, None]
        H = np.zeros((self._nz, self._nz))
        H[:n, :n] = 2.0 * (G.T @ Gq + qv * np.outer(gv, gv) + qu * np.outer(gu, gu))
        H[:n, :n] += self._reg
        rho_slack = o.rho_slack if self._dir < 0.0 else o.rho_slack_down
        H[n, n] = 2.0 * rho_slack
        f = np.zeros(self._nz)
        f[:n] = 2.0 * (Gq.T @ e + qv * cv * gv + qu * cu * gu)
        f[n] = rho_slack
        return H, f

    def _constraints(self, pred: Prediction, x: np.ndarray, r: float):
        p, n, nz = self.params, self.n, self._nz
        # Overshoot in the direction of travel: dir * (d - r) - s <= allow.
        # Never less than the excursion already there: beyond the allowance (model error)
        # the plan is "no further", not "back at any price" (which would bounce).
        allow = max(self.options.overshoot_allow * self._step_size, self._dir * (float(x[0]) - r))
        u0 = float(x[2])
        A_os = np.zeros((n, nz))
        A_os[:, :n] = self._dir * pred.d_G
        A_os[:, n] = -1.0
        rows, lo, hi = [A_os], [np.full(n, -INFINITY)], [allow - self._dir * (pred.d_c - r)]
        # End stops only when reachable within the horizon (keeps the QP small).
        reach = self._t_nodes[-1] * max(p.k_p, p.valve_rate(1e4))
        if u0 + reach > p.u_max or u0 - reach < p.u_min:
            A_u = np.zeros((n, nz))
            A_u[:, :n] = pred.u_G
            rows.append(A_u)
            lo.append(p.u_min - pred.u_c)
            hi.append(p.u_max - pred.u_c)
        return np.vstack(rows), np.concatenate(lo), np.concatenate(hi)

    def _shift(self, lam: np.ndarray | None) -> np.ndarray | None:
        if lam is None:
            return None
        n = self.n
        out = lam.copy()
        # Blocks of n: rate bounds [0, n), slack [n], then the general rows in blocks of n.
        out[: n - 1] = lam[1:n]
        for start in range(n + 1, lam.size, n):
            out[start:start + n - 1] = lam[start + 1:start + n]
        return out
