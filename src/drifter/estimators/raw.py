"""``"raw"``: no estimation: the readings as they come, the velocity by finite difference.

The baseline a controller sees without an estimator: depth and actuator readings passed
on, the velocity the difference of the last two depth readings over their interval, the
neutral point the prior of the params (``neutral_offset``, with the depth force of its
air and hull). A missing reading repeats the last one (velocity then 0); before any
depth reading the depth is the surface.
"""

from __future__ import annotations

import math

from drifter.estimators.base import Estimator

__all__ = ["RawReadings"]


class RawReadings(Estimator):
    """Readings passed on; finite-difference velocity (see the module docstring)."""

    name = "raw"

    def _reset(self) -> None:
        self._d = self._u = math.nan
        self._v = 0.0

    def _start(self, t: float, depth: float, actuator: float) -> None:
        self._d = depth if not math.isnan(depth) else 0.0
        self._u = actuator if not math.isnan(actuator) else 0.0

    def _advance(self, dt: float, u_c: float, depth: float, actuator: float) -> None:
        if math.isnan(depth):
            self._v = 0.0
        else:
            self._v, self._d = (depth - self._d) / dt, depth
        if not math.isnan(actuator):
            self._u = actuator

    def estimate(self) -> tuple[float, float, float, float]:
        return self._d, self._v, self._u, self._neutral(max(self._d, 0.0))

    def _neutral(self, depth: float) -> float:
        return self.params.neutral_point(depth)
