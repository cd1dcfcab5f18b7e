"""PID depth control (Sec. III-C, IV-C): the paper's Ziegler-Nichols gains.

``u_c = Kp e + Ki * integral(e) + Kd * de/dt`` with ``e = r - d`` [m]: a drifter above
its setpoint (``e > 0``) is given a positive, sinking actuator target. The integral is a
forward-Euler sum over samples; the derivative a backward difference, zero on the first
sample (no derivative kick from an unknown past).
"""

from __future__ import annotations

import numpy as np

from drifter.controllers.base import Controller, register_controller
from drifter.params import DrifterParams

__all__ = ["PID"]


@register_controller("pid")
class PID(Controller):
    """Discrete PID on depth error.

    Parameters
    ----------
    params : DrifterParams
        Gives the actuator limits [unit] for output clamping and anti-windup.
    kp, ki, kd : float
        Gains: ``kp`` [unit/m], ``ki`` [unit/(m s)], ``kd`` [unit s/m]. Paper: 2.3, 0.01, 10.
    dt : float
        Sample time [s]. Paper: 1.
    derivative_on_measurement : bool
        Differentiate ``-d`` instead of ``e``: no kick when ``r`` steps. Off by default.
    anti_windup : bool
        Conditional integration: the integral is frozen while the output is clamped at
        an actuator limit and the error would drive it further. Off by default.
    """

    name = "pid"

    def __init__(
        self,
        params: DrifterParams,
        kp: float = 2.3,
        ki: float = 0.01,
        kd: float = 10.0,
        dt: float = 1.0,
        derivative_on_measurement: bool = False,
        anti_windup: bool = False,
    ) -> None:
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.derivative_on_measurement = derivative_on_measurement
        self.anti_windup = anti_windup
        super().__init__(params, dt)

    def reset(self) -> None:
        self._integral = 0.0
        self._previous: float | None = None  # previous differentiated signal

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        e = r - x[0]
        signal = -x[0] if self.derivative_on_measurement else e
        derivative = 0.0 if self._previous is None else (signal - self._previous) / self.dt
        self._previous = signal
        integral = self._integral + e * self.dt
        u = self.kp * e + self.ki * integral + self.kd * derivative
        saturated_up = u > self.params.u_max and e > 0
        saturated_down = u < self.params.u_min and e < 0
        if not (self.anti_windup and (saturated_up or saturated_down)):
            self._integral = integral
        return u
