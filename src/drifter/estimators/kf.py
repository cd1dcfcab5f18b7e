"""``"kf"``: a linear Kalman filter on depth, velocity, actuator and the neutral offset.

State ``[d, v, u, b]``: depth [m], velocity [m/s], the actuator setting as the flow
sensor reads it [unit], the neutral offset [unit]. The model is linear and time
invariant: ``d' = v``, ``v' = g (u - b) - c v`` with ``g = k_uF / m`` and the drag
replaced by a linear damping ``c`` [1/s] (option ``damping``, default that of the
quadratic drag at 5 cm/s: ``2 k (0.05) / m``), ``b' = 0``; over a sample the actuator
moves at the mean rate that takes it where its law (full device rate toward ``u_c``,
:func:`drifter.physics.actuator_move`) puts it, and once the target is met the actuator
is at it, whatever it was before (the transition's actuator row is then zero).
Discretised exactly (zero-order hold of the rate) once per sample time; white
acceleration, actuator and offset noise.

It is the simple, fast filter; quadratic drag and a neutral point that moves with depth
are the EKF's (:mod:`drifter.estimators.ekf`).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from drifter.estimators.base import GaussianEstimator, GaussianOptions
from drifter.physics import actuator_move

__all__ = ["KF", "KFOptions", "process_noise"]


@dataclasses.dataclass(frozen=True)
class KFOptions(GaussianOptions):
    """Options of :class:`KF`: those of :class:`~drifter.estimators.base.GaussianOptions` and

    Attributes
    ----------
    damping : float or None
        Linear damping ``c`` [1/s] standing in for the drag; ``None``: ``2 k (0.05 m/s) / m``.
    """

    damping: float | None = None


def process_noise(dt: float, accel: float, actuator: float, offset: float, n: int = 4) -> np.ndarray:
    """Covariance [n x n] of white acceleration (on d, v), actuator and offset noise over ``dt`` [s]."""
    Q = np.zeros((n, n))
    qa = accel * accel
    # Products, not powers: the C pilot's are the same to the bit, without a pow a sample.
    Q[0, 0], Q[0, 1], Q[1, 1] = qa * (dt * dt * dt) / 3.0, qa * (dt * dt) / 2.0, qa * dt
    Q[1, 0] = Q[0, 1]
    Q[2, 2], Q[3, 3] = actuator * actuator * dt, offset * offset * dt
    return Q


@functools.lru_cache(maxsize=32)
def _transition(g: float, c: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of ``[d, v, u, b]`` with the actuator rate as input: ``(F, G)``."""
    import scipy.linalg  # only when a KF is first used

    M = np.zeros((5, 5))
    M[0, 1] = 1.0
    M[1, 1], M[1, 2], M[1, 3] = -c, g, -g
    M[2, 4] = 1.0
    E = scipy.linalg.expm(M * dt)
    return E[:4, :4], E[:4, 4]


class KF(GaussianEstimator):
    """Linear Kalman filter (see the module docstring); options :class:`KFOptions`."""

    name = "kf"
    Options = KFOptions

    def _setup(self) -> None:
        super()._setup()
        p, o = self.params, self.options
        self.damping = o.damping if o.damping is not None else 2.0 * p.k * 0.05 / p.m
        self._g = p.k_uF / p.m

    def settings(self) -> dict:
        return {**super().settings(), "damping": self.damping}

    def _predict(self, dt: float, u_c: float) -> None:
        p, o, x = self.params, self.options, self.x
        u_next, run = actuator_move(float(x[2]), u_c, dt, p.valve_rate(max(float(x[0]), 0.0)), p.k_p)
        F, G = _transition(self._g, self.damping, dt)
        if run < dt:
            # The target is met within the sample: the actuator ends at it, whatever it was.
            F = F.copy()
            F[2, :] = 0.0
        accel = self._accel_noise(float(x[1]), float(x[2] - x[3]))
        mean = F @ x + G * ((u_next - x[2]) / dt)
        mean[2] = u_next
        self.x = mean
        Q = process_noise(dt, accel, o.actuator_drift, o.offset_drift)
        Q[2, 2] += (o.move_error * (u_next - float(x[2]))) ** 2
        Q[3, 3] = self._offset_noise(float(x[1]), dt)
        self.P = F @ self.P @ F.T + Q
