"""``"ekf"``: an extended Kalman filter on the drifter's nonlinear model.

State ``[d, v, u, b]`` (as the KF's), with ``estimate_air`` also ``a``, the trapped air
at the surface [mL], and with ``estimate_mechanics`` the buoyancy gain and the drag as
factors on the params' ``k_uF`` and ``k`` (a drifter off its datasheet). The mean
moves by the model the plant obeys (the laws of
:mod:`drifter.physics`): quadratic drag, the actuator's law over the sample (full device
rate toward the target, then still: :func:`drifter.physics.actuator_move`), the depth
force of trapped air and a compressible hull (``params``, or the estimated air), the
surface as a floor; integrated by RK4 (sub-steps of at most 0.5 s). The transition
Jacobian is the finite-difference derivative of that same step, so the covariance moves
with the model the mean obeys. Noise and gating as every Gaussian estimator
(:class:`~drifter.estimators.base.GaussianOptions`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drifter.estimators.base import GaussianEstimator, GaussianOptions
from drifter.estimators.kf import process_noise
from drifter.physics import actuator_move, air_force, drag, hull_force

__all__ = ["EKF", "EKFOptions"]

# Finite-difference steps of the Jacobian, per state: m, m/s, unit, unit, mL, -, -.
_STEPS = (1e-4, 1e-5, 1e-3, 1e-3, 1e-2, 1e-4, 1e-4)
_MAX_SUBSTEP = 0.5  # [s]


@dataclasses.dataclass(frozen=True)
class EKFOptions(GaussianOptions):
    """Options of :class:`EKF`: those of :class:`~drifter.estimators.base.GaussianOptions` and

    Attributes
    ----------
    estimate_air : bool
        Carry the trapped air volume as a state (prior: ``params.air_volume``).
    air_std : float
        Prior std of the air volume [mL].
    air_drift : float
        Random walk of the air volume [mL/sqrt(s)] (a slow leak).
    estimate_mechanics : bool
        Carry the buoyancy gain and the drag, as factors on ``params.k_uF`` and
        ``params.k``, as states (prior 1): for a drifter off its datasheet.
    mechanics_std : float
        Prior std of those factors.
    mechanics_drift : float
        Their random walk [1/sqrt(s)].
    """

    estimate_air: bool = False
    air_std: float = 10.0
    air_drift: float = 1e-3
    estimate_mechanics: bool = False
    mechanics_std: float = 0.2
    mechanics_drift: float = 1e-4

    def validate(self) -> None:
        super().validate()
        self.check_positive("air_std", "mechanics_std")
        self.check_positive("air_drift", "mechanics_drift", allow_zero=True)


# Indices of the full model state: depth, velocity, actuator, offset, air, gain, drag.
D, V, U, B, AIR, GAIN, DRAG = range(7)


class EKF(GaussianEstimator):
    """Extended Kalman filter (see the module docstring); options :class:`EKFOptions`."""

    name = "ekf"
    Options = EKFOptions

    def _setup(self) -> None:
        super()._setup()
        o, p = self.options, self.params
        # The filter's states: a subset of the full model state, in this order.
        self._states = [D, V, U, B] + [AIR] * o.estimate_air + [GAIN, DRAG] * o.estimate_mechanics
        self.n = len(self._states)
        self._defaults = [0.0, 0.0, 0.0, 0.0, p.air_volume, 1.0, 1.0]
        self._consts = (p.m, p.k, p.k_uF, p.k_p, p.k_dp, p.hull_volume, p.hull_compressibility)
        self._mins = (p.valve_min_on, p.pump_min_on)

    def _reset(self) -> None:
        super()._reset()
        self._held = math.nan  # the target of the last interval

    def _prior(self) -> tuple[np.ndarray, np.ndarray]:
        mean, var = super()._prior()
        o = self.options
        extra = {AIR: (self.params.air_volume, o.air_std**2), GAIN: (1.0, o.mechanics_std**2),
                 DRAG: (1.0, o.mechanics_std**2)}
        for state in self._states[4:]:
            mean = np.append(mean, extra[state][0])
            var = np.append(var, extra[state][1])
        return mean, var

    def _full(self, x: np.ndarray) -> list[float]:
        """The full model state from the filter's."""
        full = list(self._defaults)
        for i, state in enumerate(self._states):
            full[state] = float(x[i])
        return full

    def _neutral(self, depth: float) -> float:
        m, k, k_uF, k_p, k_dp, hull, gamma = self._consts
        full = self._full(self.x)
        force = air_force(depth, k_dp, max(full[AIR], 0.0)) + hull_force(depth, k_dp, hull, gamma)
        return full[B] - force / (k_uF * full[GAIN])

    def _predict(self, dt: float, u_c: float) -> None:
        o = self.options
        full = self._full(self.x)
        nxt = self._step(full, u_c, dt)
        F = np.eye(self.n)
        for j, state in enumerate(self._states):
            h = _STEPS[state]
            bumped = list(full)
            bumped[state] += h
            moved = self._step(bumped, u_c, dt)
            for i in range(3):
                F[i, j] = (moved[i] - nxt[i]) / h
        mean = np.array([nxt[state] for state in self._states])
        for i, state in enumerate(self._states[4:], start=4):
            mean[i] = max(mean[i], 0.0) if state == AIR else min(max(mean[i], 0.5), 2.0)
        self._held = u_c
        Q = process_noise(dt, self._accel_noise(full[V], full[U] - full[B]), o.actuator_drift,
                          o.offset_drift, self.n)
        Q[2, 2] += (o.move_error * (nxt[U] - full[U])) ** 2
        Q[3, 3] = self._offset_noise(full[V], dt)
        for i, state in enumerate(self._states[4:], start=4):
            Q[i, i] = (o.air_drift if state == AIR else o.mechanics_drift) ** 2 * dt
        if mean[0] <= 0.0:
            # At the surface the model's floor hides whether the drifter is about to leave:
            # keep the velocity uncertain, so that leaving is taken for motion, not for a
            # wrong neutral offset.
            Q[1, 1] += o.velocity_std**2 * dt
        self.x = mean
        self.P = F @ self.P @ F.T + Q

    def _step(self, x: list[float], u_c: float, dt: float) -> list[float]:
        """The model over ``dt``: the full state after it (offset, air, factors unchanged)."""
        d, v, u, b, a, gain, drag_factor = x
        m, k, k_uF, k_p, k_dp, hull, gamma = self._consts
        k_uF, k = k_uF * gain, k * drag_factor
        up = self.params.valve_rate(max(d, 0.0))
        # A new target starts a device (it runs its minimum on-time); an old one not yet
        # reached is the same run going on.
        new = u_c != self._held
        u_end, run = actuator_move(u, u_c, dt, up, k_p, self._mins[0] * new, self._mins[1] * new)
        rate = (u_end - u) / run if run > 0.0 else 0.0
        n = max(1, math.ceil(dt / _MAX_SUBSTEP - 1e-9))
        h = dt / n
        air = max(a, 0.0)

        def accel(t: float, d: float, v: float) -> float:
            ut = u + rate * min(t, run)
            force = k_uF * (ut - b) + air_force(d, k_dp, air) + hull_force(d, k_dp, hull, gamma)
            return (force - drag(v, k)) / m

        t = 0.0
        for _ in range(n):
            a1 = accel(t, d, v)
            d2, v2 = d + 0.5 * h * v, v + 0.5 * h * a1
            a2 = accel(t + 0.5 * h, d2, v2)
            d3, v3 = d + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = accel(t + 0.5 * h, d3, v3)
            d4, v4 = d + h * v3, v + h * a3
            a4 = accel(t + h, d4, v4)
            d += h * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
            v += h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0
            if d < 0.0:  # the surface: a rising drifter stops there
                d, v = 0.0, 0.0
            t += h
        return [d, v, u_end, b, a, gain, drag_factor]
