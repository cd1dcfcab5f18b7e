"""The on-board pilot: the loop a drifter's computer runs, from readings to an actuator target.

``step(t, depth_reading, actuator_reading, r)``: the estimator fuses the readings (a
missing one is NaN) with the target held over the last interval, gives the state
measured from the estimated neutral point, the controller computes its target in that
coordinate, and the pilot returns the absolute target in the reading's units, within the
end stops. The controller never sees a NaN: the estimator predicts through a gap.

Starts: once a dive has arrived, the hold planner (:mod:`drifter.planner`, the default
``hold=True``) holds the depth with few starts, every move a safe one. Without it, when
the controller leaves the actuator as it is (:attr:`Hold.changed
<drifter.controllers.hold.Hold.changed>` False), the pilot repeats its last target
rather than re-deriving one from noisy estimates, unless the estimated neutral point has
moved by more than ``follow`` units since (moving water pushes the drifter: the pilot then
moves the actuator with it, one start per ``follow`` units); and a move smaller than the
device's minimum pulse (its minimum on-time at full rate, ``params.pump_min_on`` /
``valve_min_on``) is not issued: the device could only overshoot it.

A setpoint that moves with the water (an isopycnal's depth, heaved by internal waves) is
held in the water's frame with ``water_frame``: the pilot reads the depth relative to the
setpoint's motion since its last jump, so that a drifter carried along with its target is
at rest in that frame, where the estimator's and the controller's still-water model holds.

The pilot's own options (``follow``, ``deadband``, its range, the pulse factor, the water
frame) are one :class:`PilotOptions`; named configurations of :func:`make_pilot` (an
estimator's options, the hold, the deadband) are the presets of :data:`PRESETS`.

This is the object the hardware runtime runs; :func:`drifter.simulate` runs it against
the simulated plant and sensors. A pilot's step may end its run early by raising
:class:`StopRun` (the simulated drifter's firmware does when it is stopped).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from drifter.controllers.base import ControllerLike, make_controller
from drifter.estimators import Estimator, make_estimator
from drifter.estimators.bank import INTERNAL_WAVES, BankOptions
from drifter.estimators.ekf import EKFOptions
from drifter.options import OptionSet
from drifter.params import DrifterParams
from drifter.planner import Forecast, HoldPlanner, safe_move
from drifter.registry import Registry

__all__ = ["DEADBAND_RANGE", "DEFAULT_ESTIMATOR", "PRESETS", "SETPOINT_JUMP", "Pilot", "PilotLike",
           "PilotOptions", "StopRun", "default_estimator", "make_pilot", "pilot_preset_names",
           "register_pilot_preset"]

# Depth error [m] within which the pilot's deadband applies (a hold's, not a dive's): the
# default of PilotOptions.deadband_range.
DEADBAND_RANGE = 0.5
# A setpoint change [m] in one sample beyond which a water-frame setpoint has jumped (a new
# target) rather than moved with the water (internal waves heave an isopycnal by cm/s).
SETPOINT_JUMP = 0.1
# The estimator of make_pilot when none is named (default_estimator): EKFs for still water,
# turbulence and internal waves, the one that fits the readings leading (drifter.estimators.bank).
DEFAULT_ESTIMATOR = "ekf-bank"
_EKF_WATER = ("water", "heave")  # the EKF's options that name its water model


@dataclasses.dataclass(frozen=True)
class PilotOptions(OptionSet):
    """The pilot's own options (see the module docstring); unknown keys are refused by name.

    Attributes
    ----------
    follow : float
        Change of the estimated neutral point [unit] after which a held actuator follows it.
    deadband : float
        Smallest move [unit] the pilot issues within ``deadband_range`` of the setpoint
        (besides the device's minimum pulse): each move is a start, so in moving water a
        deadband trades steadiness for starts.
    deadband_range : float
        Depth error [m] within which the deadband applies (a hold's, not a dive's).
    pulse_factor : float
        Smallest move the controller's targets make, in documented minimum pulses of the
        device: a dive's last corrections are small, so below the planner's safe moves.
    water_frame : bool
        The setpoint moves with the water (an isopycnal's depth, which internal waves heave):
        the pilot holds ``r_ref``, the setpoint at its last jump (a change of more than
        ``SETPOINT_JUMP`` m in a sample: a new target), on the depth reading less the
        setpoint's motion since, ``depth - (r - r_ref)``. A drifter that the water carries
        along with its target is then at rest, and the still-water model of the estimator
        and the controller holds. Off by default: a setpoint moved by a mission's ramp is no
        motion of the water. The estimator's depth (and ``x_hat``, the run's ``est_depth``) is
        then the frame's, off the true one by the setpoint's motion; its trapped air and the
        surface are reckoned there, so a target well below the surface, heaved by a few
        metres, is what it suits.
    """

    kind: ClassVar[str] = "pilot"
    follow: float = 1.0
    deadband: float = 0.0
    deadband_range: float = DEADBAND_RANGE
    pulse_factor: float = 0.9
    water_frame: bool = False

    def validate(self) -> None:
        self.check_positive("follow")
        self.check_positive("deadband", "deadband_range", "pulse_factor", allow_zero=True)
        if not isinstance(self.water_frame, bool):
            raise ValueError(f"pilot option 'water_frame' must be true or false, got {self.water_frame!r}")


class StopRun(Exception):
    """Raised by a pilot's step to end its run at that sample.

    It leaves :func:`drifter.simulate` with ``result``: the run until then, that sample's
    state its last row (which, as a run's last row, starts no interval).
    """

    result: Any = None  # a drifter.result.Result, set by simulate


@runtime_checkable
class PilotLike(Protocol):
    """What the closed loop needs from a pilot: ``reset``, ``step`` on readings, ``dt``, ``name``,
    and its ``estimator`` (whose estimates the loop records)."""

    name: str
    dt: float
    estimator: Any

    def reset(self) -> None: ...

    def step(self, t: float, depth: float, actuator: float, r: float) -> float: ...


class Pilot:
    """An estimator and a controller (see the module docstring).

    Parameters
    ----------
    controller : ControllerLike
        Takes ``[depth, velocity, net actuator]``; designed for the estimator's sample time.
    estimator : Estimator
    params : DrifterParams
        The drifter (its end stops bound the absolute target).
    follow, deadband : float, optional
        :class:`PilotOptions` [unit], over ``options``.
    planner : HoldPlanner, optional
        Holds once a dive has arrived (:mod:`drifter.planner`); None: the controller holds.
    pulse_factor : float, optional
        :class:`PilotOptions`, over ``options``.
    options : PilotOptions or mapping, optional
        The pilot's options (default :class:`PilotOptions`'s).

    Attributes
    ----------
    options : PilotOptions
        The effective options; ``follow``, ``deadband``, ``deadband_range`` and
        ``pulse_factor`` read them.
    """

    def __init__(self, controller: ControllerLike, estimator: Estimator, params: DrifterParams,
                 follow: float | None = None, deadband: float | None = None,
                 planner: HoldPlanner | None = None, pulse_factor: float | None = None,
                 options: PilotOptions | Mapping[str, Any] | None = None) -> None:
        self.options = _pilot_options(options, follow=follow, deadband=deadband, pulse_factor=pulse_factor)
        if abs(controller.dt - estimator.dt) > 1e-9 * controller.dt:
            raise ValueError(f"controller dt = {controller.dt:g} s and estimator dt = "
                             f"{estimator.dt:g} s differ")
        self.controller, self.estimator, self.params = controller, estimator, params
        self.planner = planner
        self.name = f"{controller.name}+{estimator.name}"
        self.dt = controller.dt
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self.estimator.reset()
        if self.planner is not None:
            self.planner.reset()
        self._holding = False
        self._u_c: float | None = None
        self._at = math.nan  # the neutral point when the last target was issued
        self.x_hat = np.full(3, math.nan)
        self.neutral = math.nan
        self._frame = math.nan  # the neutral point of the controller's last state
        self._r_ref = self._r_last = math.nan  # the water frame's setpoint, the last setpoint [m]

    @property
    def follow(self) -> float:
        return self.options.follow

    @property
    def deadband(self) -> float:
        return self.options.deadband

    @property
    def deadband_range(self) -> float:
        return self.options.deadband_range

    @property
    def pulse_factor(self) -> float:
        return self.options.pulse_factor

    @property
    def solver_failures(self) -> int:
        return getattr(self.controller, "solver_failures", 0)

    def step(self, t: float, depth: float, actuator: float, r: float) -> float:
        """The absolute actuator target [unit] for the readings at ``t`` [s] and setpoint ``r`` [m]."""
        if not self.options.water_frame:
            return self._step(t, depth, actuator, r)
        shift = self._water_shift(r)
        return self._step(t, depth - shift, actuator, self._r_ref)

    def _water_shift(self, r: float) -> float:
        """The setpoint's motion [m] since its last jump (:attr:`PilotOptions.water_frame`)."""
        if not abs(r - self._r_last) <= SETPOINT_JUMP:  # a jump, or the first setpoint
            self._r_ref = r
        self._r_last = r
        return r - self._r_ref

    def _step(self, t: float, depth: float, actuator: float, r: float) -> float:
        p = self.params
        held = self._u_c if self._u_c is not None else _first_command(actuator)
        self.x_hat = self.estimator.update(t, depth, actuator, held)
        estimate = self.estimator.estimate()
        self.neutral = estimate[3]
        net_std = self.estimator.net_std() if self.planner is not None else math.nan
        if self._hold(t, r, net_std):
            target = self.planner.step(t, r, self._forecast(estimate, net_std), self._u_c)
            if target is not None:
                self._u_c, self._at = target, self.neutral
            if self.planner.engaged:
                return self._u_c
            # No safe plan holds the band: the controller goes on from its own state (restarting
            # it here measured worse: 36 -> 93 starts an hour, real actuator at 3 m).
            self._holding = False
        self._reframe()
        u_rel = self.controller.step(t, self.x_hat, r)
        if self._u_c is not None and not getattr(self.controller, "changed", True):
            if abs(self.neutral - self._at) <= self.follow:
                return self._u_c  # leave the actuator as it is: no start from estimate noise
            u_rel = self._u_c - self._at  # the same push from the moved neutral point
        u_c = min(max(u_rel + self.neutral, p.u_min), p.u_max)
        if self._u_c is not None and 0.0 < abs(u_c - self._u_c) < self._smallest(u_c - self._u_c, r):
            return self._u_c  # a move the device cannot make (it would overshoot), or too small
        self._u_c, self._at = u_c, self.neutral
        return u_c

    def _reframe(self) -> None:
        """Tell the controller how far its state's origin, the estimated neutral point, has
        moved since its last step (a revised estimate is no motion of the device)."""
        reframe = getattr(self.controller, "reframe", None)
        if callable(reframe) and math.isfinite(self._frame):
            reframe(self.neutral - self._frame)
        self._frame = self.neutral

    def _hold(self, t: float, r: float, net_std: float) -> bool:
        """Whether the planner holds at this sample (``net_std`` [unit]: the estimator's); a
        hold that ends restarts the controller."""
        if self.planner is None or self._u_c is None:
            return False
        holding = self.planner.engage(t, float(self.x_hat[0]) - r, float(self.x_hat[1]), net_std, r,
                                      self.estimator.random_water()[0])
        if self._holding and not holding:
            self._end_hold()
        self._holding = holding
        return holding

    def _end_hold(self) -> None:
        """The controller takes over from the planner: from the state as it is now."""
        self._holding = False
        restart = getattr(self.controller, "restart", None)
        if callable(restart):
            restart()

    def _forecast(self, estimate: tuple[float, float, float, float], net_std: float) -> Forecast:
        """The estimator's state (its ``estimate()`` and ``net_std()``) as the planner forecasts from it."""
        est = self.estimator
        d, v, u, _ = estimate
        d = max(d, 0.0)
        low, high = max(d - 0.5, 0.0), d + 0.5
        slope = (est.neutral_point(high) - est.neutral_point(low)) / (high - low)
        return Forecast(d, v, u, est.neutral_point(d), slope, net_std, est.water_forecast,
                        est.push_forecast, est.neutral_std(), *est.random_water())

    def _smallest(self, move: float, r: float) -> float:
        """The smallest move [unit] issued: a safe one (:func:`drifter.planner.safe_move`), and
        near the setpoint the deadband.

        Far from the setpoint (beyond ``deadband_range``) every safe move goes out: a
        controller that starts a dive with small moves must not be held at the surface.
        """
        options = self.options
        depth = float(self.x_hat[0])
        near = abs(depth - r) <= options.deadband_range
        least = safe_move(self.params, move, depth, options.pulse_factor, 0.0)
        return max(least, options.deadband if near else 0.0)

    def settings(self) -> dict[str, Any]:
        """The pilot's, the controller's and the estimator's effective options."""
        controller = getattr(self.controller, "settings", lambda: {"dt": self.controller.dt})()
        hold = self.planner.settings() if self.planner is not None else False
        return {**self.options.to_dict(), "hold": hold,
                "controller": {"name": self.controller.name, **controller},
                "estimator": {"name": self.estimator.name, **self.estimator.settings()}}


def _first_command(actuator: float) -> float:
    # Before any command the actuator "held" its own reading (0 if the reading is missing).
    value = float(actuator)
    return value if math.isfinite(value) else 0.0


def _pilot_options(options: PilotOptions | Mapping[str, Any] | None = None,
                   **given: float | None) -> PilotOptions:
    """``options`` (a :class:`PilotOptions`, a mapping of them, or None: the defaults) with
    the ``given`` ones that are not None over them; an unknown key is a ``ValueError`` naming it."""
    base = options.to_dict() if isinstance(options, PilotOptions) else dict(options or {})
    values = {**base, **{k: v for k, v in given.items() if v is not None}}
    if isinstance(options, PilotOptions) and values == base:
        return options
    return PilotOptions.from_mapping("pilot", values)


def _estimator_options(options: OptionSet | Mapping[str, Any] | None, dt: float) -> dict[str, Any]:
    """An estimator's options as keywords of :func:`~drifter.estimators.make_estimator`, less
    ``dt`` (the pilot's; a different one is a ``ValueError``)."""
    values = options.to_dict() if isinstance(options, OptionSet) else dict(options or {})
    given = values.pop("dt", dt)
    if abs(float(given) - dt) > 1e-9 * dt:
        raise ValueError(f"estimator options: dt = {given!r} s, but the pilot runs at its controller's "
                         f"dt = {dt:g} s")
    return values


def default_estimator(estimator_options: OptionSet | Mapping[str, Any] | None = None,
                      water_frame: bool = False) -> str:
    """The estimator :func:`make_pilot` takes when none is named: :data:`DEFAULT_ESTIMATOR`,
    the bank of EKFs for still water, turbulence and internal waves (a drifter does not know beforehand
    whether its water moves); the EKF (``"ekf"``) where ``estimator_options`` name the EKF's
    own water model (``water``, ``heave``: an :class:`~drifter.estimators.ekf.EKFOptions`
    or a mapping with those keys) or the pilot holds in the water's frame, where the water is
    still."""
    if isinstance(estimator_options, OptionSet):
        named = isinstance(estimator_options, EKFOptions) and not isinstance(estimator_options, BankOptions)
    else:
        named = any(key in (estimator_options or {}) for key in _EKF_WATER)
    return "ekf" if named or water_frame else DEFAULT_ESTIMATOR


def make_pilot(controller: str | ControllerLike, params: DrifterParams | None = None,
               estimator: str | Estimator | None = None, hold: bool | dict[str, Any] = True,
               follow: float | None = None, deadband: float | None = None,
               starts_per_hour: float | None = None,
               estimator_options: OptionSet | Mapping[str, Any] | None = None,
               pilot_options: PilotOptions | Mapping[str, Any] | None = None,
               **controller_options: Any) -> Pilot:
    """The on-board loop of ``controller`` (a name or a controller) over ``estimator`` (a name,
    an estimator, or None: :func:`default_estimator`, the bank of EKFs).

    ``params`` is the drifter as the pilot knows it: the estimator's model (its
    ``neutral_offset`` the prior of the offset) and, with the neutral point at 0 (the
    controller works in net actuator units), the controller's. ``hold`` gives the hold to
    a :class:`~drifter.planner.HoldPlanner` once a dive has arrived (few starts; a dict
    gives its :class:`~drifter.planner.PlannerOptions`; False: the controller alone).
    ``starts_per_hour`` [1/h] sets the planner's budget (its band adapts to it).
    ``estimator_options`` (a mapping, or the estimator's options object, e.g. an
    :class:`~drifter.estimators.ekf.EKFOptions`; its ``dt`` must be the controller's) go
    to :func:`~drifter.estimators.make_estimator` when ``estimator`` is a name.
    ``controller_options`` go to :func:`~drifter.controllers.make_controller` when
    ``controller`` is a name, over the controller's ``pilot_defaults`` (rate-mpc:
    ``adapt_mechanics=False``). ``pilot_options`` are the :class:`PilotOptions`, and
    ``follow`` and ``deadband`` [unit], when given, go over them.
    """
    options = _pilot_options(pilot_options, follow=follow, deadband=deadband)
    params = params if params is not None else DrifterParams()
    if isinstance(controller, str):
        from drifter.controllers.base import controller_class

        defaults = getattr(controller_class(controller), "pilot_defaults", {})
        controller = make_controller(controller, params.replace(neutral_offset=0.0),
                                     **{**defaults, **controller_options})
    elif controller_options:
        raise ValueError("controller options are for a controller given by name")
    if not isinstance(controller, ControllerLike):
        raise TypeError(f"{type(controller).__name__} is not a controller")
    planner = None
    if hold is not False or starts_per_hour is not None:
        planning = {} if hold in (True, False) else dict(hold)
        if starts_per_hour is not None:
            planning["starts_per_hour"] = starts_per_hour
        planner = HoldPlanner(params, controller.dt, **planning)
    if estimator is None:
        estimator = default_estimator(estimator_options, options.water_frame)
    if isinstance(estimator, str):
        estimator = make_estimator(estimator, params, dt=controller.dt,
                                   **_estimator_options(estimator_options, controller.dt))
    elif estimator_options:
        raise ValueError("estimator options are for an estimator given by name")
    return Pilot(controller, estimator, params, planner=planner, options=options)


# Named configurations of make_pilot: its keywords beyond the controller (the estimator and its
# options, the hold, the pilot's options).
PRESETS: Registry[dict[str, Any]] = Registry("pilot preset")


def register_pilot_preset(name: str, options: Mapping[str, Any], *, replace: bool = False) -> None:
    """Name a configuration of :func:`make_pilot`: ``make_pilot(controller, params, **PRESETS[name])``.

    ``options`` are :func:`make_pilot`'s keywords beyond ``controller`` and ``params``
    (``estimator``, ``estimator_options``, ``hold``, ``starts_per_hour``, ``follow``,
    ``deadband``, ``pilot_options``, controller options). A name registered twice is a
    ``ValueError`` unless ``replace=True``.
    """
    clash = [key for key in ("controller", "params") if key in options]
    if clash:
        raise ValueError(f"pilot preset {name!r}: {clash} are not a preset's (make_pilot takes them apart)")
    PRESETS.register(name, dict(options), replace=replace)


def pilot_preset_names() -> list[str]:
    """Names of the pilot presets (:data:`PRESETS`)."""
    return PRESETS.names()


# The default pilot: make_pilot's defaults (the bank of EKFs for still water and internal
# waves, the hold planner).
register_pilot_preset("default", {})
# Moving water: the EKF carries the water's velocity as an Ornstein-Uhlenbeck state, the
# controller holds (no planner), and no move under 1 unit is issued (one start per unit of push).
register_pilot_preset("moving-water", {"estimator": "ekf", "estimator_options": {"water": "ou"},
                                       "deadband": 1.0, "hold": False})
# Internal waves: EKFs that carry the waves as an oscillator with the isopycnals' heave, from
# four priors (little buoyancy; waves at three phases: drifter.estimators.bank), and the hold
# planner plans its moves against the forecast push of the one that fits the readings, in a
# 3 cm band (the waves' push moves the setting all the time: a wider band than still water's
# buys fewer starts).
register_pilot_preset("waves", {"estimator": "ekf-bank", "hold": {"band": 0.03},
                                "estimator_options": {"models": INTERNAL_WAVES}})
# Water of unknown motion: a bank of EKFs (still water, and the internal waves' four) under
# the hold planner; the one whose forecasts fit the readings leads (the default's estimator).
register_pilot_preset("bank", {"estimator": "ekf-bank"})
# Still water only: the EKF of still water under the hold planner (the default before the bank).
register_pilot_preset("still", {"estimator": "ekf"})
