"""The hold planner: moves planned against the forecast, so that a hold costs few starts.

A drifter pays for every pump or valve start (energy, wear), and a device that is started
runs at least its minimum on-time. The planner holds the depth within a band ``r +- band``
with as few starts as the band allows:

- **Safe moves.** Every move is at least ``pulse_factor`` times the device's documented
  minimum pulse (its minimum on-time at full rate: ``k_p pump_min_on`` for the pump,
  ``f(d) valve_min_on`` for the valve) and at least ``smallest_move``: such a move ends
  exactly on its target even when the true on-time is longer than documented, so the
  actuator is known exactly and the estimator's model of it stays right.
- **Holding repeats the previous command**: each sample the planner forecasts how long the
  actuator left as it is keeps the drifter inside the band (its *hold*, below); it plans
  only when that is less than ``replan`` s, and it moves only when the best plan's hold in
  its worst case beats leaving the actuator as it is by more than ``gain`` s. ``replan``
  follows the device: a kick that turns the drifter within a sample is made near the
  band's edge (see :class:`PlannerOptions`). A move takes tens of seconds to show in the
  depth, so a drifter just turned back toward the band is not moved again, and estimate
  noise alone starts nothing.
- **A forecast's hold** is its time inside the band until it is lost: past ``excursion``
  bands once inside, beyond the release before (a drifter outside the band coming back),
  or outside the band for more than ``recover`` s. In moving water a fixed actuator holds
  only for a while; a hold that ends at its first loss prefers the move that keeps the
  drifter inside the longest over one that swings it across the band and back.
- **One plan per action**: candidates are single moves and pulses (a move now and one
  back at the next sample, which is how a small net change is made of two safe moves:
  in still water a slow limit cycle, the drifter held slightly heavy, kicked up by one
  pump pulse at the band's lower edge and returned by the valve, its apex at the upper
  edge). Each is forecast ``horizon`` s ahead on the estimator's model (its neutral
  point, its slope with depth, the water's forecast velocity and push) at the neutral point's
  estimate and at one standard deviation of the net actuator either side (for a pulse's
  return, of the neutral point alone: the return ends on its target); the plan kept is the
  one with the longest hold per start in the worst of the three. The settings are a grid
  half again apart, fine near the neutral point where still water's pulses return; in
  moving water, whose push takes the setting units from it, the search is made again on a
  finer grid around the best plan's setting (:meth:`HoldPlanner._refine`).
- **Random water** (turbulence: an estimator that carries a random part of the water's
  velocity, :meth:`drifter.estimators.Estimator.random_water`): no forecast holds long, so
  a forecast is inside the band only while its error and the std of the depth the water's
  unforecast motion moves the drifter by (:func:`random_spread`) are, together; the band is
  ``random_band``, the hold's first plan must hold at most a quarter of the time that std
  alone takes to fill it, the capture and release speeds are raised by one and two stds of
  the water's velocity (the water carries the drifter at about that speed), and the capture
  waits for a net actuator known to ``RANDOM_STD_FACTOR`` times ``capture_std``.
- **A budget the user sets.** Without one (the default) the band is ``band``, by default
  :func:`default_band`: what the device's smallest kick needs for about 30 starts an hour,
  and while the forecast carries moving water ``MOVING_BAND`` (3 cm, ``moving_band``): its
  push moves the setting all the time, and a wider band buys fewer starts there. With
  ``starts_per_hour`` set, a factor on the water's band adapts on line to the rate of the
  hold's last ``count`` starts and the time since the last of them (the starts of its first
  ``settle`` s, the arrival, not counted), a little at each sample, the band kept within
  ``[band_min, band_max]``: a busy hold widens its band, a quiet one narrows it, as tight as
  the budget allows.

The pilot (:class:`drifter.pilot.Pilot`) hands over to the planner once a dive has
arrived (within ``capture`` bands, slower than ``capture_speed``) and back to its
controller when the depth error exceeds ``release`` bands (and ``release_min``), the
speed exceeds ``release_speed``, or the setpoint changes.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drifter.options import OptionSet
from drifter.params import DrifterParams

__all__ = ["BAND_RANGE", "CAPTURE_KICKS", "CYCLE", "MOVING_BAND", "RANDOM_STD_FACTOR", "RELEASE_KICKS",
           "REPLAN_RANGE", "REPLAN_SHARE", "SPEEDS", "Forecast", "HoldPlanner", "PlannerOptions",
           "default_band", "default_replan", "default_speeds", "random_spread", "safe_move"]


@dataclass(frozen=True)
class PlannerOptions(OptionSet):
    """Options of :class:`HoldPlanner`.

    Attributes
    ----------
    band : float or None
        Half-width of the band [m] in still water (a budget scales it); ``None``: the band
        the device's smallest kick needs for about 30 starts an hour, ``CYCLE`` times the
        velocity kick of the smallest pulse (a pump pulse of the smallest safe move held
        for a sample, ``k_uF / m`` times that move times ``dt``), within ``BAND_RANGE``:
        25 mm for a drifter whose pump runs at least 0.2 s, the floor for an ideal one.
    band_min, band_max : float
        Range of the adapted half-width [m] (a water whose own band is wider keeps it as its
        upper end).
    moving_band : float or None
        Half-width [m] of the band while the estimator forecasts moving water (a water
        velocity, its rate or a push now: an EKF that carries the water's motion, or a bank
        of them whose leader does). ``None``: ``band`` where it is given, otherwise the
        default band or ``MOVING_BAND`` (3 cm), the larger. The push moves the actuator's
        setting all the time, a start for each move, and a wider band than still water's
        holds with fewer of them. Under a budget (``starts_per_hour``) the adapted factor
        multiplies it as it does the other waters' bands.
    random_band : float
        Half-width [m] of the band in random water (see the module docstring). A drifter
        can only follow turbulence's random push as it is estimated, a move per unit or two of
        it, and each sample's unforecast motion grows as ``tau^(3/2)``: a band of 25 cm held
        2 cm/s turbulence of 120 s to a p95 of 0.15-0.18 m at 210-233 starts an hour, one of
        10 cm did not hold at all (docs/sea.md).
    starts_per_hour : float or None
        Budget of starts per hour of hold; ``None``: the band stays ``band``.
    pulse_factor : float
        Smallest move, in documented minimum pulses of the device that makes it.
    smallest_move : float
        Smallest move [unit] whatever the device (an ideal one has no minimum pulse).
    horizon : float
        Forecast horizon of a plan [s].
    replan : float or None
        The planner plans when the actuator left as it is holds the band for less than
        this [s] (a forecast's hold: see the module docstring). ``None``: the time the
        smallest kick's velocity takes to cross ``1 / REPLAN_SHARE`` of the initial band,
        within ``REPLAN_RANGE`` (:func:`default_replan`): a device whose smallest kick
        turns the drifter within a sample moves at the band's edge, so the whole band is
        used; one with small moves only (an ideal actuator) plans well ahead.
    gain : float
        A move is made only when its worst-case hold beats that of leaving the actuator
        as it is by more than this [s].
    excursion : float
        A forecast that has entered the band holds until it goes past this many bands.
    recover : float
        A forecast holds while outside the band for at most this long [s].
    capture, capture_std : float
        The hold begins within ``capture`` bands of the setpoint at a speed below
        ``capture_speed``, once the net actuator is known to ``capture_std`` [unit]
        (``RANDOM_STD_FACTOR`` times that in random water).
    capture_speed : float or None
        [m/s]; ``None``: ``CAPTURE_KICKS`` times the smallest kick's velocity, at least
        5 mm/s (:func:`default_speeds`).
    min_hold : float
        A hold begins only with a plan that holds the band this long [s] in its nominal
        forecast (until then the controller acts).
    release, release_min : float
        The hold ends beyond ``release`` bands and ``release_min`` [m] of the setpoint.
    release_speed : float or None
        The hold also ends above this speed [m/s]: a hold is a slow cycle (its kicks are a
        few mm/s), and a drifter swinging faster through a wide band, one move at each
        edge, is braked by the controller instead. ``None``: ``RELEASE_KICKS`` times the
        smallest kick's velocity, at least 1 cm/s (:func:`default_speeds`): a device whose
        smallest pulse alone turns the drifter by several mm/s (a minimum on-time of a second,
        say) swings that fast in its own hold.
    adapt_gain : float
        Over the budget's interval between starts the band's logarithm moves by
        ``adapt_gain / n`` times that of the measured starts rate over the budget (``n``
        the starts measured, at most ``count``): the band adapts at a pace of starts, not
        of seconds, so the loop's gain and lag are the same for any budget.
    count : int
        The starts per hour are measured over the hold's last ``count`` starts (within
        ``window``) and the time since the last of them.
    window : float
        The oldest start [s] the rate counts.
    settle : float
        Time [s] from the hold's beginning whose starts the budget does not count: the
        hold's first minutes are the estimator's learning (the neutral point, the devices'
        true rates and on-times), whose bursts of starts say nothing of the steady rate.
    """

    band: float | None = None
    band_min: float = 0.004
    band_max: float = 0.15
    moving_band: float | None = None
    random_band: float = 0.25
    starts_per_hour: float | None = None
    pulse_factor: float = 1.5
    smallest_move: float = 0.05
    horizon: float = 600.0
    replan: float | None = None
    gain: float = 5.0
    excursion: float = 2.0
    recover: float = 60.0
    capture: float = 2.0
    capture_speed: float | None = None
    capture_std: float = 0.5
    min_hold: float = 20.0
    release: float = 4.0
    release_min: float = 0.1
    release_speed: float | None = None
    adapt_gain: float = 2.0
    count: int = 10
    window: float = 1800.0
    settle: float = 300.0

    def validate(self) -> None:
        self.check_positive("band_min", "band_max", "random_band", "pulse_factor", "horizon", "recover",
                            "capture", "capture_std", "min_hold", "release", "release_min", "window")
        self.check_positive("smallest_move", "adapt_gain", "gain", "settle", allow_zero=True)
        if not (isinstance(self.count, int) and self.count >= _MEASURED):
            raise ValueError(f"hold option 'count' must be an integer >= {_MEASURED}, got {self.count!r}")
        for name in ("replan", "capture_speed", "release_speed"):
            if getattr(self, name) is not None:
                self.check_positive(name)
        if self.excursion < 1.0:
            raise ValueError(f"hold option 'excursion' must be >= 1 band, got {self.excursion!r}")
        for name in ("band", "moving_band"):
            band = getattr(self, name)
            if band is not None and not (math.isfinite(band) and self.band_min <= band <= self.band_max):
                raise ValueError(f"options must satisfy band_min <= {name} <= band_max, got {self.band_min}, "
                                 f"{band}, {self.band_max}")
        if self.starts_per_hour is not None:
            self.check_positive("starts_per_hour")


@dataclass(frozen=True)
class Forecast:
    """What the planner forecasts from: the estimator's state at one sample.

    Attributes
    ----------
    depth, velocity : float
        Estimated depth [m] and velocity [m/s, positive down].
    actuator : float
        Estimated actuator [unit] (absolute).
    neutral : float
        Estimated static neutral point [unit] at ``depth``.
    slope : float
        Its change with depth [unit/m] (trapped air, a compressible hull).
    neutral_std : float
        Standard deviation [unit] of the net actuator ``actuator - neutral``.
    return_std : float
        Standard deviation [unit] of the neutral point alone (with the water's push): the
        forecast's uncertainty for a pulse's return. Its first move may still run (the
        actuator's estimate then has its reading's noise), but the return ends exactly on
        its target, so the actuator's own uncertainty is not the return's.
    water : callable
        ``water(taus) -> (w, dw)``: the water's forecast velocity [m/s] and rate [m/s^2]
        ``taus`` [s] ahead (arrays).
    push : callable
        ``push(taus) -> shift``: the forecast shift of the neutral point [unit] by the
        water's push (array).
    random_std, random_correlation : float
        Std [m/s] and correlation time [s] of the random part of the water's velocity, beyond
        its forecast (:meth:`drifter.estimators.Estimator.random_water`); 0: none.
    """

    depth: float
    velocity: float
    actuator: float
    neutral: float
    slope: float
    neutral_std: float
    water: Any
    push: Any
    return_std: float = math.nan
    random_std: float = 0.0
    random_correlation: float = math.inf


def random_spread(std: float, correlation: float, taus: np.ndarray) -> np.ndarray:
    """Std [m] of the depth that a random water velocity moves a drifter by, ``taus`` [s] ahead,
    beyond its forecast.

    The water's velocity an Ornstein-Uhlenbeck process of std ``std`` [m/s] and correlation
    ``correlation`` [s], known now: its integral's variance is ``2 std^2 c^2 (x - 1 + e^-x -
    (1 - e^-x)^2 / 2)``, ``x = tau / c``; ``std sqrt(2 tau^3 / (3 c))`` while ``tau << c``.
    """
    taus = np.asarray(taus, dtype=float)
    if std <= 0.0:
        return np.zeros_like(taus)
    x = taus / correlation
    decayed = -np.expm1(-x)
    variance = 2.0 * correlation**2 * (x - decayed - 0.5 * decayed**2)
    return std * np.sqrt(np.maximum(variance, 0.0))


def _moving(state: Forecast) -> bool:
    """Whether the forecast carries moving water (a velocity, its rate or a push now)."""
    w, dw = state.water(np.zeros(1))
    return bool(w[0] or dw[0] or state.push(np.zeros(1))[0])


def _centre(state: Forecast) -> float:
    """The neutral point [unit] as the water's push moves it now: the settings' origin."""
    return state.neutral + float(state.push(np.zeros(1))[0])


def safe_move(params: DrifterParams, move: float, depth: float, factor: float, smallest: float) -> float:
    """The smallest move [unit] of the device that makes ``move`` (its sign) at ``depth`` [m]."""
    if move < 0.0:
        pulse = params.k_p * params.pump_min_on
    else:
        pulse = params.valve_rate(max(depth, 0.0)) * params.valve_min_on
    return max(factor * pulse, smallest)


class _Arrays:
    """The forecast's array operations on arrays of plans (reductions as the arrays' methods,
    which skip NumPy's dispatch)."""

    abs, minimum, maximum, where, sign, full = np.abs, np.minimum, np.maximum, np.where, np.sign, np.full
    divide = np.divide
    any, min = np.ndarray.any, np.ndarray.min


