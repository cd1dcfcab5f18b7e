"""The closed loop: a controller and a plant under a zero-order hold.

At each sample ``t_k = k dt`` the controller gets the state ``x_k`` and the setpoint
``r(t_k)``, returns ``u_c``, and the plant holds ``u_c`` over ``[t_k, t_k + dt)``.
The simulator knows nothing of any controller's internals: it needs what
:class:`~drifter.controllers.base.ControllerLike` names, checked before the run starts.

Limits checked before a run (each a ``ValueError``): the controller's sample time must
be the loop's; the start state must be physical (depth in ``[0, max_depth]``, speed at
most :data:`MAX_START_SPEED_FACTOR` times the terminal speed at full actuator, actuator
within its end stops); every setpoint within ``[0, max_depth]``; and the series must fit
in :data:`MAX_SERIES_BYTES` of memory (split a longer run, or use a longer ``dt``).

A pilot may end its run early by raising :class:`drifter.pilot.StopRun` from its step:
the exception leaves :func:`simulate` carrying the run until that sample.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Sequence

import numpy as np

from drifter._version import __version__
from drifter.controllers.base import ControllerLike
from drifter.estimators import make_estimator
from drifter.params import DrifterParams
from drifter.pilot import Pilot, PilotLike, StopRun
from drifter.plant import ActuatorState, Plant, StepReport, make_plant
from drifter.progress import Progress, report
from drifter.result import INTERVAL_COLUMNS, STATE_COLUMNS, Result
from drifter.safety.faults import Fault, attach
from drifter.sea import Sea
from drifter.sensors import Sensors

__all__ = ["MAX_SERIES_BYTES", "MAX_START_SPEED_FACTOR", "SEA_COLUMNS", "Setpoint", "ZeroOrderHold",
           "as_setpoint", "check_plant", "check_series_fits", "simulate"]

Setpoint = float | Callable[[float], float] | Sequence[tuple[float, float]]

# Largest memory [bytes] the series of one run may take (11 float64 columns a sample):
# 1 GiB is about 12 million samples, 140 days at 1 Hz.
MAX_SERIES_BYTES = 1 << 30
# A start faster than this many times the terminal speed at full actuator is refused: no
# drifter moves so fast (the paper's: 0.36 m/s at u = 460).
MAX_START_SPEED_FACTOR = 3.0
# Recorded in a moving or stratified sea: the water's vertical velocity [m/s, positive
# down], its heave [m], its in-situ density [kg/m^3] and the pressure depth p / (rho g)
# [m] at the drifter (what its pressure sensor reads before its faults), each sample.
SEA_COLUMNS = ("water_velocity", "heave", "water_density", "pressure_depth")


def as_setpoint(setpoint: Setpoint, params: DrifterParams | None = None) -> Callable[[float], float]:
    """A setpoint as a function of time [s] -> depth [m], checked against ``params.max_depth``.

    Accepts a number (constant), a callable (checked at every call), or a sequence of
    ``(t_start, depth)`` pairs: a piecewise-constant profile, each depth held from its
    ``t_start`` on (the first ``t_start`` must be 0).
    """
    params = params or DrifterParams()
    if callable(setpoint):
        return lambda t: params.check_setpoint(setpoint(t))
    if isinstance(setpoint, (int, float)):
        value = params.check_setpoint(setpoint)
        return lambda t: value
    steps = [(float(t0), float(r)) for t0, r in setpoint]
    if not steps or steps[0][0] != 0.0:
        raise ValueError("a setpoint profile is a list of (t_start, depth) pairs starting at t=0")
    times = np.array([t0 for t0, _ in steps])
    if np.any(np.diff(times) <= 0):
        raise ValueError("setpoint profile times must be strictly increasing")
    depths = np.array([params.check_setpoint(r) for _, r in steps])
    return lambda t: float(depths[np.searchsorted(times, t, side="right") - 1])


def check_controller(controller: object, dt: float) -> None:
    """``controller`` has what the loop needs and is designed for the loop's ``dt``, else an error."""
    if not isinstance(controller, ControllerLike):
        missing = [n for n in ("reset", "step", "name", "params", "dt") if not hasattr(controller, n)]
        raise TypeError(f"{type(controller).__name__} is not a controller: it lacks {missing} "
                        "(see drifter.controllers.ControllerLike)")
    if not (callable(controller.reset) and callable(controller.step)):
        raise TypeError(f"controller {controller.name!r}: reset and step must be methods")
    if not isinstance(controller.params, DrifterParams):
        raise TypeError(f"controller {controller.name!r}: params must be a DrifterParams")
    cdt = float(controller.dt)
    if not (math.isfinite(cdt) and abs(cdt - dt) <= 1e-9 * dt):
        raise ValueError(f"controller {controller.name!r} is designed for dt = {cdt:g} s but the loop "
                         f"runs at dt = {dt:g} s; make the controller with dt={dt:g}")


