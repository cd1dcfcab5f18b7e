"""Long holds in a moving sea: the wall time of a 5 h hold and the memory of a 24 h one.

Run: ``python benchmarks/bench_sea.py [--skip-24h]``. One process, one core:

- the ``swarm-5h`` scenario (10 m for 5 h in two internal-wave modes, the default
  pilot with rate-mpc, 1 cm depth noise): wall time, beside the same hold in still water
  and the share of the plant alone (the plant calls replayed), so the sea's cost is
  visible; goal: at most 30 s; and the same hold with the pilot as generated C
  (``backend = "c"``, where a C compiler is found);
- a pilot's step in the ``internal-waves`` scenario, for each pilot preset side by side in
  one run (``drifter.pilot.PRESETS``: the estimator with the water's states, the
  controller, the planner): median and 90th percentile wall time over 1800 s from the
  surface, and each median over the default pilot's; goal: a median of at most 1 ms;
- a 24 h hold at 10 m in internal waves and turbulence: peak memory traced by
  ``tracemalloc`` beside the size of its series (the Result holds every sample: memory
  grows linearly with the run, about 0.3 kB a sample; the water models keep a few kB
  whatever the length).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import tracemalloc

import numpy as np

from drifter.embedded.build import compiler
from drifter.experiments.scenarios import ScenarioRun, simulate_run
from drifter.missions.scenario import load_scenario
from drifter.params import DrifterParams
from drifter.pilot import PRESETS, make_pilot
from drifter.plant import Plant
from drifter.runs import execute
from drifter.sea import InternalWaves, Sea, Turbulence
from drifter.sensors import Sensors
from drifter.simulate import simulate


def hold_5h() -> None:
    t0 = time.perf_counter()
    result, scenario = simulate_run(ScenarioRun("swarm-5h", "rate-mpc"))
    wall = time.perf_counter() - t0
    truth = scenario.truth()
    plant = Plant(truth, sea=scenario.sea)
    t1 = time.perf_counter()
    actuator = None
    for k in range(len(result.t) - 1):
        report = plant.advance(result.x[k], result.u_c[k], 1.0, actuator, t=float(result.t[k]))
        actuator = report.actuator
    plant_wall = time.perf_counter() - t1
    still = scenario.truth()
    t2 = time.perf_counter()
    simulate(make_pilot("rate-mpc", DrifterParams()), 10.0, scenario.duration, params=still,
             x0=[0.0, 0.0, still.neutral_point(0.0)], sensors=Sensors.default(0))
    still_wall = time.perf_counter() - t2
    verdict = "met" if wall <= 30.0 else "missed"
    print(f"5 h hold in internal waves (swarm-5h): {wall:.1f} s wall ({verdict}: goal <= 30 s); "
          f"the plant alone {plant_wall:.1f} s ({plant_wall / wall:.0%}); the same hold in still water "
          f"{still_wall:.1f} s (sea / still = {wall / still_wall:.2f})")
    if compiler() is not None:
        simulate_run(ScenarioRun("swarm-5h", "rate-mpc", backend="c"))  # built and cached before the timing
        t3 = time.perf_counter()
        simulate_run(ScenarioRun("swarm-5h", "rate-mpc", backend="c"))
        c_wall = time.perf_counter() - t3
        print(f"  the same hold with the pilot as C (backend 'c'): {c_wall:.1f} s wall "
              f"({'met' if c_wall <= 30.0 else 'missed'}: goal <= 30 s), {wall / c_wall:.1f}x faster")


def pilot_steps(duration: float = 1800.0) -> None:
    scenario = load_scenario("internal-waves")
    medians = {}
    for name in PRESETS.names():
        pilot = make_pilot("rate-mpc", DrifterParams(), **PRESETS[name])
        times: list[float] = []
        step = pilot.step

        def timed(*args: float, step=step, times=times) -> float:  # noqa: ANN001
            t0 = time.perf_counter()
            out = step(*args)
            times.append(time.perf_counter() - t0)
            return out

        pilot.step = timed  # type: ignore[method-assign]
        spec = ScenarioRun("internal-waves").run_spec(scenario)
        execute(dataclasses.replace(spec, agent=pilot, duration=duration))
        medians[name] = float(np.median(times))
        print(f"  {name:13s} pilot step: median {1e3 * medians[name]:.2f} ms, p90 "
              f"{1e3 * np.percentile(times, 90):.2f} ms ({medians[name] / medians['default']:.2f}x the "
              f"default pilot's; {'met' if medians[name] <= 1e-3 else 'missed'}: goal <= 1 ms)", flush=True)


def hold_24h() -> None:
    params = DrifterParams(neutral_offset=30.0)
    sea = Sea([InternalWaves(3.0, 600.0), Turbulence(0.01, 120.0, seed=1)], "open-ocean")
    tracemalloc.start()
    t0 = time.perf_counter()
    result = simulate(make_pilot("rate-mpc", DrifterParams()), 10.0, 86400.0, params=params,
                      x0=[0.0, 0.0, 30.0], sensors=Sensors.default(0), sea=sea)
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    series = sum(np.asarray(v).nbytes for v in result.series.values())
    print(f"24 h hold in waves and turbulence: {wall:.0f} s wall (under tracemalloc, which slows Python "
          f"several-fold), peak traced memory {peak / 2**20:.1f} MiB, "
          f"of which the series {series / 2**20:.1f} MiB ({len(result.series)} columns x {len(result.t)} "
          f"samples: {peak / len(result.t) / 1024:.2f} kB a sample)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-24h", action="store_true", help="the 5 h timing only")
    args = parser.parse_args()
    load_scenario("swarm-5h")  # import and table costs outside the timings
    hold_5h()
    print("a pilot's step in internal waves (rate-mpc, one core):")
    pilot_steps()
    if not args.skip_24h:
        hold_24h()


if __name__ == "__main__":
    main()