class _Floats:
    """The forecast's array operations (:class:`_Arrays`) on one plan's floats: the same IEEE
    operations, so the same numbers."""

    abs, minimum, maximum = abs, min, max

    @staticmethod
    def full(_: int, value: Any) -> Any:
        return value

    @staticmethod
    def where(condition: bool, a: float, b: float) -> float:
        return a if condition else b

    @staticmethod
    def sign(x: float) -> float:
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)

    @staticmethod
    def divide(a: float, b: float) -> float:
        """``a / b`` as IEEE (and NumPy) divides: by zero an infinity, or NaN for 0 / 0."""
        if b != 0.0:
            return a / b
        return math.nan if a == 0.0 or a != a else math.copysign(math.inf, a) * math.copysign(1.0, b)

    @staticmethod
    def any(x: bool) -> bool:
        return bool(x)

    @staticmethod
    def min(x: float) -> float:
        return x


# Net actuator settings [unit] from the neutral point a single move may go to, and kick sizes.
_NET = np.concatenate([-np.geomspace(0.003, 40.0, 24)[::-1], [0.0], np.geomspace(0.003, 40.0, 24)])
# Pulses' kicks in smallest safe moves: a grid of ratio 40^(1/9), its first ten spanning
# _KICK_SPAN; the kicks beyond the span are planned for a device whose span barely moves the
# drifter (HoldPlanner._kick_ceiling).
_KICK_SPAN = 40.0
_KICK_MAX = 20.0  # [unit]: the largest kick, unless two smallest moves are more
_SPAN_GRID = np.geomspace(1.0, _KICK_SPAN, 10)
_KICKS = np.concatenate([_SPAN_GRID, _KICK_SPAN * _SPAN_GRID[1:], _KICK_SPAN**2 * _SPAN_GRID[1:]])
_NOMINAL = 0.1
_TIE = 1e-6  # [s/unit]: between equal plans, the smaller move
_TOP = 96  # plans whose worst case is forecast
_FINE = 16  # settings of the finer grid around the best plan
_MEASURED = 5  # the fewest starts a budget's rate is measured on
# The default band: seconds of the smallest kick's velocity, and its range [m].
CYCLE = 24.0
BAND_RANGE = (0.015, 0.05)
# The default band in moving water [m]: following a push that swings by units every few
# minutes takes a move per unit or so of it; a 3 cm band holds it with fewer (docs/sea.md).
MOVING_BAND = 0.03
# The default look-ahead of a replan: the smallest kick's time across this share of the band, in a range [s].
REPLAN_SHARE = 6.0
REPLAN_RANGE = (2.0, 10.0)
# The default capture and release speeds: the smallest kick's velocity times these, at least SPEEDS [m/s].
CAPTURE_KICKS = 2.0
RELEASE_KICKS = 4.0
SPEEDS = (0.005, 0.01)
# In random water the capture's gate on the net actuator's std is this many times wider: the
# water's velocity and the neutral offset are told apart only over minutes there (a 2 cm/s
# turbulence kept the std at 0.5-0.6 unit for minutes), and the band is ten times wider.
RANDOM_STD_FACTOR = 2.0


