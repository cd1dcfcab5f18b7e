"""Steps per second per core of ``drifter/DepthKeeping-v0``: one env and Gymnasium's vector forms.

Run: ``python benchmarks/bench_env.py [--steps 20000]``.

Each row runs ``--steps`` environment steps in this process (one core) and reports steps
per second of wall time and per second of this process's CPU time (the per-core figure:
the machine is shared, so wall time includes other processes' load). Policies: uniform
random continuous targets (the device mostly runs the whole sample: the plant's
integrated phase every step), random pump / hold / valve commands, and holding (the
plant's closed form). Vector forms: ``gymnasium.make_vec(..., vectorization_mode="sync")``
(the environments stepped in turn in this process, autoreset on truncation). Goal:
>= 10,000 steps per second per core.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from drifter.envs import ENV_ID, PumpHoldValve
from drifter.report import markdown_table

DURATION = 600.0  # episode length [s]: autoreset every 600 steps


def _time(step: Callable[[], object], steps: int) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        step()
    return time.perf_counter() - wall, time.process_time() - cpu


def _single(policy: str, steps: int, rng: np.random.Generator) -> tuple[float, float]:
    env = gym.make(ENV_ID, duration=DURATION)
    base = env.unwrapped
    choose = {
        "random target": lambda: rng.uniform(-1.0, 1.0, 1),
        "pump/hold/valve": lambda: int(rng.integers(0, 3)),
        "hold": lambda: base.action(base.state[2]),
    }[policy]
    if policy == "pump/hold/valve":
        env = PumpHoldValve(env)
    env.reset(seed=0)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(choose())
        if terminated or truncated:
            env.reset()

    return _time(step, steps)


def _vector(num_envs: int, steps: int, rng: np.random.Generator) -> tuple[float, float]:
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="sync", duration=DURATION)
    envs.reset(seed=0)
    return _time(lambda: envs.step(rng.uniform(-1.0, 1.0, (num_envs, 1))), steps // num_envs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="environment steps per row")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = []
    for policy in ("random target", "pump/hold/valve", "hold"):
        wall, cpu = _single(policy, args.steps, rng)
        rows.append({"form": "one env", "policy": policy, "steps": args.steps,
                     "steps_per_s": round(args.steps / wall), "steps_per_cpu_s": round(args.steps / cpu)})
    for num_envs in (16, 64):
        wall, cpu = _vector(num_envs, args.steps, rng)
        done = (args.steps // num_envs) * num_envs
        rows.append({"form": f"sync vector x{num_envs}", "policy": "random target", "steps": done,
                     "steps_per_s": round(done / wall), "steps_per_cpu_s": round(done / cpu)})
    print(markdown_table(rows))
    worst = min(r["steps_per_cpu_s"] for r in rows)
    print(f"\nslowest: {worst} steps per CPU second (goal >= 10000 per core): "
          f"{'met' if worst >= 10000 else 'missed'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
