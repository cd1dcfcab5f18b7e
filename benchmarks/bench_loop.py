"""Speed of an 800 s closed-loop PID run per plant: the exact plant vs the sgn and sigmoid variants.

Run: ``python benchmarks/bench_loop.py [--repeats N]``. Prints, per setpoint, the median
and best wall time of ``simulate(make_controller("pid"), r, 800)`` for each plant, the
median time of the plant calls alone (the same ``(x, u_c)`` sequence replayed through
``advance``), the median per sample, and the ratio of each variant's median to the exact
plant's, measured side by side on this machine (the machine is shared: compare ratios).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from drifter.controllers import make_controller
from drifter.params import DrifterParams
from drifter.plant import make_plant
from drifter.simulate import simulate

DURATION = 800.0


def time_closed_loop(
    plant_name: str, setpoint: float, repeats: int
) -> tuple[float, float, float, object]:
    """Median and best wall time [s] of the closed-loop run, median of its plant calls alone."""
    params = DrifterParams()
    plant = make_plant(plant_name, params)
    loop_times, plant_times = [], []
    result = None
    for _ in range(repeats):
        controller = make_controller("pid", params)
        start = time.perf_counter()
        result = simulate(controller, setpoint, DURATION, params=params, plant=plant)
        loop_times.append(time.perf_counter() - start)
        states, targets = result.x[:-1], result.u_c[:-1]
        start = time.perf_counter()
        for x, u_c in zip(states, targets, strict=True):
            plant.advance(x, u_c, 1.0)
        plant_times.append(time.perf_counter() - start)
    return statistics.median(loop_times), min(loop_times), statistics.median(plant_times), result


def tolerance_sensitivity(steps: int = 300, seed: int = 7) -> tuple[float, float]:
    """Max depth change [m] from tightening the exact plant's tolerances 100x.

    Open loop, ``steps`` samples of 1 s with random ``u_c`` in [-460, 460] from 5 m at rest;
    and the 800 s closed-loop PID run to r = 10 m.
    """
    import numpy as np

    params = DrifterParams()
    loose = make_plant("exact", params)
    tight = make_plant("exact", params, rtol=loose.rtol / 100, atol=loose.atol / 100)
    targets = np.random.default_rng(seed).uniform(-460.0, 460.0, steps)
    xa = xb = np.array([5.0, 0.0, 0.0])
    open_loop = 0.0
    for u_c in targets:
        xa, xb = loose.step(xa, u_c, 1.0), tight.step(xb, u_c, 1.0)
        open_loop = max(open_loop, abs(xa[0] - xb[0]))
    runs = [
        simulate(make_controller("pid", params), 10.0, DURATION, params=params, plant=plant)
        for plant in (loose, tight)
    ]
    closed_loop = float(np.max(np.abs(runs[0].depth - runs[1].depth)))
    return open_loop, closed_loop


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="repeats for the exact plant")
    args = parser.parse_args(argv)
    version = sys.version.split()[0]
    print(f"800 s closed-loop PID (paper gains), dt = 1 s, median of repeats; python {version}")
    print(f"{'r [m]':>6} {'plant':>8} {'repeats':>7} {'loop ms':>9} {'best ms':>9} {'plant ms':>9} "
          f"{'us/step':>8} {'x exact':>8} {'final d':>9} {'switches':>8}")
    for setpoint in (3.0, 10.0):
        base = None
        for name, repeats in (("exact", args.repeats), ("sgn", 3), ("sigmoid", 3)):
            loop, best, plant_only, result = time_closed_loop(name, setpoint, repeats)
            base = loop if base is None else base
            print(
                f"{setpoint:6.1f} {name:>8} {repeats:7d} {1e3 * loop:9.2f} {1e3 * best:9.2f} "
                f"{1e3 * plant_only:9.2f} "
                f"{1e6 * loop / DURATION:8.1f} {loop / base:8.1f} {result.depth[-1]:9.4f} "
                f"{int(result.switches[:-1].sum()):8d}",
                flush=True,
            )
    open_loop, closed_loop = tolerance_sensitivity()
    plant = make_plant("exact")
    print(
        f"exact plant rtol={plant.rtol:g} atol={plant.atol:g} vs 100x tighter: max |depth change| "
        f"{open_loop:.2e} m (300 random 1 s targets), {closed_loop:.2e} m (800 s PID, r = 10 m)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
