"""Steps per second per core of ``drifter/DepthKeeping-v0``: one env and Gymnasium's vector forms.

Run: ``python benchmarks/bench_env.py [--steps 20000]``.

Each row runs ``--steps`` environment steps in this process (one core) and reports steps
per second of wall time and per second of this process's CPU time (the per-core figure:
the machine is shared, so wall time includes other processes' load). Policies: uniform
random continuous targets (the device mostly runs the whole sample: the plant's
integrated phase every step), random pump / hold / valve commands, and holding (the
plant's closed form). In a sea (internal waves and turbulence; the same over the
``open-ocean`` density profile) from 20 m: the plant integrates the water-frame mechanics
every sample. Vector forms: ``gymnasium.make_vec(..., vectorization_mode="sync")`` (the
environments stepped in turn in this process, autoreset on truncation). Goal: >= 10,000
steps per second per core.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from drifter.envs import ENV_ID, PumpHoldValve
from drifter.report import markdown_table
from drifter.sea import InternalWaves, Sea, Turbulence

DURATION = 600.0  # episode length [s]: autoreset every 600 steps


def _time(step: Callable[[], object], steps: int) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        step()
    return time.perf_counter() - wall, time.process_time() - cpu


SEAS = {"moving sea": lambda: Sea([InternalWaves(), Turbulence(std=0.005)]),
        "moving, stratified sea": lambda: Sea([InternalWaves(), Turbulence(std=0.005)], profile="open-ocean")}


def _single(policy: str, steps: int, rng: np.random.Generator, sea: str | None = None) -> tuple[float, float]:
    water = {} if sea is None else {"sea": SEAS[sea](), "x0": (20.0, 0.0, 0.0), "setpoint": 20.0}
    env = gym.make(ENV_ID, duration=DURATION, **water)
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


def _row(form: str, policy: str, steps: int, times: tuple[float, float]) -> dict[str, object]:
    wall, cpu = times
    return {"form": form, "policy": policy, "steps": steps, "steps_per_s": round(steps / wall),
            "steps_per_cpu_s": round(steps / cpu)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="environment steps per row")
    n = ap.parse_args(argv).steps
    rng = np.random.default_rng(0)
    rows = [_row("one env", policy, n, _single(policy, n, rng))
            for policy in ("random target", "pump/hold/valve", "hold")]
    rows += [_row(f"one env, {sea}", "random target", n, _single("random target", n, rng, sea))
             for sea in SEAS]
    rows += [_row(f"sync vector x{k}", "random target", n // k * k, _vector(k, n, rng)) for k in (16, 64)]
    print(markdown_table(rows))
    worst = min(r["steps_per_cpu_s"] for r in rows)
    print(f"\nslowest: {worst} steps per CPU second (goal >= 10000 per core): "
          f"{'met' if worst >= 10000 else 'missed'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
