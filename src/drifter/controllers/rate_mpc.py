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
3. one QP in the rates and one slack, solved by DAQP called directly (no wrapper, for
   speed), warm-started with the previous multipliers shifted by one sample;
4. ``u_c = x3 + w_0 dt``. The plant's actuator stops exactly at ``u_c``; ``w_0`` within
   its bounds means the target is reached inside the sample. A fractional ``w_0`` (the
   device running for part of the sample) is how a 1 Hz controller places a switch
   between samples.

The QP
------
Decision ``z = [w_0 .. w_{N-1}, s]``::

    min  sum_j q (h_j / dt) (d_j - r)^2 + q_t (v_N^2 / v_s^2 + u_N^2 / u_s^2)
         + rho sum_j w_j^2 + rho_s (s + s^2)
    s.t. -k_p' <= w_j <= f'_j                               (rate bounds)
         dir * (d_j - r) <= delta + s,   s >= 0             (one-sided overshoot bound)
         u_min <= u_j <= u_max                              (end stops, when reachable)

``f'_j`` is the valve rate at the shallower end of interval ``j`` along the predicted
depth (``f`` grows with depth, so the bound holds over the whole interval; for ``j = 0``
also at most ``f`` at the measured depth); ``k_p'`` and ``f'`` are the rates the
:class:`OnlineEstimator` lets the plan rely on. ``dir`` is the direction of the current
depth change (``sign(r - d)`` when the setpoint changes) and ``delta`` the allowance
``overshoot_allow * |step|``, never less than the excursion already there: crossing ``r``
in the direction of travel is a soft constraint with an exact (L1) penalty, crossing back
is only the quadratic cost. That asymmetry lands the approach without bouncing back.

Online estimation (``adapt=True``): :class:`OnlineEstimator` learns ``k_uF / m`` and
``k / m`` (recursive least squares) and the device rates (from targets not reached);
devices not yet verified are planned at ``1 - rate_margin`` of their model rate, with a
full-rate probe on their first full-rate command.

Deviations and choices (see ``docs/rate_mpc.md``)
-------------------------------------------------
- The surface is not in the model: a step to ``r = 0`` is braked like any other (a soft
  arrival); the plant's stop at the surface is not used as a brake.
- A move ``|w_0| dt`` below ``min_move`` (default 0.005 unit) is not issued (the actuator
  holds): the simulated sensors are exact, and without it the controller keeps correcting
  1e-9 m errors with 1e-12 unit reversals that no valve could make. It leaves a steady
  error below 0.1 mm.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import daqp
import numpy as np

from drifter.controllers.base import Controller, register_controller
from drifter.params import DrifterParams

__all__ = [
    "MechanicsModel",
    "OnlineEstimator",
    "Prediction",
    "RateMPC",
    "actuator_forcing",
    "interval_coefficients",
    "predict",
]

_INF = 1e9


