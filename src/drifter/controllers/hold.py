"""Holding with few starts: a relay with hysteresis that takes over once the drifter has settled.

A drifter pays for every pump or valve start (energy, wear, acoustic noise), and a
controller that corrects millimetre errors every second starts a device every second.
:class:`Hold` wraps any controller:

- **track**: the controller acts as it is, until ``|d - r| <= settle_band`` and
  ``|v| <= settle_speed`` have held for ``settle_time`` s;
- **hold**: a relay keeps the net actuator (measured from the estimated neutral point)
  at ``+push`` or ``-push`` units, and reverses it when the drifter, braked by the push
  from now on, would stop just at ``+-band`` (stopping distance ``v^2 / (2 g push)``,
  ``g = k_uF / m``): the time-optimal cycle between the band's edges. A hold costs one
  start per reversal and none in between (:attr:`Hold.changed` is False: the actuator
  is left as it is). A push that does not turn the drifter (the neutral point is off by
  more than the push: the drifter moves on beyond twice the band) is doubled every
  ``escalate_time`` s until it does. Each crossing of the band takes ``2 sqrt(band / (g push))`` s, so
  ``band`` and ``push`` set the starts per hour (``1800 / sqrt(band / (g push))``).
- a depth error beyond ``release_band`` or a new setpoint ends the hold: the controller
  acts again from a fresh plan (:meth:`~drifter.controllers.base.Controller.restart`).

``drifter sensing-study`` prints the trade-off between steadiness and starts that
``band`` and ``push`` offer.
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
        Net actuator of the relay [unit], each side.
    velocity_floor : float
        Speed [m/s] counted at least in the stopping distance (the velocity estimate's
        noise: an earlier reversal rather than a late one).
    escalate_time : float
        Time [s] after a relay command before it is doubled, if the drifter still moves
        away beyond twice the band (the neutral point is off by more than the push).
    settle_band, settle_speed, settle_time : float
        The hold begins once ``|d - r| <= settle_band`` [m] and ``|v| <= settle_speed``
        [m/s] have held for ``settle_time`` [s].
    release_band : float
        A depth error [m] beyond which the hold ends (a disturbance the relay cannot
        meet: the controller takes over).
    """

    band: float = 0.003
    push: float = 0.005
    velocity_floor: float = 0.0
    escalate_time: float = 10.0
    settle_band: float = 0.01
    settle_speed: float = 0.001
    settle_time: float = 10.0
    release_band: float = 0.1

    def validate(self) -> None:
        self.check_positive("band", "push", "settle_band", "settle_speed", "release_band")
        self.check_positive("velocity_floor", "settle_time", "escalate_time", allow_zero=True)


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
        self.reset()

    @property
    def solver_failures(self) -> int:
        return getattr(self.inner, "solver_failures", 0)

    def settings(self) -> dict[str, Any]:
        inner = getattr(self.inner, "settings", lambda: {"dt": self.inner.dt})()
        return {**inner, "hold": {k: v for k, v in self.options.to_dict().items() if k != "dt"}}

    def reset(self) -> None:
        self.inner.reset()
        self.mode = TRACK
        self.changed = True
        self._since: float | None = None  # when the drifter was first seen settled
        self._side = 0.0  # the relay's side: +1 pushes down, -1 up
        self._level = 1.0  # multiple of ``push`` (doubled while the push does not turn the drifter)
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
            return self._relay(t, e, v, float(x[2]))
        if abs(e) <= o.settle_band and abs(v) <= o.settle_speed:
            self._since = t if self._since is None else self._since
            if t - self._since >= o.settle_time:
                self.mode = HOLD
                self._side, self._level, self._last = (-1.0 if e > 0.0 else 1.0), 1.0, t
                return self._side * o.push
        else:
            self._since = None
        return self.inner.step(t, x, r)

    def _relay(self, t: float, e: float, v: float, x3: float) -> float:
        """Reverse the push when the drifter, braked by it from now on, would stop beyond
        ``band``; double it when the drifter moves on beyond twice the band despite it."""
        o = self.options
        brake = max(v * v, o.velocity_floor**2) / (2.0 * self._g * o.push)
        side, level = self._side, self._level
        if v >= 0.0 and e + brake >= o.band:
            side = -1.0  # sinking toward the lower edge: push up
        elif v <= 0.0 and e - brake <= -o.band:
            side = 1.0  # rising toward the upper edge: push down
        if side != self._side:
            level = 1.0
        elif abs(e) > 2.0 * o.band and e * v > 0.0 and t - self._last >= o.escalate_time:
            level = 2.0 * self._level
        if (side, level) == (self._side, self._level):
            self.changed = False
            return x3
        self._side, self._level, self._last = side, level, t
        return side * level * o.push

    def _track(self) -> None:
        if self.mode == HOLD:
            restart = getattr(self.inner, "restart", None)
            if callable(restart):
                restart()
        self.mode, self._since = TRACK, None
