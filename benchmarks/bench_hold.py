"""Holds with few starts: the relay hold (before) and the hold planner (after), side by side.

Run: ``python benchmarks/bench_hold.py``. Both pilots are rate-mpc through the still-water
EKF on ``Sensors.default``, holding 10 m for an hour after a dive from the surface, the
neutral offset (30 units) unknown to them; real actuators (the pilot's params say a
0.2 s pump and a 0.05 s valve, the plant's run 25 % longer) and the ideal one. Printed,
per setting: the p95 error and RMSE of the true depth over the last 3000 s, the starts
per hour, and the median and largest wall time of a pilot step:

- before: :class:`drifter.controllers.hold.Hold`, the relay, over its ``band``;
- after: :class:`drifter.planner.HoldPlanner` with a fixed ``band``, and its default.

The trade-off curve of each is the p95 against the starts per hour.
"""

from __future__ import annotations

import time

import numpy as np

from drifter.controllers import make_controller
from drifter.controllers.hold import Hold
from drifter.estimators import make_estimator
from drifter.params import DrifterParams
from drifter.pilot import Pilot, make_pilot
from drifter.sensors import Sensors
from drifter.simulate import simulate

DOCUMENTED = {"pump_min_on": 0.2, "valve_min_on": 0.05}
BANDS = (0.005, 0.015, 0.025, 0.04)


def _relay(known: DrifterParams, band: float) -> Pilot:
    controller = Hold(make_controller("rate-mpc", known.replace(neutral_offset=0.0), adapt_mechanics=False),
                      band=band)
    return Pilot(controller, make_estimator("ekf", known), known)


def _planner(known: DrifterParams, band: float | None) -> Pilot:
    return make_pilot("rate-mpc", known, hold={} if band is None else {"band": band, "band_min": band,
                                                                       "band_max": band})


def _timed(pilot: Pilot) -> list[float]:
    times: list[float] = []
    step = pilot.step

    def timed(*args: float) -> float:
        t0 = time.perf_counter()
        out = step(*args)
        times.append(time.perf_counter() - t0)
        return out

    pilot.step = timed  # type: ignore[method-assign]
    return times


def row(label: str, pilot: Pilot, truth: DrifterParams) -> str:
    times = _timed(pilot)
    res = simulate(pilot, 10.0, 3600.0, params=truth, x0=[0.0, 0.0, truth.neutral_point(0.0)],
                   sensors=Sensors.default(0))
    window = res.t >= 600.0
    err = np.abs(res.depth[window] - 10.0)
    starts = float(np.nansum(res.starts[:-1][window[:-1]])) / (3000.0 / 3600.0)
    return (f"| {label} | {1e3 * np.percentile(err, 95):.1f} | {1e3 * np.sqrt(np.mean(err**2)):.1f} | "
            f"{starts:.0f} | {1e3 * np.median(times):.2f} | {1e3 * max(times):.1f} |")


def main() -> None:
    for actuator, on_times in (("real", DOCUMENTED), ("ideal", {})):
        known = DrifterParams(**on_times)
        truth = DrifterParams(neutral_offset=30.0, **{k: 1.25 * v for k, v in on_times.items()})
        print(f"\n{actuator} actuator\n")
        print("| hold | p95 [mm] | RMSE [mm] | starts/h | step median [ms] | step max [ms] |")
        print("|---|---|---|---|---|---|")
        for band in BANDS:
            print(row(f"relay, band {1e3 * band:g} mm", _relay(known, band), truth), flush=True)
            print(row(f"planner, band {1e3 * band:g} mm", _planner(known, band), truth), flush=True)
        print(row("planner, default", _planner(known, None), truth), flush=True)


if __name__ == "__main__":
    main()
