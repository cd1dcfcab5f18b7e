"""The safety supervisor: a pilot around any pilot that keeps the drifter out of harm.

:func:`make_supervisor` wraps a pilot (``reset()``, ``step(t, depth_reading,
actuator_reading, r) -> u_c``) and is one itself. Each step it screens the readings,
steps the pilot (always, so its estimator keeps time; a pilot that raises or gives no
finite target is an ascent, and the safe actions never depend on it), then checks its
rules and sends either the pilot's target or its own safe action. Every decision is an
:class:`Event` (time, rule, action, reason) in :attr:`Supervisor.events`; its
:meth:`~Supervisor.settings` carry the limits and the events, so
:func:`drifter.simulate` records both in ``Result.meta["pilot"]``.

Safe actions, in order of severity (a decision never steps down, but for a hold that
ends when the data return):

- ``reject``: the depth reading is dropped (the pilot predicts through it);
- ``hold``: the actuator to the estimated neutral point, kept for the hold (the pilot's
  estimator's, within the end stops; if it has none, the drifter's known neutral point
  ``params.neutral_point`` at the last valid depth): the drifter coasts to a stop where
  it is, where the last target may have been sinking or rising it;
- ``ascend``: the pump at full rate to the rising end stop ``u_min``, for good;
- ``release``: ascend and drop the weight (:attr:`Supervisor.release` turns true); on
  a drifter without one (``params.drop_weight == 0``) it is an ascent.

Rules (thresholds are :class:`SupervisorLimits`, defaults in brackets; depth readings
are the screened ones):

- **range**: a depth reading outside the physical range ``[min_reading, max_reading]``
  [-10 m, twice the rated depth], or an actuator reading farther beyond an end stop than
  ``actuator_slack`` [0.1] of the actuator's travel, is rejected before anything sees it
  (no drifter is there, no bladder goes there: a corrupt reading), noted once for each
  run of them.
- **outlier**: a reading farther from the last valid one than ``outlier`` [1 m] plus the
  fastest the drifter can move in the time between (its terminal speed under the whole
  actuator range and the drop weight: 0.65 m/s for the paper's drifter with a 5 N
  weight) is rejected, unless ``outlier_count`` [5] in a row were (a real jump: accepted).
- **stuck sensor**: readings that repeat exactly for ``stuck_time`` [60 s] are no data
  (a live pressure sensor always shows noise); not while ascending at the surface.
- **pilot**: the pilot raises, or gives a target that is not a finite number: ascend.
- **data loss**: no valid depth reading for ``data_loss`` [5 s]: hold; for
  ``data_loss_ascend`` [30 s]: ascend. The hold ends when a reading returns.
- **envelope**: readings beyond ``depth_limit`` [95 % of the rated depth] for
  ``depth_limit_time`` [3 s]: ascend; a reading beyond the rated depth itself
  (``params.max_depth``): release.
- **actuator**: over the last ``actuator_window`` [10 s], the flow reading departs from
  the actuator law (:func:`drifter.physics.actuator_move` from the last reading under the
  target sent) by more than ``actuator_tolerance`` [10 units] and ``actuator_fraction``
  [0.6] of the commanded travel, in sum: a commanded move and no flow, or flow
  uncommanded. Heavier than commanded (the pump not delivering, or oil flowing back):
  release, the pump cannot be trusted to lift; lighter (the valve not opening): ascend.
- **mission**: ``mission_time`` [86,400 s] after the first step: ascend.
- **ascent**: while ascending, every ``ascent_time`` [180 s] the drifter must have risen
  ``ascent_rise`` [1 m] or be at the surface (shallower than ``surface_depth``
  [0.5 m]); else, or with no depth reading to tell: release.

:meth:`Supervisor.watch` checks the time rules (data loss, mission) between samples,
for a runtime whose link is down.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, ClassVar

from drifter.options import Options
from drifter.params import DrifterParams
from drifter.physics import actuator_move
from drifter.pilot import PilotLike

__all__ = ["MODES", "Event", "Supervisor", "SupervisorLimits", "envelope", "make_supervisor", "reading_range"]

PILOT, HOLD, ASCEND, RELEASE = "pilot", "hold", "ascend", "release"
MODES = (PILOT, HOLD, ASCEND, RELEASE)  # in order of severity


@dataclass(frozen=True)
class SupervisorLimits(Options):
    """The supervisor's thresholds (see the module docstring for each rule).

    Attributes
    ----------
    depth_limit : float or None
        Envelope depth [m]; None: 95 % of the rated depth.
    depth_limit_time : float
        Time [s] beyond ``depth_limit`` before the ascent.
    data_loss, data_loss_ascend : float
        Time [s] without a valid depth reading before a hold, before an ascent.
    stuck_time : float
        Time [s] of exactly repeated depth readings that makes them no data.
    outlier : float
        Largest jump [m] of a reading beyond what the drifter's motion explains.
    outlier_count : int
        Rejections in a row after which a reading is accepted.
    actuator_window : float
        Window [s] of the actuator check.
    actuator_tolerance : float
        Smallest summed departure [unit] from the actuator law that is a fault.
    actuator_fraction : float
        Smallest summed departure as a fraction of the commanded travel.
    mission_time : float
        Mission duration [s] before the ascent.
    ascent_time, ascent_rise : float
        The ascent's check period [s] and the least rise [m] in it.
    surface_depth : float
        Depth [m] above which the drifter counts as surfaced.
    min_reading : float
        Shallowest depth reading [m] that can be (above the surface: negative).
    max_reading : float or None
        Deepest depth reading [m] that can be; None: twice the rated depth.
    actuator_slack : float
        How far an actuator reading may pass an end stop (flow-sensor drift), as a
        fraction of the travel ``u_max - u_min``.
    """

    kind: ClassVar[str] = "supervisor"
    depth_limit: float | None = None
    depth_limit_time: float = 3.0
    data_loss: float = 5.0
    data_loss_ascend: float = 30.0
    stuck_time: float = 60.0
    outlier: float = 1.0
    outlier_count: int = 5
    actuator_window: float = 10.0
    actuator_tolerance: float = 10.0
    actuator_fraction: float = 0.6
    mission_time: float = 86400.0
    ascent_time: float = 180.0
    ascent_rise: float = 1.0
    surface_depth: float = 0.5
    min_reading: float = -10.0
    max_reading: float | None = None
    actuator_slack: float = 0.1

    def validate(self) -> None:
        self.check_positive("data_loss", "data_loss_ascend", "stuck_time", "outlier", "actuator_window",
                            "actuator_tolerance", "actuator_fraction", "mission_time", "ascent_time",
                            "ascent_rise", "surface_depth")
        self.check_positive("depth_limit_time", "actuator_slack", allow_zero=True)
        if self.depth_limit is not None:
            self.check_positive("depth_limit")
        if not math.isfinite(self.min_reading):
            raise ValueError(f"option 'min_reading' must be finite, got {self.min_reading!r}")
        if self.max_reading is not None:
            self.check_positive("max_reading")
        if self.outlier_count < 1:
            raise ValueError(f"option 'outlier_count' must be >= 1, got {self.outlier_count!r}")
        if self.data_loss_ascend < self.data_loss:
            raise ValueError("option 'data_loss_ascend' must be >= 'data_loss' (the hold comes first)")


@dataclass(frozen=True)
class Event:
    """One decision: at ``t`` [s] the ``rule`` took the ``action``, for the ``reason``."""

    t: float
    rule: str
    action: str
    reason: str


class Supervisor:
    """A pilot that wraps a pilot with the safety rules (see the module docstring).

    Parameters
    ----------
    pilot : PilotLike
    params : DrifterParams
        The drifter as it is known: rated depth, end stops, rates, drop weight.
    limits : SupervisorLimits

    Attributes
    ----------
    mode : str
        ``"pilot"``, ``"hold"``, ``"ascend"`` or ``"release"``.
    release : bool
        True once the weight is to be dropped (the drifter's release line).
    events : list of Event
    """

    def __init__(self, pilot: PilotLike, params: DrifterParams, limits: SupervisorLimits) -> None:
        self.pilot, self.params, self.limits = pilot, params, limits
        self.name = f"{pilot.name}+supervisor"
        self.dt = pilot.dt
        self.estimator = pilot.estimator
        self.depth_limit = envelope(params, limits)
        self.max_reading = reading_range(params, limits)
        slack = limits.actuator_slack * (params.u_max - params.u_min)
        self.actuator_range = (params.u_min - slack, params.u_max + slack)  # [unit]
        # The fastest the drifter can move [m/s]: terminal speed under the whole actuator range
        # and the drop weight (a bound, whatever the neutral point).
        force = params.k_uF * (params.u_max - params.u_min) + params.drop_weight
        self._v_max = math.sqrt(force / params.k)
        self.reset()

    @property
    def solver_failures(self) -> int:
        return getattr(self.pilot, "solver_failures", 0)

    def reset(self) -> None:
        self.pilot.reset()
        self.mode = PILOT
        self.release = False
        self.events: list[Event] = []
        self._start: float | None = None
        self._t: float | None = None
        self._valid_t: float | None = None  # time of the last valid depth reading
        self._valid_depth = math.nan
        self._same_since: float | None = None  # since when the raw reading repeats exactly
        self._raw = math.nan
        self._stuck = False
        self._outside: set[str] = set()  # the readings in a run out of their physical range
        self._hold: float | None = None  # the hold's target
        self._outliers = 0
        self._deep_since: float | None = None
        self._sent: float | None = None  # the last target sent
        self._actuator = math.nan  # the last finite actuator reading
        self._window: deque[tuple[float, float]] = deque()  # (departure, commanded travel)
        self._ascent: tuple[float, float] | None = None  # (check start, depth then)

    # -- the pilot interface ---------------------------------------------------------------

    def step(self, t: float, depth: float, actuator: float, r: float) -> float:
        """The actuator target [unit] for the readings at ``t`` [s] and setpoint ``r`` [m]."""
        t, depth, actuator = float(t), float(depth), float(actuator)
        if self._start is None:
            self._start = self._valid_t = t
        depth = self._screen(t, depth)
        actuator = self._screen_actuator(t, actuator)
        u_pilot = self._step_pilot(t, depth, actuator, r)
        self._check_actuator(t, actuator)
        self._check_depth(t, depth)
        self.watch(t)
        self._check_ascent(t)
        u_c = self._command(u_pilot)
        self._sent, self._t = u_c, t
        return u_c

    def watch(self, t: float) -> list[Event]:
        """The time rules at ``t`` [s] with or without a sample (data loss, mission); the new events."""
        if self._start is None:
            return []
        before = len(self.events)
        o = self.limits
        gap = t - self._valid_t
        if gap >= o.data_loss_ascend:
            self._act(t, "data-loss", ASCEND, f"no valid depth reading for {gap:.3g} s "
                      f"(limit {o.data_loss_ascend:g} s)")
        elif gap >= o.data_loss and self.mode == PILOT:
            self._act(t, "data-loss", HOLD, f"no valid depth reading for {gap:.3g} s "
                      f"(limit {o.data_loss:g} s)")
        if t - self._start >= o.mission_time:
            self._act(t, "mission", ASCEND, f"mission time {o.mission_time:g} s is over")
        return self.events[before:]

    def settings(self) -> dict[str, Any]:
        """The limits (resolved), the events, and the pilot's settings."""
        limits = {**self.limits.to_dict(), "depth_limit": self.depth_limit, "max_reading": self.max_reading}
        pilot = getattr(self.pilot, "settings", dict)()
        return {**pilot, "supervisor": limits,
                "events": [dataclasses.asdict(e) for e in self.events]}

    # -- rules -------------------------------------------------------------------------------

    def _step_pilot(self, t: float, depth: float, actuator: float, r: float) -> float:
        """The pilot's target [unit]; NaN, and an ascent, if it raises or gives no finite number."""
        try:
            u = float(self.pilot.step(t, depth, actuator, r))
        except Exception as exc:  # any failure of the pilot: the ascent needs none of it
            self._act(t, "pilot", ASCEND, f"the pilot failed: {type(exc).__name__}: {exc}")
            return math.nan
        if not math.isfinite(u):
            self._act(t, "pilot", ASCEND, f"the pilot gave no target ({u!r})")
        return u

    def _screen(self, t: float, depth: float) -> float:
        """The reading if valid, else NaN (out of range, stuck, outlier); tracks the last valid one."""
        if not math.isfinite(depth):
            return math.nan
        if not self._in_range(t, "depth", depth, self.limits.min_reading, self.max_reading, "m"):
            return math.nan
        if depth != self._raw:
            self._raw, self._same_since, self._stuck = depth, t, False
        if self._is_stuck(t, depth):
            return math.nan
        if self._is_outlier(t, depth):
            return math.nan
        self._valid_t, self._valid_depth = t, depth
        return depth

    def _screen_actuator(self, t: float, actuator: float) -> float:
        """The actuator reading if within its physical range, else NaN (no reading)."""
        low, high = self.actuator_range
        if math.isfinite(actuator) and not self._in_range(t, "actuator", actuator, low, high, "units"):
            return math.nan
        return actuator

    def _in_range(self, t: float, what: str, value: float, low: float, high: float, unit: str) -> bool:
        """Whether the ``what`` reading lies in ``[low, high]``; the first of a run outside is an event."""
        inside = low <= value <= high
        if not inside and what not in self._outside:
            self._log(t, "range", "reject", f"{what} reading {value:g} {unit} outside the physical range "
                      f"[{low:g}, {high:g}] {unit}: no data")
        (self._outside.discard if inside else self._outside.add)(what)
        return inside

    def _is_stuck(self, t: float, depth: float) -> bool:
        o = self.limits
        resting = self.mode in (ASCEND, RELEASE) and depth <= o.surface_depth
        if resting or t - self._same_since < o.stuck_time:
            return False
        if not self._stuck:
            self._stuck = True
            self._valid_t = min(self._valid_t, self._same_since)  # none of them was valid
            self._log(t, "stuck-sensor", "reject", f"depth reading {depth:g} m repeated exactly for "
                      f"{t - self._same_since:.3g} s (limit {o.stuck_time:g} s)")
        return True

    def _is_outlier(self, t: float, depth: float) -> bool:
        """Farther from the last valid reading than ``outlier`` plus the fastest motion since."""
        o = self.limits
        if not math.isfinite(self._valid_depth):
            return False
        reach = o.outlier + self._v_max * (t - self._valid_t)
        if abs(depth - self._valid_depth) <= reach:
            self._outliers = 0
            return False
        if self._outliers >= o.outlier_count:
            self._log(t, "outlier", "accept", f"{self._outliers} readings in a row out of reach: "
                      f"a real change, {depth:g} m accepted")
            self._outliers = 0
            return False
        self._outliers += 1
        jump = abs(depth - self._valid_depth)
        self._log(t, "outlier", "reject", f"depth reading {depth:g} m is {jump:.3g} m from the last "
                  f"valid {self._valid_depth:g} m (reach {reach:.3g} m)")
        return True

    def _check_depth(self, t: float, depth: float) -> None:
        """The data-loss hold's end and the envelope, on a screened reading (NaN: none)."""
        o = self.limits
        if math.isnan(depth):
            return
        if self.mode == HOLD:
            self._log(t, "data-loss", "resume", f"a valid depth reading again ({depth:g} m)")
            self.mode = PILOT
        if depth > self.params.max_depth:
            self._act(t, "envelope", RELEASE, f"depth reading {depth:g} m beyond the rated depth "
                      f"{self.params.max_depth:g} m")
        if depth <= self.depth_limit:
            self._deep_since = None
            return
        self._deep_since = t if self._deep_since is None else self._deep_since
        if t - self._deep_since >= o.depth_limit_time:
            self._act(t, "envelope", ASCEND, f"depth reading {depth:g} m beyond the limit "
                      f"{self.depth_limit:g} m for {t - self._deep_since:.3g} s")

    def _check_actuator(self, t: float, actuator: float) -> None:
        """The flow reading against the actuator law under the last target sent."""
        if not math.isfinite(actuator):
            return
        p, o = self.params, self.limits
        if self._sent is not None and math.isfinite(self._actuator):
            depth = self._valid_depth if math.isfinite(self._valid_depth) else 0.0
            target = min(max(self._sent, p.u_min), p.u_max)
            expected, _ = actuator_move(self._actuator, target, t - self._t, p.valve_rate(depth), p.k_p,
                                        p.valve_min_on, p.pump_min_on)
            self._window.append((actuator - expected, abs(expected - self._actuator)))
            while len(self._window) * self.dt > o.actuator_window + 1e-9:
                self._window.popleft()
            departure = sum(m for m, _ in self._window)
            commanded = sum(c for _, c in self._window)
            if abs(departure) > max(o.actuator_tolerance, o.actuator_fraction * commanded):
                self._actuator_fault(t, departure, commanded)
        self._actuator = actuator

    def _actuator_fault(self, t: float, departure: float, commanded: float) -> None:
        window = self.limits.actuator_window
        if departure > 0.0:
            action, what = RELEASE, "heavier than commanded (the pump not delivering or oil flowing back)"
        else:
            action, what = ASCEND, "lighter than commanded (the valve not opening)"
        self._act(t, "actuator", action, f"flow reading {departure:+.3g} units off the actuator law over "
                  f"{window:g} s ({commanded:.3g} units commanded): {what}")
        self._window.clear()

    def _check_ascent(self, t: float) -> None:
        if self.mode != ASCEND:
            return
        o = self.limits
        if self._ascent is None:
            self._ascent = (t, self._valid_depth if self._valid_t == t else math.nan)
            return
        since, depth0 = self._ascent
        if t - since < o.ascent_time:
            return
        fresh = self._valid_t is not None and self._valid_t > since
        depth = self._valid_depth if fresh else math.nan
        if fresh and (depth <= o.surface_depth or math.isnan(depth0)):
            self._ascent = (t, depth)  # surfaced, or the first reading of the ascent
        elif not fresh:
            self._act(t, "ascent", RELEASE, f"no depth reading for {t - since:.3g} s of ascent to confirm it")
        elif not depth <= depth0 - o.ascent_rise:
            self._act(t, "ascent", RELEASE, f"rose from {depth0:.3g} m to {depth:.3g} m in {t - since:.3g} s "
                      f"(at least {o.ascent_rise:g} m expected)")
        else:
            self._ascent = (t, depth)

    # -- actions -------------------------------------------------------------------------------

    def _act(self, t: float, rule: str, action: str, reason: str) -> None:
        """Escalate to ``action`` (never step down); log it if it changes the mode."""
        if MODES.index(action) <= MODES.index(self.mode):
            return
        if action == RELEASE and self.params.drop_weight <= 0.0:
            if self.mode == ASCEND:
                return
            action, reason = ASCEND, reason + "; no drop weight fitted: ascend"
        self.mode = action
        self.release = action == RELEASE
        if action == RELEASE:
            self._ascent = None
        if action == HOLD:
            self._hold = self._neutral()
        self._log(t, rule, action, reason)

    def _neutral(self) -> float:
        """The estimated neutral point [unit] within the end stops (the hold's target).

        The pilot's estimator's, if it has one; else the drifter's known neutral point at
        the last valid depth (at the surface if none was).
        """
        p = self.params
        neutral = float(self.estimator.estimate()[3])
        if not math.isfinite(neutral):
            depth = self._valid_depth if math.isfinite(self._valid_depth) else 0.0
            neutral = p.neutral_point(depth)
        return min(max(neutral, p.u_min), p.u_max)

    def _log(self, t: float, rule: str, action: str, reason: str) -> None:
        self.events.append(Event(t, rule, action, reason))

    def _command(self, u_pilot: float) -> float:
        if self.mode == PILOT:
            return u_pilot
        if self.mode == HOLD:
            return self._hold
        return self.params.u_min


def envelope(params: DrifterParams, limits: SupervisorLimits) -> float:
    """The envelope's depth [m]: ``limits.depth_limit``, by default 95 % of the rated depth."""
    limit = limits.depth_limit if limits.depth_limit is not None else 0.95 * params.max_depth
    if not limit <= params.max_depth:
        raise ValueError(f"depth_limit {limit:g} m is beyond the rated depth {params.max_depth:g} m")
    return limit


def reading_range(params: DrifterParams, limits: SupervisorLimits) -> float:
    """The deepest depth reading [m] that can be: ``limits.max_reading``, by default twice the rated depth."""
    deepest = limits.max_reading if limits.max_reading is not None else 2.0 * params.max_depth
    if not deepest >= params.max_depth:
        raise ValueError(f"max_reading {deepest:g} m is shallower than the rated depth "
                         f"{params.max_depth:g} m: the envelope's readings would be refused")
    if not limits.min_reading < 0.0:
        raise ValueError(f"min_reading {limits.min_reading:g} m must be above the surface (< 0 m): "
                         "readings at the surface would be refused")
    return deepest


def make_supervisor(pilot: PilotLike, params: DrifterParams | None = None, **limits: Any) -> Supervisor:
    """``pilot`` under the safety rules, with ``limits`` of :class:`SupervisorLimits` over the defaults.

    ``params`` is the drifter as it is known (default: the pilot's ``params``, else the
    paper's): its rated depth, end stops, device rates and drop weight.
    """
    if not isinstance(pilot, PilotLike):
        raise TypeError(f"{type(pilot).__name__} is not a pilot (see drifter.pilot.PilotLike)")
    if "dt" in limits:
        raise ValueError("the supervisor runs at its pilot's dt; 'dt' is not a limit")
    params = params if params is not None else getattr(pilot, "params", DrifterParams())
    options = SupervisorLimits.from_mapping("supervisor", {**limits, "dt": pilot.dt})
    return Supervisor(pilot, params, options)
