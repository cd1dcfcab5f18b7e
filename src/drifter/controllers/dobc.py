"""Disturbance-observer-based control (Sec. III-C, eq. 24), ``"dobc"``.

The paper gives the structure ``x' = f(x) + g1(x) u_c + g2(x) delta`` and no gains.
Design used here (gains in docs/controllers.md, with the command that checks them):

Nominal model (one direction)
    The actuator is a target follower that reaches ``u_c`` within the sample (the
    valve branch of eq. 15 with the rate bound of the direction in use, as in MCCMPC),
    and the mechanics are the drag-free double integrator ``d'' = b u``,
    ``b = k_uF / m``. Everything else, the quadratic drag, the within-sample ramp of
    the valve or the pump (different for the two directions), parameter error, is the
    lumped disturbance ``delta`` [m/s^2] in the acceleration channel:
    ``v' = b u + delta``.
Disturbance observer
    ``delta_hat(k) = delta_hat(k-1) + alpha (a_meas(k) - b u_bar(k-1) - delta_hat(k-1))``,
    ``a_meas = (v(k) - v(k-1)) / dt``, ``u_bar`` the mean measured actuator output over
    the last sample (flow sensor), ``alpha = 1 - exp(-omega_o dt)``: a first-order
    low-pass of bandwidth ``omega_o`` on the acceleration residual.
Baseline feedback on the nominal model
    ``u_n = (omega_c^2 (r - d) - 2 zeta omega_c v) / b``: PD placing both nominal poles
    at ``-omega_c`` (``zeta = 1``); the compensated command is ``u_n - delta_hat / b``.
Saturation and anti-windup
    The command is saturated to what the actuator can reach in one sample
    (``x3 - k_p dt <= u_c <= x3 + f(d) dt``) and to the end stops. The observer is fed
    the measured actuator output, never the unsaturated command, so saturation is not
    mistaken for a disturbance and nothing winds up (there is no integrator other than
    the observer, whose input is measured). A move smaller than ``min_move`` (0.01 unit)
    holds the actuator, as in MCCMPC.
Bandwidths
    ``omega_o = 0.5 rad/s`` (``omega_o dt = 0.5`` at 1 Hz); ``omega_c = omega_o / 10 =
    0.05 rad/s``, a decade of separation. An earlier choice, ``omega_o / 5 = 0.1 rad/s``,
    was good on dives but surfaced on ascents from 10 m (to 2 m; 36.7 % overshoot to 5 m):
    the PD asks for a rise faster than the slow valve (1.1-2.7 unit/s) can brake, and
    the braking the loop needs is outside its nominal model. ``drifter tune dobc``
    prints dives and ascents over ``omega_c``; 0.05 rad/s is the decade rule and the
    fastest of the printed bandwidths whose ascents stay below 2 % overshoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drifter.controllers.base import Controller, ControllerOptions, register_controller
from drifter.controllers.incremental import MIN_MOVE

__all__ = ["DOBC", "DOBCOptions"]


@dataclass(frozen=True)
class DOBCOptions(ControllerOptions):
    """Options of :class:`DOBC` (bandwidths: see the module docstring and ``drifter tune dobc``).

    Attributes
    ----------
    omega_o : float
        Observer bandwidth [rad/s]; ``omega_o dt`` should stay well below 1 (1 Hz sample).
    omega_c : float
        Closed-loop bandwidth of the baseline feedback [rad/s], below ``omega_o``.
    zeta : float
        Damping ratio of the baseline feedback.
    min_move : float
        Smallest actuator move issued [unit]; smaller ones hold the actuator (as MCCMPC).
    dt : float
        Sample time [s].
    """

    omega_o: float = 0.5
    omega_c: float = 0.05
    zeta: float = 1.0
    min_move: float = MIN_MOVE

    def validate(self) -> None:
        self.check_positive("omega_o", "omega_c", "zeta")
        self.check_positive("min_move", allow_zero=True)


@register_controller("dobc")
class DOBC(Controller):
    """Lumped-disturbance observer + PD on the nominal double integrator (options: :class:`DOBCOptions`)."""

    name = "dobc"
    Options = DOBCOptions

    def _setup(self) -> None:
        self.alpha = -math.expm1(-self.options.omega_o * self.dt)
        self.b = self.params.k_uF / self.params.m

    def _reset(self) -> None:
        self._x_prev: np.ndarray | None = None
        self.delta_hat = 0.0

    def _drop_warm_start(self) -> None:
        self._x_prev = None  # the observer's finite difference spans no pause

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        o, p, dt = self.options, self.params, self.dt
        d, v, x3 = x
        if self._x_prev is not None:
            a_meas = (v - self._x_prev[1]) / dt
            u_bar = 0.5 * (x3 + self._x_prev[2])
            self.delta_hat += self.alpha * (a_meas - self.b * u_bar - self.delta_hat)
        self._x_prev = x.copy()
        w = o.omega_c
        u_n = (w * w * (r - d) - 2.0 * o.zeta * w * v) / self.b
        u_des = u_n - self.delta_hat / self.b
        lo = max(p.u_min, x3 - p.k_p * dt)
        hi = min(p.u_max, x3 + p.valve_rate(max(0.0, d - abs(v) * dt)) * dt)
        u_c = min(max(u_des, lo), hi)
        return x3 if abs(u_c - x3) < o.min_move else u_c