def default_band(params: DrifterParams, dt: float, pulse_factor: float = 1.5,
                 smallest: float = 0.05) -> float:
    """The default half-width [m] of the band (see :class:`PlannerOptions` ``band``)."""
    return min(max(CYCLE * _kick(params, dt, pulse_factor, smallest), BAND_RANGE[0]), BAND_RANGE[1])


def default_replan(params: DrifterParams, dt: float, band: float, pulse_factor: float = 1.5,
                   smallest: float = 0.05) -> float:
    """The default ``replan`` [s] for a band of half-width ``band`` [m] (see :class:`PlannerOptions`).

    With the default band of a device with a minimum on-time (``CYCLE`` kicks) it is
    ``CYCLE / REPLAN_SHARE`` = 4 s; an ideal device's kicks are tiny, so it is the range's top.
    """
    kick = _kick(params, dt, pulse_factor, smallest)
    ahead = band / (REPLAN_SHARE * kick) if kick > 0.0 else math.inf  # no kick: no smallest move
    return min(max(ahead, REPLAN_RANGE[0]), REPLAN_RANGE[1])


def default_speeds(params: DrifterParams, dt: float, pulse_factor: float = 1.5,
                   smallest: float = 0.05) -> tuple[float, float]:
    """The default ``(capture_speed, release_speed)`` [m/s] (see :class:`PlannerOptions`):
    5 mm/s and 1 cm/s for the paper's drifter, whose smallest kick is about 1 mm/s."""
    kick = _kick(params, dt, pulse_factor, smallest)
    return max(CAPTURE_KICKS * kick, SPEEDS[0]), max(RELEASE_KICKS * kick, SPEEDS[1])


