"""PID depth control (Sec. III-C, IV-C): the paper's Ziegler-Nichols gains.

``u_c = Kp e + Ki * integral(e) + Kd * de/dt`` with ``e = r - d`` [m]: a drifter above
its setpoint (``e > 0``) is given a positive, sinking actuator target. The integral is a
forward-Euler sum over samples; the derivative a backward difference, zero on the first
sample (no derivative kick from an unknown past).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drifter.controllers.base import Controller, ControllerOptions, register_controller

__all__ = ["PID", "PIDOptions"]


@dataclass(frozen=True)
class PIDOptions(ControllerOptions):
    """Options of :class:`PID`.

    Attributes
    ----------
    kp, ki, kd : float
        Gains: ``kp`` [unit/m], ``ki`` [unit/(m s)], ``kd`` [unit s/m]. Paper: 2.3, 0.01, 10.
    derivative_on_measurement : bool
        Differentiate ``-d`` instead of ``e``: no kick when ``r`` steps. Off by default.
    anti_windup : bool
        Conditional integration: the integral is frozen while the output is clamped at
        an actuator limit and the error would drive it further. Off by default.
    dt : float
        Sample time [s]. Paper: 1.
    """

    kp: float = 2.3
    ki: float = 0.01
    kd: float = 10.0
    derivative_on_measurement: bool = False
    anti_windup: bool = False

    def validate(self) -> None:
        self.check_positive("kp", "ki", "kd", allow_zero=True)


@register_controller("pid")
class PID(Controller):
    """Discrete PID on depth error (options: :class:`PIDOptions`)."""

    name = "pid"
    Options = PIDOptions

    def _reset(self) -> None:
        self._integral = 0.0
        self._previous: float | None = None  # previous differentiated signal

    def _drop_warm_start(self) -> None:
        self._previous = None  # no derivative kick across a pause

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        o, p = self.options, self.params
        e = r - x[0]
        signal = -x[0] if o.derivative_on_measurement else e
        derivative = 0.0 if self._previous is None else (signal - self._previous) / o.dt
        self._previous = signal
        integral = self._integral + e * o.dt
        u = o.kp * e + o.ki * integral + o.kd * derivative
        saturated_up = u > p.u_max and e > 0
        saturated_down = u < p.u_min and e < 0
        if not (o.anti_windup and (saturated_up or saturated_down)):
            self._integral = integral
        return u
