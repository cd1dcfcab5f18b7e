"""Recorded readings to run an exported pilot on, and a pilot's targets on them (replay).

The comparison of a C pilot with the Python one (or the target's with the host's) feeds
both the same readings: those the sensors gave a Python pilot in a closed-loop run.
"""

from __future__ import annotations

import numpy as np

from drifter.params import DrifterParams
from drifter.pilot import PilotLike

__all__ = ["DIVE", "record", "replay"]

# The recorded run: a dive to DIVE[1] m held to DIVE[0] s.
DIVE = (1500.0, 10.0)


def record(pilot: PilotLike, params: DrifterParams | None = None, duration: float = DIVE[0],
           depth: float = DIVE[1], seed: int = 0) -> dict[str, np.ndarray]:
    """The readings a closed-loop run of ``pilot`` (a dive to ``depth`` m from the surface,
    held to ``duration`` s, the default sensors seeded with ``seed``) gave it.

    Returns
    -------
    dict of ndarray
        ``t`` [s], ``depth`` [m], ``actuator`` [unit] (the readings, NaN where missing),
        ``setpoint`` [m] and ``target`` [unit] (what ``pilot`` returned), shape (samples,).
    """
    from drifter.sensors import Sensors
    from drifter.simulate import simulate

    sensors = Sensors.default().with_seed(seed)
    run = simulate(pilot, depth, duration, params=params, dt=pilot.dt, sensors=sensors)
    s = run.series
    return {"t": np.asarray(s["t"], float), "depth": np.asarray(s["depth_reading"], float),
            "actuator": np.asarray(s["actuator_reading"], float),
            "setpoint": np.asarray(s["setpoint"], float), "target": np.asarray(s["u_c"], float)}


def replay(pilot: PilotLike, readings: dict[str, np.ndarray]) -> np.ndarray:
    """``pilot``'s targets [unit] on ``readings`` (:func:`record`'s), from a reset."""
    pilot.reset()
    columns = (readings["t"], readings["depth"], readings["actuator"], readings["setpoint"])
    return np.array([pilot.step(float(t), float(d), float(u), float(r))
                     for t, d, u, r in zip(*columns, strict=True)])