def _kernels(a: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """``exp(-a x)`` and its iterated integrals ``psi0, chi0, chi1`` at ``x``, in one pass.

    ``psi0(x) = int_0^x exp(-a s) ds``, ``chi0 = int_0^x psi0``, ``chi1 = int_0^x chi0``;
    closed forms ``(1 - E) / a``, ``(x - psi0) / a``, ``(x^2 / 2 - chi0) / a`` where
    ``a x >= 1e-3``, Taylor series below (error ``(a x)^4 / 120`` relative), where the closed
    forms cancel.
    """
    ax = a * x
    small = ax < 1e-3
    safe = np.where(small, 1.0, a)
    E = np.exp(-ax)
    psi0 = np.where(small, x * (1 - ax / 2 + ax * ax / 6 - ax**3 / 24), -np.expm1(-ax) / safe)
    chi0 = np.where(small, x * x * (0.5 - ax / 6 + ax * ax / 24 - ax**3 / 120),
                    (x - psi0) / safe)
    chi1 = np.where(small, x**3 * (1 / 6 - ax / 24 + ax * ax / 120 - ax**3 / 720),
                    (0.5 * x * x - chi0) / safe)
    return E, psi0, chi0, chi1


def interval_coefficients(alpha: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Exact discretisation of ``v' = -alpha v + g(t)`` over one sample of length ``h``.

    For ``v' = -alpha v + b`` with constant ``b``::

        v(h) = E v0 + psi0 b,    d(h) = d0 + psi0 v0 + chi0 b

    with ``E = exp(-alpha h)``, ``psi0 = (1 - E) / alpha``, ``chi0 = (h - psi0) / alpha``
    (Taylor series for small ``alpha h``, where these forms cancel; see :func:`_kernels`).

    Parameters
    ----------
    alpha : ndarray, shape (N,)
        Linearised drag rate per sample [1/s], ``>= 0``.
    h : float or ndarray, shape (N,)
        Interval lengths [s].

    Returns
    -------
    E, psi0, chi0 : ndarray, shape (N,)
    """
    a = np.asarray(alpha, dtype=float)
    E, psi0, chi0, _ = _kernels(a, np.broadcast_to(np.asarray(h, dtype=float), a.shape))
    return E, psi0, chi0


def actuator_forcing(alpha: np.ndarray, h: float, w: np.ndarray, up_rate: np.ndarray,
                     down_rate: float) -> tuple[np.ndarray, ...]:
    """Response to the plant's actuator move over one sample, and its slope in the rate.

    The plant realises a mean rate ``w`` over a sample of length ``h`` by running one
    device at its full rate ``R`` (``up_rate`` for the valve, ``down_rate`` for the pump)
    for ``tau = |w| h / R`` and then holding: ``u(t) = u_j + w h min(t, tau) / tau``.
    With ``v' = -alpha v + beta u + ...`` this returns, per sample, the forced parts of
    ``v(h)`` and ``d(h)`` divided by ``beta`` (``Fv``, ``Fd``) and their derivatives in
    ``w`` (``sv = h psi0(h - tau)``, ``sd = h chi0(h - tau)``). ``F`` is C1 in ``w``
    (also at ``w = 0``). In closed form, with ``g = exp(-alpha (h - tau))``::

        int_0^tau t exp(-alpha (h - t)) dt = g chi0(tau)
        int_0^tau t psi0(h - t) dt         = psi0(h - tau) tau^2 / 2 + g chi1(tau)

    (the second from ``psi0(a + b) = psi0(a) + exp(-alpha a) psi0(b)``).

    Parameters
    ----------
    alpha : ndarray, shape (N,)
        Linearised drag rate [1/s].
    h : float or ndarray, shape (N,)
        Interval lengths [s].
    w : ndarray, shape (N,)
        Mean rates [unit/s].
    up_rate : ndarray, shape (N,)
        Valve rate per sample [unit/s].
    down_rate : float
        Pump rate [unit/s].
    """
    n = np.shape(w)[0]
    h = np.broadcast_to(np.asarray(h, dtype=float), (n,))
    rate = np.where(w > 0, up_rate, down_rate)
    tau = np.clip(np.abs(w) * h / np.maximum(rate, 1e-12), 0.0, h)
    rest = h - tau
    # One pass over [rest, tau] for every kernel needed.
    E, psi0, chi0, chi1 = _kernels(np.concatenate([alpha, alpha]), np.concatenate([rest, tau]))
    g, psi_rest, chi_rest = E[:n], psi0[:n], chi0[:n]
    chi0_tau, chi1_tau = chi0[n:], chi1[n:]
    inv_tau = np.where(tau > 0, 1.0 / np.where(tau > 0, tau, 1.0), 0.0)
    ramp_v = g * chi0_tau * inv_tau
    ramp_d = (psi_rest * 0.5 * tau * tau + g * chi1_tau) * inv_tau
    sv = h * psi_rest
    sd = h * chi_rest
    return w * (h * ramp_v + sv), w * (h * ramp_d + sd), sv, sd


@dataclass
class Prediction:
    """Affine prediction over the horizon: ``y = c + G w`` for each output.

    Attributes
    ----------
    d_c, d_G : ndarray, shape (N,), (N, N)
        Depths at samples ``1 .. N`` [m].
    v_c, v_G : ndarray, shape (N,), (N, N)
        Velocities at samples ``1 .. N`` [m/s].
    u_c, u_G : ndarray, shape (N,), (N, N)
        Actuator outputs at samples ``1 .. N`` [unit].
    """

    d_c: np.ndarray
    d_G: np.ndarray
    v_c: np.ndarray
    v_G: np.ndarray
    u_c: np.ndarray
    u_G: np.ndarray


@dataclass(frozen=True)
class MechanicsModel:
    """What the prediction needs: ``dv/dt = beta u - kappa v|v|``, pump rate, valve scale.

    Attributes
    ----------
    beta : float
        ``k_uF / m`` [m/s^2/unit].
    kappa : float
        ``k / m`` [1/m].
    pump_rate : float
        Pump rate [unit/s].
    valve_scale : float
        Factor on the model's valve rate ``f(d)``.
    """

    beta: float
    kappa: float
    pump_rate: float
    valve_scale: float = 1.0

    @classmethod
    def from_params(cls, p: DrifterParams) -> MechanicsModel:
        return cls(p.k_uF / p.m, p.k / p.m, p.k_p, 1.0)


class OnlineEstimator:
    """Learns the drifter's mechanics and actuator rates from the measurements.

    - ``beta`` and ``kappa`` by recursive least squares on the velocity change over each
      sample: ``v_{k+1} - v_k = beta int u dt - kappa int v|v| dt``, with ``int u dt``
      from the measured actuator path (full device rate, then hold) and ``int v|v| dt``
      by the trapezoid rule; parameters normalised by the model's values, kept within
      ``[0.5, 2]`` of them, updated only when the sample carries information (the drifter
      moves), so the estimate does not drift at rest.
    - the pump and valve rates. The plant stops exactly at the target, so a target asking
      for the model's full-sample move that was *not* reached means the device ran the
      whole sample: the measured move is its true rate (kept within ``[0.5, 1]`` of the
      model's). Smaller targets are no rate evidence (an actuator that stops near, not
      at, its target would otherwise ratchet the rate down). A device is *verified* once
      a full-rate target has either fallen short (rate now known) or been reached (rate
      at least the model's).
      Until then the prediction plans with ``1 - margin`` of its model rate, so that a
      device up to ``margin`` slower than modelled still stops the drifter in time; the
      first full-rate command to an unverified device is issued at its full model rate
      (a probe that brakes harder than planned, never less).

    Parameters
    ----------
    params : DrifterParams
        The controller's model (the prior).
    margin : float
        Fraction of the model's device rate not relied upon before verification.
    forgetting : float
        RLS forgetting factor per informative sample.
    """

    def __init__(self, params: DrifterParams, margin: float = 0.2,
                 forgetting: float = 0.995) -> None:
        self.params = params
        self.nominal = MechanicsModel.from_params(params)
        self.margin = margin
        self.forgetting = forgetting
        self.theta = np.ones(2)
        # Weak prior: the regressors are ~1e-2 m/s per sample, so P ~ 1e4 lets a few
        # informative samples decide.
        self.P = np.eye(2) * 1e4
        self.scale = {"pump": 1.0, "valve": 1.0}  # known device rate / model rate
        self.verified = {"pump": False, "valve": False}

    def planning_scale(self, device: str) -> float:
        """Factor on the model rate that the prediction may rely on."""
        return self.scale[device] if self.verified[device] else 1.0 - self.margin

    def model(self) -> MechanicsModel:
        n = self.nominal
        return MechanicsModel(n.beta * self.theta[0], n.kappa * self.theta[1],
                              n.pump_rate * self.planning_scale("pump"),
                              self.planning_scale("valve"))

    def update(self, x_prev: np.ndarray, u_c: float, x: np.ndarray, h: float) -> None:
        """One sample: state ``x_prev``, target ``u_c`` held for ``h`` s, now ``x``."""
        d0, v0, u0 = (float(a) for a in x_prev)
        d1, v1, u1 = (float(a) for a in x)
        du, asked = u1 - u0, u_c - u0
        rate = self._learn_rate(du, asked, 0.5 * (d0 + d1), h)
        if d0 <= 0.0 or d1 <= 0.0:
            return  # at the surface the plant holds the drifter: not the free mechanics
        nom = self.nominal
        tau = min(h, abs(du) / rate) if rate > 0 else h
        int_u = u0 * h + du * (h - 0.5 * tau)
        int_vv = 0.5 * h * (v0 * abs(v0) + v1 * abs(v1))
        phi = np.array([nom.beta * int_u, -nom.kappa * int_vv])
        if np.dot(phi, phi) < 1e-10:
            return  # (nearly) at rest: no information
        lam = self.forgetting
        Pphi = self.P @ phi
        gain = Pphi / (lam + phi @ Pphi)
        self.theta = np.clip(self.theta + gain * ((v1 - v0) - phi @ self.theta), 0.5, 2.0)
        self.P = (self.P - np.outer(gain, Pphi)) / lam

    def _learn_rate(self, du: float, asked: float, depth: float, h: float) -> float:
        """Update the device rates from one move; return the rate it ran at [unit/s]."""
        if asked == 0.0:
            return 1.0
        device = "valve" if asked > 0 else "pump"
        model_rate = self.params.valve_rate(depth) if asked > 0 else self.nominal.pump_rate
        if model_rate <= 0.0:
            return 1.0
        full = model_rate * h
        if abs(asked) < (1.0 - 1e-3) * full:
            # Only a target asking for the model's full-sample move tests the rate. A
            # smaller target missed by a little is an actuator that stops near, not at,
            # its target (a chattering sgn actuator, flow-sensor noise); taken as a
            # full-sample run it ratcheted the learned rate towards zero (valve scale
            # 0.0006 on a fixed-step sgn plant: the drifter could not dive again).
            return model_rate * self.scale[device]
        # Short by more than 2 % of a full-sample move: an actuator that creeps up to its
        # target (a smooth model, sensor noise) is not taken for a slow device.
        short = abs(asked) - abs(du) > 0.02 * model_rate * h
        if short and du * asked > 0:
            # Bounded like the RLS parameters: one noisy sample cannot kill a device.
            self.scale[device] = min(1.0, max(0.5, abs(du) / full))
        self.verified[device] = True  # fell short (rate now known) or reached: >= model
        return model_rate * self.scale[device]


@functools.lru_cache(maxsize=16)
def _triangles(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strictly lower, lower (with diagonal) triangular ones, and the diagonal indices."""
    return np.tri(n, n, -1), np.tri(n, n, 0), np.diag_indices(n)


def predict(x: np.ndarray, v_lin: np.ndarray, w_lin: np.ndarray, up_rate: np.ndarray,
            model: MechanicsModel, h: float) -> Prediction:
    """Condensed prediction of the drag-linearised model, vectorised (no Python loop).

    Over sample ``j`` the drag ``k v|v|`` is linearised at ``v_lin[j]``:
    ``k v|v| ~ k (2 |vl| v - vl |vl|)``, so ``v' = -alpha_j v + beta u + c_j`` with
    ``alpha_j = 2 k |vl| / m``, ``c_j = k vl |vl| / m``, ``beta = k_uF / m``. The actuator
    moves as the plant's does (full device rate, then hold; :func:`actuator_forcing`),
    linearised in the rate at ``w_lin``; ``u_{j+1} = u_j + w_j h`` exactly. Each sample
    is discretised exactly (:func:`interval_coefficients`); products of the ``E_j`` are
    exponentials of cumulative sums, so the condensed matrices need no recursion.

    Parameters
    ----------
    x : ndarray, shape (3,)
        Measured state [m, m/s, unit].
    v_lin : ndarray, shape (N,)
        Linearisation velocities per sample [m/s].
    w_lin : ndarray, shape (N,)
        Linearisation rates per sample [unit/s].
    up_rate : ndarray, shape (N,)
        Valve rate per sample [unit/s].
    model : MechanicsModel
        ``beta = k_uF / m``, ``kappa = k / m`` and the pump rate used by the prediction.
    h : float or ndarray, shape (N,)
        Interval lengths [s] (the first is the controller's sample time).
    """
    n = v_lin.size
    h = np.broadcast_to(np.asarray(h, dtype=float), (n,))
    beta = model.beta
    alpha = 2.0 * model.kappa * np.abs(v_lin)
    c = model.kappa * v_lin * np.abs(v_lin)
    E, psi0, chi0 = interval_coefficients(alpha, h)
    Fv, Fd, sv, sd = actuator_forcing(alpha, h, w_lin, up_rate, model.pump_rate)
    d0, v0, u0 = float(x[0]), float(x[1]), float(x[2])
    strict, lower, diag = _triangles(n)  # [i < j], [i <= j]
    # Actuator: u_j = u0 + sum_{i<j} h_i w_i (interval starts), u at the nodes likewise.
    u_G_start = strict * h[None, :]
    # Velocity input over sample l: psi0_l (beta u_l + c_l) + beta Fv_l(w_l), linearised.
    M = beta * psi0[:, None] * u_G_start
    M[diag] = beta * sv
    a = psi0 * (beta * u0 + c) + beta * (Fv - sv * w_lin)
    # Transition from the end of sample l to sample j (>= l + 1): exp(-(C_j - C_{l+1})).
    C = np.concatenate([[0.0], np.cumsum(alpha * h)])
    expo = C[1:, None] - C[None, 1:]  # row j-1 (sample j), column l: C_j - C_{l+1}
    P = np.exp(-np.maximum(expo, 0.0)) * lower
    v_c = np.exp(-C[1:]) * v0 + P @ a
    v_G = P @ M
    # Depth increments over sample j use v_j (start of sample): v_0 measured, then v_1..
    vs_c = np.concatenate([[v0], v_c[:-1]])
    vs_G = np.vstack([np.zeros((1, n)), v_G[:-1]])
    inc_c = psi0 * vs_c + chi0 * (beta * u0 + c) + beta * (Fd - sd * w_lin)
    inc_G = psi0[:, None] * vs_G + beta * chi0[:, None] * u_G_start
    inc_G[diag] += beta * sd
    d_c = d0 + np.cumsum(inc_c)
    d_G = np.cumsum(inc_G, axis=0)
    u_c = np.full(n, u0)
    u_G = lower * h[None, :]
    return Prediction(d_c, d_G, v_c, v_G, u_c, u_G)


@register_controller("rate-mpc")
class RateMPC(Controller):
    """Rate-decision MPC, one DAQP QP per step (real-time iteration).

    Parameters
    ----------
    params : DrifterParams
        The controller's model.
    dt : float
        Sample time [s]; also the first prediction intervals.
    horizon : int, optional
        Fine part of the horizon [samples of ``dt``]; default 25 s worth.
    coarse : int
        Coarse intervals appended to the horizon (default 15)...
    coarse_dt : float
        ... of this length [s] (default 5 s): the braking of an ascent by the slow valve
        takes over a minute, so the plan must see that far; rates are constant over each
        coarse interval. The first intervals (what is applied) stay at ``dt``.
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
    min_move : float
        Smallest actuator move issued [unit].
    v_scale, u_scale : float
        Scales of the terminal velocity [m/s] and actuator [unit] in the terminal cost.
    cold_iterations : int
        Linearisation passes on the first step after a reset (no previous prediction).
    adapt : bool
        Learn mechanics and device rates online (:class:`OnlineEstimator`).
    rate_margin : float
        Fraction of an unverified device's model rate the plan does not rely on.
    """

    name = "rate-mpc"

    def __init__(
        self,
        params: DrifterParams,
        dt: float = 1.0,
        horizon: int | None = None,
        coarse: int = 15,
        coarse_dt: float = 5.0,
        q: float = 1.0,
        q_terminal: float = 0.1,
        rho: float = 1e-4,
        overshoot_allow: float = 0.0045,
        rho_slack: float = 1e3,
        min_move: float = 0.005,
        v_scale: float = 0.05,
        u_scale: float = 20.0,
        cold_iterations: int = 3,
        adapt: bool = True,
        rate_margin: float = 0.2,
    ) -> None:
        if horizon is None:
            horizon = max(2, int(round(25.0 / dt))) if dt > 0 else 2
        if int(horizon) < 2:
            raise ValueError(f"horizon must be >= 2 samples, got {horizon!r}")
        for key, value in (("q", q), ("q_terminal", q_terminal), ("rho", rho),
                           ("overshoot_allow", overshoot_allow), ("rho_slack", rho_slack),
                           ("min_move", min_move), ("v_scale", v_scale), ("u_scale", u_scale)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"option {key!r} must be finite and >= 0, got {value!r}")
        if not (q > 0 and rho > 0 and v_scale > 0 and u_scale > 0):
            raise ValueError("options q, rho, v_scale and u_scale must be > 0")
        if int(coarse) < 0 or not (math.isfinite(coarse_dt) and coarse_dt > 0):
            raise ValueError(f"coarse must be >= 0 and coarse_dt > 0, got {coarse!r}, {coarse_dt!r}")
        self.n = int(horizon) + int(coarse)
        self._h_grid = np.array([float(dt)] * int(horizon) + [float(coarse_dt)] * int(coarse))
        self._t_nodes = np.cumsum(self._h_grid)  # node times from now [s]
        self._weights = self._h_grid / float(dt)  # depth-error weight ~ time represented
        self.q, self.q_terminal, self.rho = float(q), float(q_terminal), float(rho)
        self.overshoot_allow, self.rho_slack = float(overshoot_allow), float(rho_slack)
        self.min_move = float(min_move)
        self.v_scale, self.u_scale = float(v_scale), float(u_scale)
        self.cold_iterations = max(1, int(cold_iterations))
        self.adapt = bool(adapt)
        if not 0.0 <= rate_margin < 1.0:
            raise ValueError(f"rate_margin must be in [0, 1), got {rate_margin!r}")
        self.rate_margin = float(rate_margin) if self.adapt else 0.0
        super().__init__(params, dt)
        n = self.n
        # Constant QP pieces.
        self._reg = 2.0 * self.rho * np.eye(n)
        # Decision z = [w (n), s]: rates and the overshoot slack.
        self._nz = n + 1
        self.last_info: dict[str, float] = {}

    def reset(self) -> None:
        self._w = np.zeros(self.n)
        self._d_pred: np.ndarray | None = None
        self._v_pred: np.ndarray | None = None
        self._dual: np.ndarray | None = None
        self._r: float | None = None
        self._dir = 1.0
        self._step_size = 1.0
        self._estimator = OnlineEstimator(self.params, margin=self.rate_margin)
        self._model = self._estimator.model()
        self._last: tuple[float, np.ndarray, float] | None = None  # (t, x, u_c)

    # -- one step ----------------------------------------------------------------------

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        if self.adapt and self._last is not None and abs(t - self._last[0] - self.dt) < 1e-9:
            self._estimator.update(self._last[1], self._last[2], x, self.dt)
            self._model = self._estimator.model()
        if self._r is None or r != self._r:
            self._on_new_setpoint(x, r)
        w = self.plan(x, r)
        move = self._probe(w[0], float(x[0])) * self.dt
        u_c = float(x[2]) if abs(move) < self.min_move else float(x[2] + move)
        self._last = (t, x.copy(), u_c)
        return u_c

    def _probe(self, w0: float, depth: float) -> float:
        """A full-rate move of a device not yet verified is issued at its model rate."""
        est = self._estimator
        if not self.adapt or w0 == 0.0:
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

    def plan(self, x: np.ndarray, r: float) -> np.ndarray:
        """Solve the QP from the measured state; return the planned rates (N,) [unit/s].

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
            passes = self.cold_iterations
            shift = 0.0
        else:
            shift = self.dt
        for i in range(passes):
            w, pred = self._iterate(x, r, shift if i == 0 else 0.0)
            self._d_pred = pred.d_c + pred.d_G @ w
            self._v_pred = pred.v_c + pred.v_G @ w
            self._w = w
        return self._w

    def _iterate(self, x: np.ndarray, r: float, shift: float) -> tuple[np.ndarray, Prediction]:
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
        upper = np.concatenate([hi, [_INF], b_hi])
        z, flag = self._solve(H, f, A, lower, upper)
        if z is None:
            # Should not happen (the slacks keep the QP feasible); hold the actuator.
            z = np.zeros(self._nz)
        self.last_info = {"flag": float(flag), "slack": float(z[n])}
        return np.clip(z[:n], lo, hi), pred

    # -- QP data -------------------------------------------------------------------------

    def _valve_bounds(self, d_path: np.ndarray) -> np.ndarray:
        """Valve rate bound per sample [unit/s]: ``f`` at the shallower end of the sample."""
        p = self.params
        shallow = np.maximum(np.minimum(d_path[:-1], d_path[1:]), 0.0)
        scale = self._model.valve_scale * p.k_pq
        return scale * np.sqrt(np.maximum(0.0, p.k_dp * shallow + p.dp0))

    def _cost(self, pred: Prediction, r: float) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        G, e = pred.d_G, pred.d_c - r
        gv, cv = pred.v_G[-1], pred.v_c[-1]
        gu, cu = pred.u_G[-1], pred.u_c[-1]
        qv = self.q_terminal / self.v_scale**2
        qu = self.q_terminal / self.u_scale**2
        Gq = G * (self.q * self._weights)[:, None]
        H = np.zeros((self._nz, self._nz))
        H[:n, :n] = 2.0 * (G.T @ Gq + qv * np.outer(gv, gv) + qu * np.outer(gu, gu))
        H[:n, :n] += self._reg
        H[n, n] = 2.0 * self.rho_slack
        f = np.zeros(self._nz)
        f[:n] = 2.0 * (Gq.T @ e + qv * cv * gv + qu * cu * gu)
        f[n] = self.rho_slack
        return H, f

    def _constraints(self, pred: Prediction, x: np.ndarray, r: float):
        p, n, nz = self.params, self.n, self._nz
        # Overshoot in the direction of travel: dir * (d - r) - s <= allow.
        # Never less than the excursion already there: beyond the allowance (model error)
        # the plan is "no further", not "back at any price" (which would bounce).
        allow = max(self.overshoot_allow * self._step_size, self._dir * (float(x[0]) - r))
        u0 = float(x[2])
        A_os = np.zeros((n, nz))
        A_os[:, :n] = self._dir * pred.d_G
        A_os[:, n] = -1.0
        rows, lo, hi = [A_os], [np.full(n, -_INF)], [allow - self._dir * (pred.d_c - r)]
        # End stops only when reachable within the horizon (keeps the QP small).
        reach = self._t_nodes[-1] * max(p.k_p, p.valve_rate(1e4))
        if u0 + reach > p.u_max or u0 - reach < p.u_min:
            A_u = np.zeros((n, nz))
            A_u[:, :n] = pred.u_G
            rows.append(A_u)
            lo.append(p.u_min - pred.u_c)
            hi.append(p.u_max - pred.u_c)
        return np.vstack(rows), np.concatenate(lo), np.concatenate(hi)

    def _solve(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, lower: np.ndarray,
               upper: np.ndarray) -> tuple[np.ndarray | None, int]:
        # DAQP called directly (not via qp.solve_qp) for speed; the first n + 1 bounds are
        # simple bounds. Warm start: the previous multipliers shifted by one sample.
        kwargs = {}
        if self._dual is not None and self._dual.size == lower.size:
            kwargs["dual_start"] = self._dual
        z, _, flag, info = daqp.solve(H, f, A, upper, lower, **kwargs)
        if flag not in (1, 2):
            self._dual = None
            return None, flag
        self._dual = self._shift(np.asarray(info["lam"]))
        return np.asarray(z), flag

    def _shift(self, lam: np.ndarray) -> np.ndarray:
        n = self.n
        out = lam.copy()
        # Blocks of n: rate bounds [0, n), slack [n], then the general rows in blocks of n.
        out[: n - 1] = lam[1:n]
        for start in range(n + 1, lam.size, n):
            out[start:start + n - 1] = lam[start + 1:start + n]
        return out
