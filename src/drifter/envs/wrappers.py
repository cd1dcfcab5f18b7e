"""Action wrappers of :class:`~drifter.envs.DepthKeepingEnv`."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["PumpHoldValve"]


class PumpHoldValve(gym.ActionWrapper):
    """Three commands, as a relay gives them: ``0`` pump, ``1`` hold, ``2`` valve.

    Pump: the target is the lower end stop (the pump runs the whole sample, at ``k_p``);
    valve: the upper one (the valve stays open, at ``f(d)``); hold: both devices off, the
    actuator stays where it is (a hold is no start).

    Parameters
    ----------
    env : gymnasium.Env
        A :class:`~drifter.envs.DepthKeepingEnv`, possibly wrapped.
    """

    PUMP, HOLD, VALVE = 0, 1, 2

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Discrete(3)

    def action(self, action: int) -> np.ndarray:
        """The continuous action of the command ``action`` (0, 1 or 2)."""
        command = int(action)
        if command == self.PUMP:
            return np.array([-1.0])
        if command == self.VALVE:
            return np.array([1.0])
        if command == self.HOLD:
            base = self.env.unwrapped
            return base.action(base.state[2])
        raise ValueError(f"PumpHoldValve takes 0 (pump), 1 (hold) or 2 (valve), got {action!r}")
