"""The interface every estimator speaks, the Gaussian update they share, and the registry.

An estimator turns what a drifter measures into the state every controller takes. It is
given, at each sample, the readings at time ``t`` (depth [m] from pressure, actuator
[unit] from the flow sensor; a missing reading is NaN) and ``u_c``, the actuator target
held over the interval that ended at ``t`` (at the first update: the actuator reading).
It returns ``x_hat = [depth m, velocity m/s, actuator unit]`` with the actuator measured
from the estimated neutral point at the estimated depth: the net buoyancy in actuator
units, the coordinate every controller's model assumes (neutral at 0).

Gaussian estimators (:class:`GaussianEstimator`) keep a mean and a covariance. Each
reading is fused by a scalar Kalman update, after innovation gating: a reading whose
normalised innovation exceeds ``gate`` standard deviations is rejected and counted
(:attr:`rejected`), unless ``max_rejections`` readings of that sensor in a row were
rejected, in which case the estimator trusts it again (a real jump, not a spike). A
filter whose mean or covariance stops being finite starts again from its prior at the
readings of that sample: counted (:attr:`restarts`) and warned (:class:`EstimatorWarning`).
Before the first depth reading the depth is the surface with the variance of
``max_depth``; a NaN reading is never passed on: the estimate is predicted instead.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from drifter.options import Options
from drifter.params import DrifterParams
from drifter.registry import Registry

__all__ = [
    "REGISTRY",
    "Estimator",
    "EstimatorOptions",
    "EstimatorWarning",
    "GaussianEstimator",
    "GaussianOptions",
    "estimator_names",
    "make_estimator",
    "register_estimator",
]

DEPTH, ACTUATOR = 0, 1  # reading channels


class EstimatorWarning(RuntimeWarning):
    """An estimator restarted from its prior (its filter diverged)."""


@dataclasses.dataclass(frozen=True)
class EstimatorOptions(Options):
    """Options every estimator has.

    Attributes
    ----------
    dt : float
        Nominal sample time [s] (updates may come at any spacing).
    """

    kind: ClassVar[str] = "estimator"


class Estimator(ABC):
    """Base of every estimator: options, input checks, the neutral point, ``x_hat``.

    Parameters
    ----------
    params : DrifterParams, optional
        The estimator's model of the drifter (its ``neutral_offset`` is the prior of the
        offset estimate).
    **options
        Of the class's :attr:`Options`.
    """

    name: ClassVar[str] = "estimator"
    Options: ClassVar[type[EstimatorOptions]] = EstimatorOptions

    def __init__(self, params: DrifterParams | None = None, **options: Any) -> None:
        self.params = params if params is not None else DrifterParams()
        self.options = self.Options.from_mapping(self.name, options)
        self.dt = self.options.dt
        self._setup()
        self.reset()

    def _setup(self) -> None:  # noqa: B027 - most estimators derive nothing
        """Derive fixed quantities from the options and params (once)."""

    def settings(self) -> dict[str, Any]:
        """Every effective option."""
        return self.options.to_dict()

    def reset(self) -> None:
        """Forget everything: the next update starts from the prior."""
        self.rejected = 0
        self.restarts = 0
        self._t: float | None = None
        self._reset()

    @abstractmethod
    def _reset(self) -> None:
        """Subclass part of :meth:`reset`."""

    def update(self, t: float, depth: float, actuator: float, u_c: float) -> np.ndarray:
        """Fuse the readings at time ``t`` [s]; return ``x_hat`` (3,) (see the module docstring).

        ``depth`` [m] and ``actuator`` [unit] may be NaN (missing); ``t`` and ``u_c`` must
        be finite, ``t`` increasing.
        """
        t, u_c = float(t), float(u_c)
        if not (math.isfinite(t) and math.isfinite(u_c)):
            raise ValueError(f"{self.name}: time and u_c must be finite, got t={t!r}, u_c={u_c!r}")
        depth, actuator = _reading(depth), _reading(actuator)
        if self._t is None:
            self._start(t, depth, actuator)
        else:
            step = t - self._t
            if not step > 0.0:
                raise ValueError(f"{self.name}: update times must increase, got {t!r} after {self._t!r}")
            try:
                self._advance(step, u_c, depth, actuator)
            except FloatingPointError as exc:
                # A diverged filter starts again from its prior at these readings: a counted,
                # warned restart (the controller sees a fresh estimate, never a NaN).
                self.restarts += 1
                warnings.warn(f"{self.name}: {exc}; restarted from the prior", EstimatorWarning,
                              stacklevel=2)
                self._start(t, depth, actuator)
        self._t = t
        return self.x_hat()

    @abstractmethod
    def _start(self, t: float, depth: float, actuator: float) -> None:
        """The first update: initialise from the readings (NaN where missing)."""

    @abstractmethod
    def _advance(self, dt: float, u_c: float, depth: float, actuator: float) -> None:
        """Predict over ``dt`` [s] under ``u_c``, then fuse the readings (NaN: none)."""

    @abstractmethod
    def estimate(self) -> tuple[float, float, float, float]:
        """``(depth m, velocity m/s, actuator unit (absolute), neutral point unit)``."""

    def x_hat(self) -> np.ndarray:
        """``[depth, velocity, actuator from the neutral point]``, depth at least 0."""
        d, v, u, neutral = self.estimate()
        return np.array([max(d, 0.0), v, u - neutral])

    @property
    def offset(self) -> float:
        """The estimated neutral point at the surface [unit]."""
        return self._neutral(0.0)

    def neutral_point(self, depth: float) -> float:
        """The estimated static neutral point [unit] at ``depth`` [m] (no water's push)."""
        return self._neutral(depth)

    def net_std(self) -> float:
        """Standard deviation [unit] of the net actuator (actuator less neutral point); 0 if unknown."""
        return 0.0

    def neutral_std(self) -> float:
        """Standard deviation [unit] of the neutral point (with the water's push): the net
        actuator's less the actuator's own uncertainty, which a move that ends on its target
        does not carry; 0 if unknown."""
        return 0.0

    def push_forecast(self, taus: np.ndarray) -> np.ndarray:
        """The water's push on the neutral point [unit] ``taus`` [s] ahead, beyond the water's
        velocity (:meth:`water_forecast`): none here."""
        return np.zeros_like(np.asarray(taus, dtype=float))

    def water_forecast(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The water's velocity [m/s, down] and its rate [m/s^2] ``taus`` [s] ahead: still water here."""
        taus = np.asarray(taus, dtype=float)
        return np.zeros_like(taus), np.zeros_like(taus)

    def random_water(self) -> tuple[float, float]:
        """``(std [m/s], correlation [s])`` of the random part of the water's velocity that the
        estimator carries (turbulence, beyond its forecast): ``(0, inf)``, none, here."""
        return 0.0, math.inf

    @abstractmethod
    def _neutral(self, depth: float) -> float:
        """The estimated neutral point [unit] at ``depth`` [m]."""


def _reading(value: Any) -> float:
    value = float(value)
    return value if math.isfinite(value) else math.nan


@dataclasses.dataclass(frozen=True)
class GaussianOptions(EstimatorOptions):
    """Options of the Gaussian estimators (noise levels, priors, gating).

    Attributes
    ----------
    depth_noise : float
        Std of a depth reading [m] (the pressure sensor's noise).
    depth_quantum : float
        Resolution of a depth reading [m]; adds ``quantum^2 / 12`` to its variance.
    actuator_noise : float
        Std of an actuator reading [unit] (the flow sensor's noise).
    accel_noise : float
        Unmodelled acceleration, white [m/s^2/sqrt(Hz)], at rest (the water's motion,
        small forces); the model's own errors add :attr:`model_error` of the drag and
        buoyancy accelerations.
    model_error : float
        Relative error of the model's drag and buoyancy gain: adds ``model_error (|drag| +
        |buoyancy|) / m`` to the acceleration noise, so a dive (fast, large forces) trusts
        the model less than a hold (still, balanced). 0.05 by measurement
        (``drifter sensing-study``): larger values let the offset estimate wander during
        a dive and the approach misjudge its braking.
    actuator_drift : float
        Unmodelled actuator motion [unit/sqrt(s)] (a target not quite met, leaks).
    move_error : float
        Relative error of a predicted actuator move (the device's flow rate varies; its
        minimum run is known only roughly): adds ``move_error |move|`` to the actuator's
        std at each sample of a move, so the flow sensor corrects what the model cannot
        know (the EKF's ``finished_moves``: none for a move that ends on its target).
    offset_drift : float
        Random walk of the neutral offset [unit/sqrt(s)] (fouling, slow leaks).
    offset_per_metre : float
        Random walk of the neutral offset with the distance travelled [unit/sqrt(m)]: a
        stratified sea moves the neutral point with depth (a thermocline by tens of units
        over a few metres), so the offset learned at one depth is trusted less at
        another. Adds ``offset_per_metre^2 max(|v| - 0.01, 0) dt`` to its variance: the
        first 1 cm/s (a hold's estimated velocity is that noisy), and in random water the
        first 1 cm/s and one std of the water's velocity (:meth:`Estimator.random_water`),
        add nothing, so a hold keeps what it has learned.
    offset_std : float
        Prior std of the neutral offset [unit] (tens of units on a fresh drifter).
    velocity_std : float
        Prior std of the velocity [m/s].
    gate : float
        Innovation gate [std]: a reading further than this from its prediction is rejected.
    max_rejections : int
        Consecutive rejections of one sensor after which its reading is trusted again.
    depth_latency : int
        The depth reading is that of this many samples ago (a pressure sensor's conversion
        or its firmware's filter: :class:`drifter.sensors.PressureSensor`'s ``latency``).
        The filter fuses it at the state of that sample, then predicts on to the present
        through the later samples' targets and actuator readings: that many more steps a
        sample. 0 (the default): the reading is of the present.
    """

    depth_noise: float = 0.01
    depth_quantum: float = 0.002
    actuator_noise: float = 0.5
    accel_noise: float = 1e-6
    model_error: float = 0.05
    actuator_drift: float = 1e-3
    move_error: float = 0.1
    offset_drift: float = 3e-5
    offset_per_metre: float = 3.0
    offset_std: float = 40.0
    velocity_std: float = 0.1
    gate: float = 5.0
    max_rejections: int = 5
    depth_latency: int = 0

    def validate(self) -> None:
        self.check_positive("depth_noise", "actuator_noise", "offset_std", "velocity_std", "gate")
        self.check_positive("depth_quantum", "accel_noise", "model_error", "actuator_drift",
                            "move_error", "offset_drift", "offset_per_metre", allow_zero=True)
        if self.max_rejections < 1:
            raise ValueError(f"option 'max_rejections' must be >= 1, got {self.max_rejections!r}")
        latency = self.depth_latency
        if isinstance(latency, bool) or not isinstance(latency, int) or latency < 0:
            raise ValueError(f"option 'depth_latency' must be an integer >= 0 [samples], got {latency!r}")


# Speed [m/s] below which travel does not widen the offset (a hold's velocity noise).
_HOLD_SPEED = 0.01


class GaussianEstimator(Estimator):
    """A mean ``x`` and covariance ``P`` over ``[d, v, u, b, ...]``, fused reading by reading.

    ``u`` is the absolute actuator setting (the flow sensor's reading), ``b`` the neutral
    offset at the surface [unit]. Subclasses implement :meth:`_predict` (mean and
    covariance over an interval).

    Attributes
    ----------
    log_likelihood : float
        Log density of the last update's depth reading under its prediction (0 without
        one; a gated reading counts at the gate's bound): how well the model foresaw it.
    """

    Options: ClassVar[type[EstimatorOptions]] = GaussianOptions
    n: ClassVar[int] = 4
    # The attributes that make the filter's state at a sample (a late reading's replay restores them).
    _SNAPSHOT: ClassVar[tuple[str, ...]] = ("x", "P", "_streak")

    def _setup(self) -> None:
        o = self.options
        self._r = np.array([o.depth_noise**2 + o.depth_quantum**2 / 12.0, o.actuator_noise**2])

    def _reset(self) -> None:
        self.x = np.zeros(self.n)
        self.P = np.zeros((self.n, self.n))
        self._streak = [0, 0]  # consecutive rejections per sensor
        self.log_likelihood = 0.0
        self._late: deque[tuple[float, float, float]] = deque()  # the steps a late depth reading is behind
        self._anchor: dict[str, Any] = {}  # the filter at the sample of the last late reading fused

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of the state ``[d, v, u, b, ...]`` (copy)."""
        return self.P.copy()

    def _prior(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variances of the state before any reading (subclasses extend)."""
        o, p = self.options, self.params
        mean = np.array([0.0, 0.0, 0.0, p.neutral_offset])
        var = np.array([p.max_depth**2, o.velocity_std**2, (p.u_max - p.u_min) ** 2, o.offset_std**2])
        return mean, var

    def _start(self, t: float, depth: float, actuator: float) -> None:
        mean, var = self._prior()
        for channel, value in ((DEPTH, depth), (ACTUATOR, actuator)):
            if not math.isnan(value):
                index = 0 if channel == DEPTH else 2
                mean[index], var[index] = value, self._r[channel]
        self.x, self.P = mean, np.diag(var)
        self.log_likelihood = 0.0
        self._late.clear()
        self._anchor = self._snapshot()

    def _advance(self, dt: float, u_c: float, depth: float, actuator: float) -> None:
        if not self.options.depth_latency:
            self._predict_and_fuse(dt, u_c, depth, actuator)
            return
        # A late depth reading: fused at its own sample (the anchor, moved on by the oldest
        # step), then the present predicted again from there with the later actuator readings.
        self._late.append((dt, u_c, actuator))
        self._restore(self._anchor)
        likelihood = 0.0
        if len(self._late) > self.options.depth_latency:
            late_dt, late_u_c, late_actuator = self._late.popleft()
            self._predict_and_fuse(late_dt, late_u_c, depth, late_actuator)
            self._anchor, likelihood = self._snapshot(), self.log_likelihood
        rejected = self.rejected  # the replay's readings count once, when fused at the anchor
        for step_dt, step_u_c, step_actuator in self._late:
            self._predict_and_fuse(step_dt, step_u_c, math.nan, step_actuator)
        self.rejected, self.log_likelihood = rejected, likelihood

    def _predict_and_fuse(self, dt: float, u_c: float, depth: float, actuator: float) -> None:
        """Predict over ``dt`` [s] under ``u_c``, then fuse the readings (NaN: none)."""
        self.log_likelihood = 0.0
        self._predict(dt, u_c)
        if not math.isnan(depth):
            self._fuse(DEPTH, 0, depth)
        if not math.isnan(actuator):
            self._fuse(ACTUATOR, 2, actuator)

    def _snapshot(self) -> dict[str, Any]:
        """The filter's state at this sample (copies)."""
        return {name: copy.copy(getattr(self, name)) for name in self._SNAPSHOT}

    def _restore(self, snapshot: dict[str, Any]) -> None:
        for name, value in snapshot.items():
            setattr(self, name, copy.copy(value))

    @abstractmethod
    def _predict(self, dt: float, u_c: float) -> None:
        """Move ``x`` and ``P`` on by ``dt`` [s] under the target ``u_c``."""

    def _offset_noise(self, v: float, dt: float) -> float:
        """Variance [unit^2] the neutral offset gains over ``dt`` [s] at velocity ``v`` [m/s]."""
        o = self.options
        # Random water carries a holding drifter at about its std: that is no travel.
        hold_speed = _HOLD_SPEED + self.random_water()[0]
        return o.offset_drift**2 * dt + o.offset_per_metre**2 * max(abs(v) - hold_speed, 0.0) * dt

    def _accel_noise(self, v: float, net: float) -> float:
        """Acceleration noise [m/s^2/sqrt(Hz)] at velocity ``v`` and net actuator ``net``."""
        p, o = self.params, self.options
        return o.accel_noise + o.model_error * (p.k * v * v + p.k_uF * abs(net)) / p.m

    def _fuse(self, channel: int, index: int, value: float) -> None:
        """Scalar Kalman update of state ``index`` by a reading, with gating."""
        P = self.P
        o = self.options
        s = P[index, index] + self._r[channel]
        innovation = value - self.x[index]
        if channel == DEPTH:
            # The reading's predictive log density (a gated one at the gate's bound): what
            # a bank of models weighs them by (drifter.estimators.bank).
            squared = min(innovation * innovation / s, o.gate**2)
            self.log_likelihood -= 0.5 * (squared + math.log(2.0 * math.pi * s))
        trusted_again = self._streak[channel] >= o.max_rejections
        if innovation * innovation > o.gate**2 * s and not trusted_again:
            self._streak[channel] += 1
            self.rejected += 1
            return
        if trusted_again:
            P[index, index] += innovation * innovation  # trust again: widen, then fuse
            s = P[index, index] + self._r[channel]
        self._streak[channel] = 0
        gain = P[:, index] / s
        self.x = self.x + gain * innovation
        self.P = P - np.outer(gain, P[index])

    def net_std(self) -> float:
        P = self.P
        return math.sqrt(max(P[2, 2] + P[3, 3] - 2.0 * P[2, 3], 0.0))

    def neutral_std(self) -> float:
        return math.sqrt(max(float(self.P[3, 3]), 0.0))

    def estimate(self) -> tuple[float, float, float, float]:
        d, v, u = self.x[0], self.x[1], self.x[2]
        return float(d), float(v), float(u), self._neutral(max(float(d), 0.0))

    def _neutral(self, depth: float) -> float:
        return float(self.x[3]) - self.params.depth_force(depth) / self.params.k_uF


# The estimators by name; importing drifter.estimators registers the built-in ones.
REGISTRY: Registry[Callable[..., Estimator]] = Registry("estimator", builtins="drifter.estimators")


def register_estimator(name: str, target: str | Callable[..., Estimator], *, replace: bool = False) -> None:
    """Make an estimator available to :func:`make_estimator` as ``name`` (:data:`REGISTRY`).

    ``target`` is a class or factory, called as ``target(params, **options)``, or
    ``"module:Class"`` (imported when first made). A name registered twice is a
    ``ValueError`` unless ``replace=True``.
    """
    REGISTRY.register(name, target, replace=replace)


def estimator_names() -> list[str]:
    """Names accepted by :func:`make_estimator`, sorted."""
    return sorted(REGISTRY.names())


def make_estimator(name: str, params: DrifterParams | None = None, **options: Any) -> Estimator:
    """Build an estimator by name, e.g. ``make_estimator("ekf", params, depth_noise=0.02)``.

    An unknown name or option is a ``ValueError`` naming the known ones.
    """
    return REGISTRY.make(name, params if params is not None else DrifterParams(), **options)
