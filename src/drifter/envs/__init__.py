"""Gymnasium environments of drifter; importing this package registers them.

``drifter/DepthKeeping-v0`` (:class:`DepthKeepingEnv`): depth keeping on the exact plant
through the sensor models, a continuous actuator target as the action;
:class:`PumpHoldValve` makes the action the three commands a relay gives. Needs
Gymnasium: ``pip install 'drifter[rl]'``.

Examples
--------
>>> import gymnasium as gym
>>> import drifter.envs
>>> env = gym.make("drifter/DepthKeeping-v0", setpoint=5.0, duration=60)
>>> obs, info = env.reset(seed=1)
>>> obs.shape, float(obs[2])
((3,), 5.0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> info["t"], terminated, truncated
(1.0, False, False)
"""

from __future__ import annotations

import gymnasium as gym

from drifter.envs.depth_keeping import OBSERVATIONS, DepthKeepingEnv, Reward
from drifter.envs.wrappers import PumpHoldValve

__all__ = ["ENV_ID", "OBSERVATIONS", "DepthKeepingEnv", "PumpHoldValve", "Reward"]

ENV_ID = "drifter/DepthKeeping-v0"

if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="drifter.envs.depth_keeping:DepthKeepingEnv")