def _kick(params: DrifterParams, dt: float, pulse_factor: float, smallest: float) -> float:
    """The velocity kick [m/s] of the smallest pulse: a pump pulse of the smallest safe move
    held for a sample."""
    return params.k_uF / params.m * safe_move(params, -1.0, 0.0, pulse_factor, smallest) * dt


class HoldPlanner:
    """Holds a depth with few starts (see the module docstring).

    Parameters
    ----------
    params : DrifterParams
        The drifter as the pilot knows it (device rates, minimum on-times, end stops).
    dt : float
        Sample time [s].
    **options
        Of :class:`PlannerOptions`.

    Attributes
    ----------
    band : float
        The current half-width [m] (the last sample's: ``moving_band`` while the water moved,
        ``random_band`` in random water).
    moving_band : float
        The effective ``moving_band`` [m].
    replan : float
        The effective ``replan`` [s] (:func:`default_replan` unless given).
    capture_speed, release_speed : float
        The effective speeds [m/s] (:func:`default_speeds` unless given).
    engaged : bool
        True while the planner holds.
    """

    def __init__(self, params: DrifterParams, dt: float, **options: Any) -> None:
        self.params, self.dt = params, float(dt)
        self.options = PlannerOptions.from_mapping("hold", options)
        self._spread_of: dict[tuple[float, float, int], list[float]] = {}  # by (std, correlation, steps)
        self.reset()

    def reset(self) -> None:
        o = self.options
        self.band = o.band if o.band is not None else default_band(self.params, self.dt, o.pulse_factor,
                                                                   o.smallest_move)
        self.moving_band = (o.moving_band if o.moving_band is not None
                            else o.band if o.band is not None else max(self.band, MOVING_BAND))
        self._still_band = self.band
        self._scale = 1.0  # a budget's factor on the water's band
        self.replan = o.replan if o.replan is not None else default_replan(
            self.params, self.dt, self.band, o.pulse_factor, o.smallest_move)
        capture, release = default_speeds(self.params, self.dt, o.pulse_factor, o.smallest_move)
        self.capture_speed = o.capture_speed if o.capture_speed is not None else capture
        self.release_speed = o.release_speed if o.release_speed is not None else release
        self.engaged = False
        self._r: float | None = None
        self._starts: deque[float] = deque()  # times of the hold's moves [s]
        self._since = math.nan  # when the hold began [s]
        self._pending = 0.0  # sign of a pulse's return due at the next sample (0: none)
        self._fresh = False  # a hold just began
        self._spread: list[float] | None = None  # random water's spread at each sample ahead [m]

    def settings(self) -> dict[str, Any]:
        return self.options.to_dict()

    def engage(self, t: float, error: float, velocity: float, neutral_std: float, r: float,
               random_std: float = 0.0) -> bool:
        """Whether the planner holds at this sample (it begins and ends holds here);
        ``random_std`` [m/s]: the std of the random water's velocity (none: 0)."""
        o = self.options
        capture_speed, release_speed = self.capture_speed + random_std, self.release_speed + 2.0 * random_std
        capture_std = o.capture_std
        if random_std > 0.0:
            capture_std *= RANDOM_STD_FACTOR
            self._set_band(o.random_band)
        if r != self._r:
            self._r, self.engaged, self._since = r, False, math.nan
            self._starts.clear()
        if self.engaged and (abs(error) > max(o.release * self.band, o.release_min)
                             or abs(velocity) > release_speed):
            self.engaged = False
        elif (not self.engaged and abs(error) <= o.capture * self.band and abs(velocity) <= capture_speed
              and neutral_std <= capture_std):
            self.engaged, self._pending, self._fresh = True, 0.0, True
            self._since = t if math.isnan(self._since) else self._since
        return self.engaged

    def step(self, t: float, r: float, state: Forecast, command: float) -> float | None:
        """The new absolute actuator target [unit], or None to leave ``command`` as it is.

        A hold's first plan must hold ``min_hold`` s in its nominal forecast, or the hold
        does not begin (the controller goes on); later the planner keeps the hold and
        leaves the actuator as it is when no move is worth a start.
        """
        o = self.options
        moving, random = _moving(state), state.random_std > 0.0
        base = o.random_band if random else self.moving_band if moving else self._still_band
        self._adapt(t, base)
        fresh, self._fresh = self._fresh, False
        steps = int(math.ceil(o.horizon / self.dt))
        self._spread = self._spreads(state.random_std, state.random_correlation, steps) if random else None
        need = self._min_hold() if fresh else self.replan
        staying = 0.0
        if not self._pending:
            # Cut short once it holds `need`; short of that, it is the whole hold.
            stay = np.array([command])
            staying = float(self._forecast(state, stay, stay, r, steps, np.zeros(1), need)[0])
            if staying >= need:
                return None
        target, pulse = self._plan(state, r, fresh, staying, moving)
        if target is None:
            if fresh or self._pending:  # no hold to begin, or no safe return of a pulse
                self.engaged, self._pending = False, 0.0
            return None
        self._pending = -math.copysign(1.0, target - state.actuator) if pulse else 0.0
        self._record(t)
        return target

    # -- planning ----------------------------------------------------------------------

    def _plan(self, state: Forecast, r: float, fresh: bool, staying: float,
              moving: bool) -> tuple[float | None, bool]:
        """The best target and whether it is the first move of a pulse (None: leave the
        actuator, whose hold is ``staying`` [s], as it is; at the hold's first plan, no
        plan holds ``min_hold``). ``moving``: the forecast carries moving water.

        A pulse's return is always made (``staying`` is 0 then).
        """
        o, p = self.options, self.params
        first, second, starts = self._candidates(state)
        if first.size == 0:
            return None, False
        best = self._best(state, r, first, second, starts, _TOP)
        if moving:
            first, second, starts, best = self._refine(state, r, first, second, starts, best)
        k, _, worst, nominal = best
        if fresh and nominal < self._min_hold():
            return None, False
        if not self._pending and worst / starts[k] <= staying + o.gain:
            return None, False
        target = float(min(max(first[k], p.u_min), p.u_max))
        return target, bool(starts[k] > 1)

    def _refine(self, state: Forecast, r: float, first: np.ndarray, second: np.ndarray, starts: np.ndarray,
                best: tuple[int, float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                tuple[int, float, float, float]]:
        """The plans and the best of them (:meth:`_best`), searched again on a finer grid
        around the best's setting (a pulse's return), with the same kick.

        The grid's settings are half again apart: fine near the neutral point, where still
        water's pulses return, coarse a few units from it, where moving water's push takes
        the setting and a setting's precision is how long a move holds.
        """
        net = self._net(state, second[best[0]])
        fine = np.linspace(_NET[max(net - 1, 0)], _NET[min(net + 1, _NET.size - 1)], _FINE)
        kick = [first[best[0]] - state.actuator] if starts[best[0]] > 1 else []
        refined = self._candidates(state, fine, kick)
        if refined[0].size:
            other = self._best(state, r, *refined, 2 * _FINE)
            if other[1] > best[1]:
                return *refined, other
        return first, second, starts, best

    def _best(self, state: Forecast, r: float, first: np.ndarray, second: np.ndarray, starts: np.ndarray,
              top: int) -> tuple[int, float, float, float]:
        """The best plan: ``(index, score, worst-case hold [s], nominal hold [s])``.

        Every plan is forecast at the nominal neutral point, the ``top`` best of them at one
        standard deviation either side too; a plan's score is its worst hold per start.
        """
        steps = int(math.ceil(self.options.horizon / self.dt))
        nominal = self._forecast(state, first, second, r, steps, np.zeros(first.size))
        # The worst case of the neutral point's uncertainty, for the best plans by the nominal.
        order = np.argsort(-nominal / starts, kind="stable")[:top]
        worst = nominal[order]
        std = state.return_std if self._pending and math.isfinite(state.return_std) else state.neutral_std
        for shift in (-std, std):
            shifted = self._forecast(state, first[order], second[order], r, steps, np.full(order.size, shift))
            worst = np.minimum(worst, shifted)
        # The nominal forecast decides between plans the uncertain ones cannot tell apart,
        # then the smaller move (no extreme target where no plan holds).
        move = np.abs(first[order] - state.actuator)
        score = (worst + _NOMINAL * nominal[order]) / starts[order] - _TIE * move
        k = int(np.argmax(score))
        return int(order[k]), float(score[k]), float(worst[k]), float(nominal[order[k]])

    def _net(self, state: Forecast, target: float) -> int:
        """The index in ``_NET`` of the grid's setting nearest ``target`` [unit]."""
        return int(np.argmin(np.abs(_centre(state) + _NET - target)))

    def _candidates(self, state: Forecast, net: np.ndarray = _NET,
                    kicks: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plans as (first target, second target, starts); a single move's second is its first.

        The targets are the settings ``net`` [unit] from the neutral point; the pulses' first
        moves are ``kicks`` [unit] (None: the device's, ``_KICKS`` times its smallest safe
        move, none below :meth:`_kick_floor`). A move is safe from where the actuator is (a
        device may still be running toward the last command), a pulse's second move from
        where its first has brought the actuator by the next sample.
        """
        p = self.params
        targets = np.clip(_centre(state) + net, p.u_min, p.u_max)
        here = state.actuator
        safe = self._safe(targets - here, state.depth)
        if self._pending:
            # A pulse's second move: the return, opposite to the first.
            keep = safe & (np.sign(targets - here) == self._pending)
            return targets[keep], targets[keep], np.ones(int(keep.sum()))
        singles = targets[safe]
        firsts, seconds = [singles], [singles]
        if kicks is None:
            kick_min = max(self._smallest(state.depth))
            sizes = kick_min * _KICKS
            kicks = sizes[(sizes <= self._kick_ceiling(kick_min)) & (sizes >= self._kick_floor())]
            kicks = np.concatenate([-kicks, kicks])
        rates = {-1.0: p.k_p, 1.0: p.valve_rate(max(state.depth, 0.0))}
        for kick in kicks:
            u1 = here + kick
            if not p.u_min <= u1 <= p.u_max:
                continue
            sign = math.copysign(1.0, kick)
            reach = here + sign * min(abs(kick), rates[sign] * self.dt)
            back = targets[self._safe(targets - reach, state.depth) & (np.sign(targets - reach) == -sign)]
            firsts.append(np.full(back.size, u1))
            seconds.append(back)
        first, second = np.concatenate(firsts), np.concatenate(seconds)
        starts = np.where(np.arange(first.size) < singles.size, 1.0, 2.0)
        return first, second, starts

    def _spreads(self, std: float, correlation: float, steps: int) -> list[float]:
        """:func:`random_spread` at each of ``steps`` samples ahead: the same every sample of a
        water, so computed once for it."""
        key = (std, correlation, steps)
        if key not in self._spread_of:
            self._spread_of[key] = random_spread(std, correlation, self.dt * np.arange(1, steps + 1)).tolist()
        return self._spread_of[key]

    def _min_hold(self) -> float:
        """The hold [s] a hold's first plan must reach: ``min_hold``, in random water at most
        a quarter of the time the water's unforecast motion alone takes to fill the band."""
        if self._spread is None:
            return self.options.min_hold
        filled = next((self.dt * (j + 1) for j, s in enumerate(self._spread) if s >= self.band), math.inf)
        return min(self.options.min_hold, 0.25 * filled)

    def _kick_floor(self) -> float:
        """The smallest kick [unit] of a pulse: one whose velocity change, held a sample,
        carries the drifter across the band within the horizon. A smaller one barely changes
        the forecast of the actuator left as it is, for two starts (an ideal device's kicks
        would otherwise begin at its smallest move, a third of them never chosen)."""
        p = self.params
        return 2.0 * self.band / (self.options.horizon * p.k_uF / p.m * self.dt)

    def _kick_ceiling(self, kick_min: float) -> float:
        """The largest kick [unit] of a pulse, for ``kick_min`` the smallest: ``_KICK_SPAN``
        times it, or beyond (to ``_KICK_MAX``, 20 units) the kick that carries the drifter across the band
        within ``min_hold`` s, where that is more (a larger one holds less than the shortest
        hold). An ideal device's smallest moves are tiny; without kicks of a few mm/s, a
        drifter swinging through the band at that speed is only turned back, a start at
        each swing, and never brought to rest at the band's edge (as a drifter that a unit
        moves half as much as the paper's was). The ceiling is at most 20 units, or two of
        the smallest moves where that is more."""
        p = self.params
        across = 2.0 * self.band / (self.options.min_hold * p.k_uF / p.m * self.dt)
        return min(max(_KICK_SPAN * kick_min, min(across, _KICK_MAX)), max(_KICK_MAX, 2.0 * kick_min))

    def _smallest(self, depth: float) -> tuple[float, float]:
        """The smallest safe moves [unit] of the pump and of the valve at ``depth`` [m]."""
        o, p = self.options, self.params
        return (safe_move(p, -1.0, depth, o.pulse_factor, o.smallest_move),
                safe_move(p, 1.0, depth, o.pulse_factor, o.smallest_move))

    def _safe(self, moves: np.ndarray, depth: float) -> np.ndarray:
        """Which ``moves`` [unit] are safe (see the module docstring)."""
        down, up = self._smallest(depth)
        return np.where(moves < 0.0, -moves >= down, moves >= up)

    def _forecast(self, state: Forecast, first: np.ndarray, second: np.ndarray, r: float, steps: int,
                  shift: np.ndarray, enough: float = math.inf) -> np.ndarray:
        """Each plan's hold [s] over ``steps`` samples (see the module docstring and :meth:`_errors`),
        the forecast cut short once every plan holds ``enough`` s. A single plan (the actuator
        left as it is, forecast every sample) is forecast on floats: the same numbers, without
        an array operation's overhead at each step."""
        o, band, h = self.options, self.band, self.dt
        n, xp = first.size, _Arrays
        if n == 1:
            xp, first, second, shift = _Floats, float(first[0]), float(second[0]), float(shift[0])
        far = max(o.release * band, o.release_min)
        inside, outside = xp.full(n, 0.0), xp.full(n, 0.0)
        entered, holding = xp.full(n, False), xp.full(n, True)
        spread = self._spread
        for j, e in enumerate(self._errors(state, first, second, r, steps, shift, xp)):
            error = xp.abs(e)
            within = error <= band if spread is None else error + spread[j] <= band
            entered |= within
            outside = xp.where(within, 0.0, outside + h)
            holding &= (error <= xp.where(entered, o.excursion * band, far)) & (outside <= o.recover)
            inside += h * (within & holding)
            if not xp.any(holding) or xp.min(inside) >= enough:
                break
        return np.atleast_1d(np.asarray(inside, dtype=float))

    def _errors(self, state: Forecast, first: Any, second: Any, r: float, steps: int,
                shift: Any, xp: Any = _Arrays) -> Iterator[Any]:
        """The forecast depth errors [m] at each of ``steps`` samples ahead, per plan.

        Each plan holds ``first`` over the first sample and ``second`` after it; the
        actuator runs toward a target at the device's full rate. ``shift`` [unit] moves
        the neutral point (the forecast at its uncertainty). The mean actuator over each
        sample drives a semi-implicit step of the still-water model, with the water's
        forecast velocity and push. ``xp``: :class:`_Arrays` on arrays of plans, or
        :class:`_Floats` on one plan's floats.
        """
        p, h = self.params, self.dt
        n = np.size(first)
        d = xp.full(n, state.depth)
        v = xp.full(n, state.velocity)
        u = xp.full(n, state.actuator)
        neutral0 = state.neutral + shift
        valve = p.valve_rate(max(state.depth, 0.0))
        taus = h * (np.arange(steps) + 0.5)
        w, dw = state.water(taus)
        push = state.push(taus)
        if xp is _Floats:  # a list's floats index faster than an array's elements
            w, dw, push = (np.asarray(x, dtype=float).tolist() for x in (w, dw, push))
        g, drag = p.k_uF / p.m, p.k / p.m
        moving = True  # a device still runs toward its target in some plan
        mean = u
        for j in range(steps):
            if moving:
                target = first if j == 0 else second
                gap = target - u
                rate = xp.where(gap < 0.0, p.k_p, valve)
                run = xp.minimum(xp.divide(xp.abs(gap), rate), h)
                u_end = u + xp.sign(gap) * rate * run
                mean = u_end - (u_end - u) * run / (2.0 * h)
                u = u_end
                moving = j == 0 or bool(xp.any(u != second))
            else:
                mean = u
            rel = v - w[j]
            net = mean - neutral0 - push[j] - state.slope * (d - state.depth)
            a = g * net - drag * rel * xp.abs(rel) + dw[j]
            v_new = v + a * h
            d = d + 0.5 * (v + v_new) * h
            v = xp.where(d < 0.0, 0.0, v_new)
            d = xp.maximum(d, 0.0)
            yield d - r

    # -- the band ----------------------------------------------------------------------

    def _record(self, t: float) -> None:
        """Count a start at ``t`` toward the budget (not those of the hold's first ``settle`` s)."""
        o = self.options
        if o.starts_per_hour is not None and t >= self._since + o.settle:
            self._starts.append(t)
            if len(self._starts) > o.count:
                self._starts.popleft()

    def _set_band(self, base: float) -> None:
        """The band of a water whose own band is ``base`` [m], times a budget's factor."""
        self.band = self._clamped(base * self._scale, base)

    def _clamped(self, band: float, base: float) -> float:
        """``band`` [m] within ``band_min`` and ``band_max``, or ``base`` where the water's own
        band is wider."""
        o = self.options
        return min(max(band, o.band_min), max(o.band_max, base))

    def _adapt(self, t: float, base: float) -> None:
        """The band at the hold's sample ``t`` of a water whose own band is ``base`` [m], a
        budget's factor on it adapted first (:meth:`_adapted`)."""
        if self.options.starts_per_hour is not None:
            self._scale = self._adapted(t, base)
        self._set_band(base)

    def _adapted(self, t: float, base: float) -> float:
        """The budget's factor on the water's band ``base`` [m] adapted at the hold's sample
        ``t`` (see the module docstring).

        The rate is that of the hold's last ``n <= count`` starts (within ``window`` s)
        with the interval since the last of them, ``3600 (n - 1/2) / (t - first)``: it
        falls between starts, so a quiet hold narrows its band as a busy one widens it.
        Over the budget's interval between starts, ``3600 / starts_per_hour`` s, the band's
        logarithm moves by ``adapt_gain / n`` times that of the rate over the budget: fast
        on the hold's first starts, at a pace of starts rather than seconds for any budget.
        """
        o = self.options
        while self._starts and self._starts[0] < t - o.window:
            self._starts.popleft()
        n = len(self._starts)
        if n < _MEASURED:
            return self._scale
        rate = 3600.0 * (n - 0.5) / max(t - self._starts[0], self.dt)
        pace = self.dt * o.starts_per_hour / 3600.0
        factor = (rate / o.starts_per_hour) ** (o.adapt_gain / n * pace)
        # The factor of the clamped band: no windup beyond the band's range.
        return self._clamped(base * (self._scale * factor), base) / base