def check_start(x0: Sequence[float] | None, params: DrifterParams) -> np.ndarray:
    """The start state as an array, if physical for ``params``; else ``ValueError``."""
    x = np.array([0.0, 0.0, 0.0] if x0 is None else x0, dtype=float)
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be 3 finite numbers [depth m, velocity m/s, actuator unit], got {x0!r}")
    if not 0.0 <= x[0] <= params.max_depth:
        raise ValueError(f"x0 depth must be within [0, max_depth = {params.max_depth:g}] m, got {x[0]!r}")
    u_full = max(abs(params.u_min), abs(params.u_max))
    v_max = MAX_START_SPEED_FACTOR * params.terminal_velocity(u_full)
    if abs(x[1]) > v_max:
        raise ValueError(f"x0 velocity {x[1]!r} m/s is beyond {MAX_START_SPEED_FACTOR:g} x the terminal "
                         f"speed at full actuator ({v_max:.3g} m/s): not a drifter's motion")
    if not params.u_min <= x[2] <= params.u_max:
        raise ValueError(f"x0 actuator {x[2]!r} is outside the end stops [{params.u_min:g}, "
                         f"{params.u_max:g}] unit")
    return x


def check_plant(plant: object) -> None:
    """``plant`` has the plant's step, ``advance(x, u_c, dt, actuator=None, t=0.0)``, else a ``TypeError``.

    Every step of the loop takes the time: the plant's ``advance`` is given the sample's
    start ``t`` [s] as a keyword (a still-water plant may ignore it).
    """
    advance = getattr(plant, "advance", None)
    if not callable(advance):
        raise TypeError(f"{type(plant).__name__} is not a plant: it has no advance(x, u_c, dt, actuator, t)")
    try:
        parameters = inspect.signature(advance).parameters.values()
    except (TypeError, ValueError):
        return  # no signature to read (a builtin): the call itself will tell
    if not any(p.name == "t" or p.kind is p.VAR_KEYWORD for p in parameters):
        raise TypeError(f"{type(plant).__name__}.advance takes no t: a plant's step is "
                        "advance(x, u_c, dt, actuator=None, t=0.0), t [s] the sample's start")


def _check_memory(n: int, columns: int) -> None:
    need = (n + 1) * 8 * columns
    if need > MAX_SERIES_BYTES:
        raise ValueError(f"the run has {n + 1:,} samples, whose series would take {need / 2**30:.3g} GiB "
                         f"(limit {MAX_SERIES_BYTES / 2**30:.3g} GiB, drifter.simulate.MAX_SERIES_BYTES): "
                         "split it into shorter runs or use a longer dt")


def check_series_fits(duration: float, dt: float) -> None:
    """Refuse, before any run, a run of ``duration`` s at ``dt`` s whose series could pass
    :data:`MAX_SERIES_BYTES` (counted with every column a run may record)."""
    widest = STATE_COLUMNS + INTERVAL_COLUMNS + _Sensed.columns + SEA_COLUMNS
    _check_memory(int(round(duration / dt)), len(widest))


