"""Holding with few starts: a relay that takes over once the drifter has settled.

A drifter pays for every pump or valve start (energy, wear, acoustic noise), and a
controller that corrects millimetre errors every second starts a device every second.
:class:`Hold` wraps any controller:

- **track**: the controller acts as it is, until ``|d - r| <= settle_band`` and
  ``|v| <= settle_speed`` have held for ``settle_time`` s;
- **hold**: a relay keeps the net actuator (measured from the estimated neutral point)
  at ``+push_down`` (sinking) or ``-push_up`` (rising) and reverses it when the drifter,
  braked by the push from now on, would stop just at the band's edge ``+-band``
  (stopping distance ``v^2 / (2 g push)``, ``g = k_uF / m``): the time-optimal cycle
  between the edges. A hold costs one start per reversal and none in between
  (:attr:`Hold.changed` is False: the actuator is left as it is). Each crossing of the
  band takes about ``2 sqrt(band / (g push))`` s, so ``band`` and ``push`` set the starts
  per hour. A push that does not turn the drifter (the neutral point is off by more
  than it: the drifter moves on beyond ``escalate`` bands) is doubled, at most every
  ``escalate_time`` s, until it does;
- a depth error beyond ``release_band`` or a new setpoint ends the hold: the controller
  acts again from a fresh plan (:meth:`~drifter.controllers.base.Controller.restart`).

Real actuators: a started pump or valve runs at least its minimum on-time
(``params.pump_min_on``, ``valve_min_on``), so a reversal upward moves the actuator by at
least ``k_p pump_min_on`` (1.6 units with a 0.2 s pump): a kick, held until the next
sample and undone by the valve, of about ``g k_p t_min (dt + ...)`` (1 mm/s for the
paper's drifter). The relay then is a cycle of kicks: the sinking push is raised to
``kick^2 / (4 g band)``, so that a kicked drifter turns within the band's width, and each
cycle costs two starts (the pump's kick, the valve's return); a wider band means fewer
cycles (``drifter sensing-study`` prints the curve).

``drifter sensing-study`` prints the trade-off between steadiness and starts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drifter.controllers.base import ControllerLike, ControllerOptions

__all__ = ["Hold", "HoldOptions"]

TRACK, HOLD = "track", "hold"


@dataclass(frozen=True)
class HoldOptions(ControllerOptions):
    """Options of :class:`Hold`.

    Attributes
    ----------
    band : float
        Half-amplitude of the relay's cycle [m]: the push reverses so that the drifter
        stops at ``+-band``.
    push : float
        Net actuator of the relay [unit], each side (raised to what the minimum on-times
        allow: see the module docstring).
    escalate : float
        Excursion [in bands] beyond which a push that did not turn the drifter is doubled.
    escalate_time : float
        Shortest time [s] between a relay command and its doubling.
    settle_band, settle_speed, settle_time : float
        The hold begins once ``|d - r| <= settle_band`` [m] and ``|v| <= settle_speed``
        [m/s] have held for ``settle_time`` [s].
    release_band : float
        A depth error [m] beyond which the hold ends (a disturbance the relay cannot
        meet: the controller takes over).
    """

    band: float = 0.003
    push: float = 0.005
    escalate: float = 3.0
    escalate_time: float = 10.0
    settle_band: float = 0.01
    settle_speed: float = 0.001
    settle_time: float = 10.0
    release_band: float = 0.1

    def validate(self) -> None:
        self.check_positive("band", "push", "escalate", "settle_band", "settle_speed", "release_band")
        self.check_positive("escalate_time", "settle_time", allow_zero=True)


class Hold:
    """A controller that holds with few starts once settled (see the module docstring).

    Parameters
    ----------
    inner : ControllerLike
        The controller that acts while tracking.
    **options
        Of :class:`HoldOptions` (``dt`` is the inner controller's).

    Attributes
    ----------
    mode : str
        ``"track"`` or ``"hold"``.
    changed : bool
        False when the last step asks to leave the actuator as it is (a pilot then repeats
        its last command rather than re-deriving one from noisy estimates).
    """

    def __init__(self, inner: ControllerLike, **options: Any) -> None:
        self.inner = inner
        self.options = HoldOptions.from_mapping("hold", {"dt": inner.dt, **options})
        self.name, self.params, self.dt = inner.name, inner.params, inner.dt
        self._g = self.params.k_uF / self.params.m  # acceleration per net unit [m/s^2]
        self._push = self._pushes(0.0)
        self.reset()

    def _pushes(self, depth: float) -> dict[float, float]:
        """The relay's net actuator per side [unit] at ``depth`` [m] (see the module docstring)."""
        p, o = self.params, self.options
        pump = p.k_p * p.pump_min_on
        valve_rate = p.valve_rate(max(depth, 0.0))
        # The kick of the shortest pump pulse: the pump's minimum run, held to the next
        # sample, then the valve back [m/s].
        kick = self._g * pump * (0.5 * p.pump_min_on + (self.dt - p.pump_min_on)
                                 + 0.5 * pump / max(valve_rate, 1e-9)) if pump > 0.0 else 0.0
        # Sinking push that turns a kicked drifter within the band's width.
        down = max(o.push, kick * kick / (4.0 * self._g * o.band), valve_rate * p.valve_min_on)
        return {1.0: down, -1.0: max(o.push, pump - down)}

    @property
    def solver_failures(self) -> int:
        return getattr(self.inner, "solver_failures", 0)

    def settings(self) -> dict[str, Any]:
        inner = getattr(self.inner, "settings", lambda: {"dt": self.inner.dt})()
        return {**inner, "hold": {k: v for k, v in self.options.to_dict().items() if k != "dt"}}

    def restart(self) -> None:
        self._track()

    def reset(self) -> None:
        self.inner.reset()
        self.mode = TRACK
        self.changed = True
        self._since: float | None = None  # when the drifter was first seen settled
        self._side = 0.0  # the relay's side: +1 pushes down, -1 up
        self._level = 1.0  # multiple of the push (doubled while it does not turn the drifter)
        self._last = 0.0  # time of the relay's last command [s]
        self._r: float | None = None

    def step(self, t: float, x: Any, r: float) -> float:
        """The actuator target [unit, from the neutral point]; see :attr:`changed`."""
        x = np.asarray(x, dtype=float)
        o = self.options
        e, v = x[0] - r, x[1]
        if r != self._r or (self.mode == HOLD and abs(e) > o.release_band):
            self._track()
            self._r = r
        self.changed = True
        if self.mode == HOLD:
            self._push = self._pushes(float(x[0]))
            return self._relay(t, e, v, float(x[2]))
        if abs(e) <= o.settle_band and abs(v) <= o.settle_speed:
            self._since = t if self._since is None else self._since
            if t - self._since >= o.settle_time:
                self.mode, self._push = HOLD, self._pushes(float(x[0]))
                self._side, self._level, self._last = (-1.0 if e > 0.0 else 1.0), 1.0, t
                return self._side * self._push[self._side]
        else:
            self._since = None
        return self.inner.step(t, x, r)

    def _relay(self, t: float, e: float, v: float, x3: float) -> float:
        o = self.options
        side, level = self._side, self._level
        if v >= 0.0 and e + v * v / (2.0 * self._g * self._push[-1.0]) >= o.band:
            side = -1.0  # sinking toward the lower edge: push up
        elif v <= 0.0 and e - v * v / (2.0 * self._g * self._push[1.0]) <= -o.band:
            side = 1.0  # rising toward the upper edge: push down
        if side != self._side:
            level = 1.0
        elif abs(e) > o.escalate * o.band and e * v > 0.0 and t - self._last >= o.escalate_time:
            level = 2.0 * self._level
        if (side, level) == (self._side, self._level):
            self.changed = False
            return x3
        self._side, self._level, self._last = side, level, t
        return side * level * self._push[side]

    def _track(self) -> None:
        if self.mode == HOLD:
            restart = getattr(self.inner, "restart", None)
            if callable(restart):
                restart()
        self.mode, self._since = TRACK, None
