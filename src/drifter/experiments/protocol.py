"""Identification experiments (paper Sec. IV-A, Fig. 6) on the simulated plant.

The paper identified its drifter from responses to five constant actuator outputs
(Fig. 6) and from flow experiments for the pump and the valve. This module runs the
same protocol on :class:`drifter.plant.Plant` and writes the records in the CSV log
format of :mod:`drifter.logs`, so that ``identify(run_protocol(p))`` can be checked
against ``p``, and a user can run the same schedule on hardware.

Protocol (all at sample time ``dt``, open loop, the actuator target held per sample)
-----------------------------------------------------------------------------------
``fig6_uNNN`` (one log per level ``U`` in ``levels``)
    From rest at the surface with ``u = 0``: hold ``u_c = U`` (the valve opens, the
    drifter sinks at the terminal velocity of ``U``) until the depth reaches
    ``max_depth`` or ``dive_time`` has passed; then ``u_c = -U`` (the pump reverses
    the buoyancy, the drifter rises) until it is back at the surface, plus
    ``surface_time``. The reversal is a fast transient that separates drag from
    buoyancy; the five levels give five terminal velocities.
``flow``
    Pump test at the surface (``u_c = pump_to``), valve test at the surface
    (``u_c = 0``: the drifter floats while ``u <= 0``, so the valve rate at zero
    depth is measured for minutes), then a dive at ``u_c = flow_level`` with a valve
    burst of ``burst`` units at each depth of ``valve_depths`` (pumped back after each
    burst), then the ascent. Valve openings at well-separated depths separate ``k_pq``
    from the offset ``dp0``.

``hold_uNNN`` (:func:`run_hold`, not part of the protocol)
    The actuator held at one output from the drifter's terminal velocity for it, from
    the first sample: a log without any transient, which determines only ``k_uF/k``
    (or, at ``u = 0``, nothing at all); it shows what identification refuses.

Deviation: the paper does not give its levels, depths or durations; these defaults
are ours (levels 40..200 of the +-460 range, dives to 20 m). Measurement noise is
Gaussian, white, on depth (``noise`` [m]) and optionally on the actuator
(``actuator_noise`` [unit]); the pump/valve columns are the plant's truth (device ran
in the interval).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from drifter.controllers.open_loop import OpenLoop
from drifter.logs import DrifterLog
from drifter.params import DrifterParams
from drifter.pilot import StopRun
from drifter.plant import Plant
from drifter.progress import Progress, report
from drifter.runs import RunSpec, execute

__all__ = ["identification_check", "run_hold", "run_protocol", "run_schedule"]

# A phase: target u_c given (t since phase start [s], state x), and "phase done" test.
Phase = tuple[Callable[[float, np.ndarray], float], Callable[[float, np.ndarray], bool]]


def run_schedule(
    plant: Plant,
    phases: Sequence[Phase],
    dt: float = 1.0,
    x0: Sequence[float] = (0.0, 0.0, 0.0),
    max_time: float = 7200.0,
) -> dict[str, np.ndarray]:
    """Run open-loop phases on ``plant`` through the loop; returns true series ``t, depth,
    velocity, actuator, pump, valve`` (flags: the device ran in the interval starting there).

    Each phase holds its target until its test is true (a phase may end at once); the run
    ends after the last phase, or at ``max_time`` [s].
    """
    schedule = _Schedule(phases, max_time)
    inputs = OpenLoop(plant.params, schedule, dt)
    try:
        result = execute(RunSpec(inputs, 0.0, max_time, plant.params, x0=tuple(x0), dt=dt, plant=plant))
    except StopRun as stop:
        result = stop.result
    return {"t": np.asarray(result.t, dtype=float), "depth": np.asarray(result.depth, dtype=float),
            "velocity": np.asarray(result.velocity, dtype=float),
            "actuator": np.asarray(result.actuator, dtype=float),
            "pump": (np.nan_to_num(np.asarray(result.pump_time, dtype=float)) > 0).astype(float),
            "valve": (np.nan_to_num(np.asarray(result.valve_time, dtype=float)) > 0).astype(float)}


class _Schedule:
    """The phases as an open-loop input ``(t, x) -> u_c``; raises StopRun after the last."""

    def __init__(self, phases: Sequence[Phase], max_time: float) -> None:
        self.phases, self.max_time = list(phases), max_time
        self.k, self.start = 0, 0.0

    def __call__(self, t: float, x: np.ndarray) -> float:
        while self.k < len(self.phases) and self.phases[self.k][1](t - self.start, x):
            self.k, self.start = self.k + 1, t
        if self.k == len(self.phases) or t >= self.max_time:
            raise StopRun
        return self.phases[self.k][0](t - self.start, x)


def _hold(u_c: float) -> Callable[[float, np.ndarray], float]:
    return lambda t, x: u_c


def _dive_phases(level: float, max_depth: float, dive_time: float, surface_time: float,
                 dt: float) -> list[Phase]:
    # Rising to the surface ends with d == 0 exactly (the plant stops a rising drifter
    # there); the small tolerance only guards against a plant that stops just below.
    def surfaced(t: float, x: np.ndarray) -> bool:
        return x[0] <= 1e-9 and t > dt

    return [
        (_hold(level), lambda t, x: x[0] >= max_depth or t >= dive_time),
        (_hold(-level), surfaced),
        (_hold(-level), lambda t, x: t >= surface_time),
    ]


def _flow_phases(p: DrifterParams, pump_to: float, flow_level: float,
                 valve_depths: Sequence[float], burst: float, surface_time: float,
                 dt: float, phase_time: float) -> list[Phase]:
    # Every phase also ends after phase_time [s]: a valve that passes nothing at the
    # surface (dp0 <= 0) or a depth never reached must not stall the schedule.
    phases: list[Phase] = [
        (_hold(pump_to), lambda t, x: abs(x[2] - pump_to) < 1e-9 or t > 2 * abs(pump_to) / p.k_p),
        (_hold(0.0), lambda t, x: x[2] >= -1e-9 or t >= phase_time),
        (_hold(flow_level), lambda t, x: abs(x[2] - flow_level) < 1e-9 or t >= phase_time),
    ]
    for depth in valve_depths:
        phases.append((_hold(flow_level), lambda t, x, d=depth: x[0] >= d or t >= phase_time))
        top = min(flow_level + burst, p.u_max)
        phases.append((_hold(top), lambda t, x, top=top: x[2] >= top - 1e-9 or t >= phase_time))
        phases.append((_hold(flow_level), lambda t, x: x[2] <= flow_level + 1e-9))
    phases.append((_hold(-flow_level), lambda t, x: x[0] <= 1e-9 and t > dt))
    phases.append((_hold(-flow_level), lambda t, x: t >= surface_time))
    return phases


def run_protocol(
    params: DrifterParams | None = None,
    noise: float = 0.01,
    seed: int = 0,
    *,
    levels: Sequence[float] = (40.0, 80.0, 120.0, 160.0, 200.0),
    max_depth: float = 20.0,
    dive_time: float = 600.0,
    surface_time: float = 20.0,
    flow_test: bool = True,
    pump_to: float = -300.0,
    flow_level: float = 100.0,
    valve_depths: Sequence[float] = (8.0, 16.0),
    burst: float = 80.0,
    actuator_noise: float = 0.0,
    include_velocity: bool = False,
    dt: float = 1.0,
    progress: Progress | None = None,
) -> list[DrifterLog]:
    """Run the identification protocol on the exact plant; return the (noisy) logs.

    Parameters
    ----------
    params : DrifterParams, optional
        The simulated drifter's truth (paper values by default).
    noise : float
        Standard deviation of white depth noise [m] (pressure sensor).
    seed : int
        Seed of the noise generator (results are deterministic given it).
    levels : sequence of float
        Constant actuator outputs of the Fig. 6 dives [unit]; each must be > 0.
    max_depth : float
        Depth [m] at which a dive is reversed.
    dive_time : float
        Longest dive [s] before the reversal; also the longest phase of the flow test.
    surface_time : float
        Time [s] logged at the surface after each ascent.
    flow_test : bool
        Add the ``flow`` log (pump, surface valve, valve bursts at depth).
    pump_to, flow_level, valve_depths, burst : float
        Flow test: pump target at the surface [unit], dive level [unit], depths [m] of
        the valve bursts and the burst size [unit].
    actuator_noise : float
        Standard deviation of white actuator (flow sensor) noise [unit].
    include_velocity : bool
        Also log the true velocity [m/s] (a real drifter does not measure it).
    dt : float
        Sample time [s].
    progress : Progress, optional
        Told of every log done.

    Returns
    -------
    list of DrifterLog
        Named ``fig6_u040`` ... and ``flow``; ``meta['params']`` holds the truth.
    """
    p = params if params is not None else DrifterParams()
    if noise < 0 or actuator_noise < 0:
        raise ValueError(f"noise levels must be >= 0, got depth {noise}, actuator {actuator_noise}")
    if any(not (0 < u <= p.u_max) for u in levels):
        raise ValueError(f"levels must lie in (0, u_max = {p.u_max}], got {list(levels)}")
    rng = np.random.default_rng(seed)
    plan: list[tuple[str, list[Phase]]] = [
        (f"fig6_u{int(round(u)):03d}", _dive_phases(u, max_depth, dive_time, surface_time, dt))
        for u in levels
    ]
    if flow_test:
        plan.append(("flow", _flow_phases(p, max(pump_to, p.u_min), flow_level, valve_depths,
                                          burst, surface_time, dt, dive_time)))
    logs = []
    for name, phases in plan:
        series = run_schedule(Plant(p), phases, dt=dt)
        n = series["t"].size
        log = DrifterLog(
            t=series["t"],
            depth=series["depth"] + noise * rng.standard_normal(n),
            actuator=series["actuator"] + actuator_noise * rng.standard_normal(n),
            pump=series["pump"],
            valve=series["valve"],
            velocity=series["velocity"] if include_velocity else None,
            name=name,
            meta={"params": p.to_dict(), "noise": noise, "seed": seed},
        )
        logs.append(log)
        report(progress, "protocol logs", len(logs), len(plan))
    return logs


def run_hold(
    params: DrifterParams | None = None,
    u: float = 40.0,
    depth: float = 5.0,
    duration: float = 300.0,
    noise: float = 0.01,
    seed: int = 0,
    dt: float = 1.0,
) -> DrifterLog:
    """A log of the actuator held at ``u`` [unit] from the first sample, the drifter at its
    terminal velocity for ``u`` from ``depth`` [m] on (no transient), ``duration`` [s].

    Depth noise ``noise`` [m] (seed ``seed``), sample time ``dt`` [s]; named
    ``hold_uNNN``; the pump/valve columns are the plant's truth.
    """
    p = params if params is not None else DrifterParams()
    if not (p.u_min <= u <= p.u_max) or depth < 0 or duration <= 0 or noise < 0:
        raise ValueError(f"run_hold needs u in [{p.u_min}, {p.u_max}], depth >= 0, duration > 0 "
                         f"and noise >= 0; got u={u}, depth={depth}, duration={duration}, "
                         f"noise={noise}")
    x0 = (depth, p.terminal_velocity(u), u)
    series = run_schedule(Plant(p), [(_hold(u), lambda t, x: t >= duration)], dt=dt, x0=x0)
    rng = np.random.default_rng(seed)
    return DrifterLog(
        t=series["t"],
        depth=series["depth"] + noise * rng.standard_normal(series["t"].size),
        actuator=series["actuator"],
        pump=series["pump"],
        valve=series["valve"],
        name=f"hold_u{int(round(u)):03d}",
        meta={"params": p.to_dict(), "noise": noise, "seed": seed},
    )


def identification_check(logs: Sequence[DrifterLog], truth: DrifterParams) -> tuple[list[dict], object]:
    """Identify ``logs`` from the paper's values; rows of truth, estimate, error and 95 % CI.

    A parameter the logs do not determine is kept from the paper's values: its row says
    ``refused`` and has no interval. Returns the rows (one per parameter) and the
    :class:`~drifter.identify.Identification`.
    """
    import warnings

    from drifter.identify import IdentificationWarning, identify

    with warnings.catch_warnings():
        # The result lists every warning; the caller decides what to show.
        warnings.simplefilter("ignore", IdentificationWarning)
        result = identify(logs, DrifterParams())
    rows = []
    for name in ("k", "k_uF", "k_p", "k_pq", "dp0"):
        true, est = getattr(truth, name), getattr(result.params, name)
        lo, hi = result.ci.get(name, (float("nan"), float("nan")))
        rows.append({"param": name, "true": true, "identified": est, "rel_error": est / true - 1,
                     "ci_low": lo, "ci_high": hi,
                     "status": "refused" if name in result.unidentified else "estimated"})
    return rows, result