class ZeroOrderHold:
    """A plant under the loop's zero-order hold: the state and the devices carried from sample to sample.

    Parameters
    ----------
    plant : Plant
        Any object with the plant's step, ``advance(x, u_c, dt, actuator=None, t=0.0) ->
        StepReport`` (``t`` [s] the sample's start; :func:`check_plant`).
    x : ndarray, shape (3,)
        The start state ``[depth m, velocity m/s, actuator unit]`` (checked by the caller,
        :func:`check_start`), every device stopped.

    Attributes
    ----------
    x : ndarray, shape (3,)
        The state at the current sample.
    """

    def __init__(self, plant: Plant, x: np.ndarray) -> None:
        check_plant(plant)
        self.plant, self.x = plant, x
        self._actuator: ActuatorState | None = None  # the devices at the sample boundary (None: stopped)
        self._active = 0  # last device that ran (+1 valve, -1 pump): a reversal is a switch

    def hold(self, u_c: float, t: float, dt: float) -> tuple[StepReport, int]:
        """Hold the target ``u_c`` [unit] over ``[t, t + dt)`` [s]; the plant's report and the switches.

        A device started in this sample against the one that ran last (in an earlier
        sample) is a reversal too: ``switches`` counts it, the report alone cannot.
        """
        report = self.plant.advance(self.x, u_c, dt, self._actuator, t=t)
        switches = report.switches + (self._active * report.first_mode < 0)
        self._actuator, self._active = report.actuator, report.last_mode or self._active
        self.x = report.x
        return report, switches


class _TrueState:
    """A controller given the true state (the paper's setting)."""

    columns: tuple[str, ...] = ()

    def __init__(self, controller: ControllerLike) -> None:
        self.agent = controller

    def step(self, t: float, x: np.ndarray, r: float, out: dict, k: int, sensed: np.ndarray) -> float:
        return self.agent.step(t, x, r)

    def settings(self) -> dict:
        settings = getattr(self.agent, "settings", None)
        options = settings() if callable(settings) else {"dt": float(self.agent.dt)}
        return {"controller": {"name": self.agent.name, "params": self.agent.params.to_dict(), **options}}


class _Sensed:
    """A pilot given the sensors' readings; readings and estimates are recorded beside the truth."""

    columns = ("depth_reading", "actuator_reading", "est_depth", "est_velocity", "est_actuator",
               "est_neutral")

    def __init__(self, pilot: PilotLike, sensors: Sensors) -> None:
        self.agent, self.sensors = pilot, sensors
        sensors.reset()

    def step(self, t: float, x: np.ndarray, r: float, out: dict, k: int, sensed: np.ndarray) -> float:
        """``sensed`` is the state as the sensors see it: its depth the pressure depth."""
        readings = self.sensors.read(t, sensed)
        u_c = self.agent.step(t, readings.depth, readings.actuator, r)
        d, v, u, neutral = self.agent.estimator.estimate()
        for name, value in zip(self.columns, (readings.depth, readings.actuator, d, v, u, neutral),
                               strict=True):
            out[name][k] = value
        return u_c

    def settings(self) -> dict:
        return {"pilot": {"name": self.agent.name, **self.agent.settings()},
                "params": self.agent.params.to_dict(), "sensors": self.sensors.settings()}


def _stoppable(step: Callable[..., float], finish: Callable[[dict, int], Result]) -> Callable[..., float]:
    """``step`` of what runs on board, its :class:`StopRun` given the run so far (``finish(out, k)``)."""

    @functools.wraps(step)
    def stoppable(t: float, x: np.ndarray, r: float, out: dict, k: int, *more: object) -> float:
        try:
            return step(t, x, r, out, k, *more)
        except StopRun as stop:
            stop.result = finish(out, k)
            raise

    return stoppable


