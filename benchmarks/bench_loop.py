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
    return 0


if __name__ == "__main__":
    sys.exit(main())
