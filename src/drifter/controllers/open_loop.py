"""An open-loop input: the actuator target as a function of time, whatever the state.

For the model's figures (responses to a given input) and identification schedules, run
through the closed loop like any controller, so that the actuator's state (a device still
running, its minimum on-time) is carried from sample to sample as in every other run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from drifter.params import DrifterParams

__all__ = ["OpenLoop"]


class OpenLoop:
    """A controller whose target is ``signal(t, x)`` [unit] at each sample time ``t`` [s].

    Parameters
    ----------
    params : DrifterParams
        The drifter (the loop's checks read its end stops).
    signal : callable
        ``signal(t, x) -> u_c``, ``x`` the state ``[d, v, u]`` at ``t``; it may raise
        :class:`drifter.pilot.StopRun` to end the run there.
    dt : float
        Sample time [s].
    """

    name = "open-loop"

    def __init__(self, params: DrifterParams, signal: Callable[[float, Any], float], dt: float = 1.0) -> None:
        self.params, self.signal, self.dt = params, signal, float(dt)

    def reset(self) -> None:
        """Nothing to forget: the input depends on time alone."""

    def step(self, t: float, x: Any, r: float) -> float:
        return float(self.signal(t, x))

    def settings(self) -> dict[str, Any]:
        return {"dt": self.dt}