def _stopped(on_board: _TrueState | _Sensed, plant: Plant, dt: float, x0: Sequence[float] | None,
             faults: Sequence[Fault] | None, out: dict, k: int) -> Result:
    """The run stopped at sample ``k``: its first ``k + 1`` rows and their metadata."""
    series = {c: v[:k + 1] for c, v in out.items()}
    meta = _meta(on_board, plant, dt, k, x0, int(np.nansum(series["solver_failures"])))
    if faults:
        meta["faults"] = [fault.settings() for fault in faults]
    return Result(series, meta)


def _on_board(agent: object, sensors: Sensors | None, dt: float) -> _TrueState | _Sensed:
    """What runs on the drifter: a controller on the truth, or a pilot on readings."""
    if isinstance(agent, PilotLike):
        if not (math.isfinite(agent.dt) and abs(agent.dt - dt) <= 1e-9 * dt):
            raise ValueError(f"pilot {agent.name!r} is designed for dt = {agent.dt:g} s but the loop "
                             f"runs at dt = {dt:g} s")
        return _Sensed(agent, sensors if sensors is not None else Sensors.ideal())
    check_controller(agent, dt)
    if sensors is None:
        return _TrueState(agent)
    raw = make_estimator("raw", agent.params, dt=dt)  # a bare controller sees the readings as they are
    return _Sensed(Pilot(agent, raw, agent.params), sensors)


