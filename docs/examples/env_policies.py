"""A random policy and the rate-mpc pilot through the same ``drifter/DepthKeeping-v0`` episode.

Run: ``python docs/examples/env_policies.py [--out docs/figures]``; writes
``env_policies.png`` and prints each policy's return, final depth error, starts and energy.
Nothing is trained: the two policies show the environment's range, from a policy that
knows nothing to the on-board pilot (EKF + rate-mpc) reading the same observations.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import drifter.envs  # noqa: E402, F401  (registers drifter/DepthKeeping-v0)
from drifter import make_pilot  # noqa: E402
from drifter.report import save_figure  # noqa: E402

SEED, SETPOINT, DURATION = 0, 5.0, 300.0


def random_policy(env: gym.Env):
    """Uniform random actions (targets anywhere between the end stops)."""
    env.action_space.seed(SEED)
    return lambda t, obs: env.action_space.sample()


def pilot_policy(env: gym.Env):
    """The on-board pilot: readings and setpoint in, actuator target out."""
    pilot = make_pilot("rate-mpc", env.unwrapped.params, dt=env.unwrapped.dt)
    pilot.reset()
    return lambda t, obs: env.unwrapped.action(pilot.step(t, obs[0], obs[1], obs[2]))


def episode(make_policy) -> dict[str, np.ndarray | float]:
    """One seeded episode of ``make_policy(env)``: times, true depths, the return and the totals."""
    env = gym.make("drifter/DepthKeeping-v0", setpoint=SETPOINT, duration=DURATION)
    obs, info = env.reset(seed=SEED)
    policy = make_policy(env)
    t, depth, total, starts, energy = [0.0], [info["state"][0]], 0.0, 0, 0.0
    truncated = False
    while not truncated:
        obs, reward, _, truncated, info = env.step(policy(info["t"], obs))
        t.append(info["t"])
        depth.append(info["state"][0])
        total, starts, energy = total + reward, starts + info["starts"], energy + info["energy_J"]
    return {"t": np.array(t), "depth": np.array(depth), "return": total, "starts": starts,
            "energy_J": energy, "final_error_m": depth[-1] - SETPOINT}


def figure(runs: dict[str, dict], out: Path) -> Path:
    """Depth of both episodes, saved as ``out/env_policies.png``."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for name, run in runs.items():
        ax.plot(run["t"], run["depth"], label=f"{name} (return {run['return']:.0f})")
    ax.axhline(SETPOINT, color="k", ls="--", lw=0.8, label="setpoint")
    ax.invert_yaxis()
    ax.set(xlabel="time [s]", ylabel="depth [m]",
           title=f"drifter/DepthKeeping-v0, seed {SEED}: the same episode, two policies")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return save_figure(fig, out / "env_policies.png")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent.parent / "figures")
    runs = {"random": episode(random_policy), "rate-mpc pilot": episode(pilot_policy)}
    for name, run in runs.items():
        print(f"{name:15s} return {run['return']:10.1f}  final error {run['final_error_m']:+.3f} m  "
              f"starts {run['starts']:4d}  energy {run['energy_J']:8.1f} J")
    print(figure(runs, ap.parse_args().out))
