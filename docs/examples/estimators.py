"""The on-board pilot (rate-mpc) through each estimator, on the default sensors: what each one costs.

Run: ``python docs/examples/estimators.py``; prints one row per estimator. A dive from rest
at the surface to 5 m, 600 s at 1 Hz, the exact plant, :meth:`Sensors.default` (seed 1);
errors over the last 300 s: the estimated velocity against the true one, the true depth
against the setpoint, and the device starts.
"""

from __future__ import annotations

import numpy as np

from drifter import estimator_names, make_pilot, simulate
from drifter.report import markdown_table
from drifter.sensors import Sensors

SETPOINT, DURATION, STEADY = 5.0, 600.0, 300.0


def row(estimator: str) -> dict[str, float | str]:
    """One dive of the rate-mpc pilot over ``estimator``: its errors and starts once settled."""
    res = simulate(make_pilot("rate-mpc", estimator=estimator), setpoint=SETPOINT, duration=DURATION,
                   sensors=Sensors.default(seed=1))
    late = res.t >= STEADY
    velocity = res.est_velocity[late] - res.velocity[late]
    depth = res.depth[late] - SETPOINT
    return {"estimator": estimator,
            "velocity_error_rms_mm_s": round(1e3 * float(np.sqrt(np.nanmean(velocity**2))), 2),
            "depth_error_rms_mm": round(1e3 * float(np.sqrt(np.mean(depth**2))), 1),
            "starts": int(np.nansum(res.starts[late]))}


if __name__ == "__main__":
    print(markdown_table([row(name) for name in estimator_names()]))