def simulate(
    controller: ControllerLike | PilotLike,
    setpoint: Setpoint,
    duration: float,
    params: DrifterParams | None = None,
    x0: Sequence[float] | None = None,
    dt: float = 1.0,
    plant: Plant | str | None = None,
    progress: Progress | None = None,
    sensors: Sensors | None = None,
    sea: Sea | None = None,
    faults: Sequence[Fault] | None = None,
) -> Result:
    """Run the closed loop for ``duration`` s from ``x0`` under a zero-order hold.

    Parameters
    ----------
    controller : ControllerLike or PilotLike
        A controller (``reset()``, ``step(t, x, r) -> u_c``, ``name``, ``params``, ``dt``),
        given the true state; or a pilot (:func:`drifter.make_pilot`: ``step(t,
        depth_reading, actuator_reading, r) -> u_c`` and an ``estimator``), given the
        sensors' readings. Its ``dt`` must be the loop's; it is reset first.
    setpoint : float, callable or sequence of (t_start, depth)
        Depth setpoint [m], see :func:`as_setpoint`.
    duration : float
        Simulated time [s]; ``round(duration / dt)`` samples.
    params : DrifterParams, optional
        The plant's truth (paper values by default). Ignored when ``plant`` is an object.
    x0 : sequence of 3 floats, optional
        Initial ``[depth m, velocity m/s, actuator unit]``; default at rest at the
        surface with the actuator at 0, ``[0, 0, 0]``.
    dt : float
        Sample time [s].
    plant : Plant or str, optional
        A plant object, or a name for :func:`drifter.plant.make_plant` (default "exact").
    progress : Progress, optional
        Told of the samples done.
    sensors : Sensors, optional
        What the drifter measures (:class:`drifter.sensors.Sensors`); a pilot without
        them reads the truth, a bare controller with them sees the raw readings (a
        finite-difference velocity, the ``"raw"`` estimator). The Result then holds the
        readings (``depth_reading``, ``actuator_reading``) and the estimates
        (``est_depth``, ``est_velocity``, ``est_actuator``, ``est_neutral``) beside the truth.
    sea : Sea, optional
        The water the drifter moves in (:class:`drifter.sea.Sea`: water motion,
        stratification); default still water of uniform density. The plant must be the
        exact one (a name, or a :class:`~drifter.plant.Plant` built with this sea). The
        Result then also holds :data:`SEA_COLUMNS`; the pressure sensor reads the
        pressure depth ``pressure_depth`` (:meth:`drifter.sea.Sea.pressure_depth`), the
        state keeps the depth below the free surface.
    faults : sequence of Fault, optional
        Faults of the plant and the sensors, each from its onset (:mod:`drifter.safety.faults`;
        plant faults need the exact plant). A pilot whose ``release`` attribute turns true
        drops the drifter's weight (``params.drop_weight``) from that sample on.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"sample time dt must be a positive finite number, got {dt!r}")
    if not (math.isfinite(duration) and duration >= dt):
        raise ValueError(f"duration must be finite and >= dt ({dt} s), got {duration!r}")
    if plant is None or isinstance(plant, str):
        plant = make_plant(plant or "exact", params if params is not None else DrifterParams(), sea=sea)
    elif sea is not None and not sea.still and getattr(plant, "sea", None) is not sea:
        raise ValueError("a plant object given with a sea must be built with that sea "
                         "(Plant(params, sea=sea)); or give the plant by name")
    plant, sensors = attach(plant, sensors, faults, controller)
    on_board = _on_board(controller, sensors, dt)
    on_board.step = _stoppable(on_board.step, functools.partial(_stopped, on_board, plant, dt, x0, faults))
    moving = getattr(plant, "sea", None)
    truth = plant.params
    x = check_start(x0, truth)
    reference = as_setpoint(setpoint, truth)
    n = int(round(duration / dt))
    columns = STATE_COLUMNS + INTERVAL_COLUMNS + on_board.columns + (SEA_COLUMNS if moving else ())
    _check_memory(n, len(columns))
    out = {c: np.full(n + 1, np.nan) for c in columns}
    agent = on_board.agent
    agent.reset()
    held = ZeroOrderHold(plant, x)
    failures = 0
    every = max(1, n // 100)
    for k in range(n + 1):
        t = k * dt
        r = reference(t)
        out["t"][k], out["setpoint"][k] = t, r
        out["depth"][k], out["velocity"][k], out["actuator"][k] = x
        sensed = x
        if moving:
            out["water_velocity"][k] = moving.velocity(t, x[0])
            out["heave"][k] = moving.heave(t, x[0])
            out["water_density"][k] = moving.density(t, x[0])
            out["pressure_depth"][k] = pressure = moving.pressure_depth(t, x[0])
            if pressure != x[0]:  # the pressure sensor reads the pressure, not the depth
                sensed = np.array([pressure, x[1], x[2]])
        if k == n:
            break
        u_c = on_board.step(t, x, r, out, k, sensed)
        now = getattr(agent, "solver_failures", 0)
        step_report, switches = held.hold(u_c, t, dt)
        out["u_c"][k] = u_c
        out["pump_time"][k] = step_report.pump_time
        out["valve_time"][k] = step_report.valve_time
        out["travel"][k] = step_report.travel
        out["switches"][k] = switches
        out["starts"][k] = step_report.starts
        out["mode"][k] = step_report.last_mode
        out["solver_failures"][k] = now - failures
        failures = now
        x = held.x
        if k % every == 0:
            report(progress, "simulate", k, n)
    report(progress, "simulate", n, n)
    meta = _meta(on_board, plant, dt, n, x0, failures)
    if faults:
        meta["faults"] = [fault.settings() for fault in faults]
    return Result(out, meta)


def _meta(on_board: _TrueState | _Sensed, plant: Plant, dt: float, n: int, x0: Sequence[float] | None,
          failures: int) -> dict:
    return {
        "drifter_version": __version__,
        "dt": dt,
        "duration": n * dt,
        "x0": None if x0 is None else [float(v) for v in x0],
        "solver_failures": int(failures),
        "plant": {"name": plant.name, "params": plant.params.to_dict()},
        **({"sea": plant.sea.to_dict()} if getattr(plant, "sea", None) else {}),
        **on_board.settings(),
    }
