"""``"ekf"``: an extended Kalman filter on the drifter's nonlinear model.

State ``[d, v, u, b]`` (as the KF's), with ``estimate_air`` also ``a``, the trapped air
at the surface [mL], and with ``estimate_mechanics`` the buoyancy gain and the drag as
factors on the params' ``k_uF`` and ``k`` (a drifter off its datasheet). The mean
moves by the model the plant obeys (the laws of
:mod:`drifter.physics`): quadratic drag, the actuator's law over the sample (full device
rate toward the target, then still: :func:`drifter.physics.actuator_move`), the depth
force of trapped air and a compressible hull (``params``, or the estimated air), the
surface as a floor; integrated by RK4 (sub-steps of at most 0.5 s). The transition
Jacobian is the finite-difference derivative of that same step, so the covariance moves
with the model the mean obeys. The step is written once, on floats or on CasADi
expressions; the filter evaluates it as one CasADi function over the state and its bumped
copies at once, composed of the step's pieces (:func:`model_functions`) that the C port is
generated from.
Noise and gating as every Gaussian estimator (:class:`~drifter.estimators.base.GaussianOptions`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from drifter.estimators.base import GaussianEstimator, GaussianOptions
from drifter.estimators.kf import process_noise
from drifter.physics import actuator_move, air_force, drag, hull_force

__all__ = ["EKF", "WATER_OPTIONS", "EKFOptions", "model_functions", "water_options_for"]

# Finite-difference steps of the Jacobian, per state: m, m/s, unit, unit, mL, -, -, m/s, m/s, rad/s,
# unit, unit, unit, unit/m.
_STEPS = (1e-4, 1e-5, 1e-3, 1e-3, 1e-2, 1e-4, 1e-4, 1e-5, 1e-5, 1e-6, 1e-3, 1e-3, 1e-3, 1e-3)
# The EKF's water options, and the sea's water models (drifter.sea.water) each is built to
# carry. Any other water (surface waves, upwelling, a model of one's own) none carries: the
# filter sees its push as a disturbance of the neutral point.
WATER_OPTIONS: dict[str, tuple[str, ...]] = {
    "none": (),
    "ou": ("turbulence",),
    "waves": ("internal_waves",),
    "push": ("internal_waves", "turbulence"),
}
_MAX_SUBSTEP = 0.5  # [s]


@dataclasses.dataclass(frozen=True)
class EKFOptions(GaussianOptions):
    """Options of :class:`EKF`: those of :class:`~drifter.estimators.base.GaussianOptions` and

    Attributes
    ----------
    estimate_air : bool
        Carry the trapped air volume as a state (prior: ``params.air_volume``).
    air_std : float
        Prior std of the air volume [mL].
    air_drift : float
        Random walk of the air volume [mL/sqrt(s)] (a slow leak).
    estimate_mechanics : bool
        Carry the buoyancy gain and the drag, as factors on ``params.k_uF`` and
        ``params.k``, as states (prior 1): for a drifter off its datasheet.
    mechanics_std : float
        Prior std of those factors.
    mechanics_drift : float
        Their random walk [1/sqrt(s)].
    water : str
        The water's vertical velocity ``w`` as a state: ``"none"`` (still water, the
        paper's), ``"ou"`` (an Ornstein-Uhlenbeck process of std ``water_std`` and
        correlation ``water_correlation``: turbulence) or ``"waves"`` (an oscillator
        ``(w, q)`` at the frequency ``2 pi / wave_period``, itself a state: internal
        waves). The drag then acts on the velocity relative to the water, and the neutral
        point the estimator reports carries the water's push (see :meth:`EKF.estimate`).
        ``"push"``: the water's push on a drifter that holds its depth (drag of the water
        flowing past, its acceleration, isopycnals heaving past) as a shift of the neutral
        point [unit], an oscillator ``(p, q)`` at the frequency ``2 pi / wave_period``
        (internal waves) plus an Ornstein-Uhlenbeck part of std ``push_random`` and
        correlation ``water_correlation`` (turbulence). Reported as the estimated neutral
        point's shift (:meth:`EKF.estimate`) and forecast by :meth:`EKF.push_forecast`.
        Which of the sea's water models each carries: :data:`WATER_OPTIONS`; the others
        (surface waves, upwelling, a model registered with
        :func:`drifter.sea.water.register_water_model`) none does, and the filter sees
        their push as a disturbance of the neutral point (its random walk
        ``offset_drift``; with ``"push"``, also the push's random part).
    heave : bool
        With ``water = "waves"``: the isopycnals the waves heave past the drifter, a push
        on the neutral point of ``c eta`` [unit], ``eta = -q / omega`` the waves' heave
        [m] and ``c`` [unit/m] (the stratification's buoyancy per metre of heave, unknown
        to the pilot) a state of prior std ``heave_std``. In stratified water the
        drifter's buoyancy changes with the heave: without it the filter takes that push
        for water velocity, and its waves lag the true ones.
    water_std : float
        Prior (and, for ``"ou"``, stationary) std of the water's velocity [m/s].
    water_start : float
        With ``water = "waves"``: the prior mean of the oscillator's amplitude [m/s], at
        the phase ``water_phase`` [rad] (``w = water_start cos(phase)``, ``q =
        water_start sin(phase)``); 0, the default, starts the water at rest. The drag of
        the water flowing past, ``k (v - w)|v - w|``, has no gradient in ``w`` where both
        are at rest, so a filter started there first finds the waves through their other
        pushes (inertia, heave), which may explain the push the wrong way
        (:mod:`drifter.estimators.bank` starts filters at several phases).
    water_phase : float
        Phase [rad] of that prior mean.
    water_correlation : float
        Correlation time [s] of the ``"ou"`` water.
    wave_period : float
        Prior of the waves' period [s].
    wave_period_std : float
        Relative prior std of the waves' frequency (0: the period is known).
    water_drift : float
        Random walk of the waves' ``(w, q)`` [m/s/sqrt(s)] (their amplitude and phase wander).
    push_std : float
        Prior std of the push oscillator [unit].
    push_random : float
        Stationary std of the push's random part [unit].
    push_drift : float
        Random walk of the push oscillator ``(p, q)`` [unit/sqrt(s)].
    heave_std : float
        Prior std of the push per metre of heave [unit/m].
    lead : float
        Time [s] ahead at which the reported neutral point predicts the water's push: an
        actuator move acts on the depth through two integrations, so a lead lets the
        controller meet the push rather than follow it.
    finished_moves : bool
        A move that reaches its target within the sample with ``move_error``'s margin of its
        device's rate (a new target's minimum run aside, which may overshoot it) ends exactly
        there, since a device stops on its target: it adds no move error, and the filter then
        knows its actuator. A pulse's return, forecast from the neutral point alone, is then
        not blurred by the kick's size (a kick of a few units otherwise leaves the neutral
        point several tenths of a unit uncertain). Not the default: the filter is then
        confident of its devices' rates (a degraded pump misleads it), and still water's
        filter misfits a narrow band's frequent kicks more, which hands a bank's lead to a
        waves member.
    """

    estimate_air: bool = False
    air_std: float = 10.0
    air_drift: float = 1e-3
    estimate_mechanics: bool = False
    mechanics_std: float = 0.2
    mechanics_drift: float = 1e-4
    water: str = "none"
    water_std: float = 0.03
    water_start: float = 0.0
    water_phase: float = 0.0
    water_correlation: float = 120.0
    wave_period: float = 600.0
    wave_period_std: float = 0.3
    water_drift: float = 1e-4
    push_std: float = 2.0
    push_random: float = 0.3
    push_drift: float = 0.01
    heave: bool = False
    heave_std: float = 1.0
    lead: float = 0.0
    finished_moves: bool = False

    def validate(self) -> None:
        super().validate()
        self.check_positive("air_std", "mechanics_std", "water_std", "water_correlation", "wave_period",
                            "push_std", "push_random", "heave_std")
        self.check_positive("air_drift", "mechanics_drift", "wave_period_std", "water_drift", "push_drift",
                            "lead", "water_start", allow_zero=True)
        if not math.isfinite(self.water_phase):
            raise ValueError(f"option 'water_phase' must be finite, got {self.water_phase!r}")
        if self.water not in WATER_OPTIONS:
            raise ValueError(_unknown_water(self.water))
        if self.heave and self.water != "waves":
            raise ValueError(f"option 'heave' needs water = 'waves', got water = {self.water!r}")
        if self.water_start > 0.0 and self.water != "waves":
            raise ValueError(f"option 'water_start' needs water = 'waves', got water = {self.water!r}")


def water_options_for(model: str) -> list[str]:
    """The EKF's ``water`` options built to carry the sea's water model ``model`` (its name).

    Empty for a model none carries (surface waves, upwelling, a model of one's own): the
    filter sees its push as a disturbance. An unknown name is a ``ValueError``.

    Examples
    --------
    >>> water_options_for("turbulence")
    ['ou', 'push']
    >>> water_options_for("surface_waves")
    []
    """
    from drifter.sea.water import REGISTRY

    if model not in REGISTRY:
        REGISTRY.get(model)  # the error naming the known ones
    return [option for option, carried in WATER_OPTIONS.items() if model in carried]


def _unknown_water(water: str) -> str:
    """The error of a ``water`` option the EKF does not have; a sea's model name is told what carries it."""
    from drifter.sea.water import REGISTRY

    message = f"option 'water' must be one of {tuple(WATER_OPTIONS)}, got {water!r}"
    if water in REGISTRY:
        carriers = water_options_for(water)
        if carriers:
            return (f"{message}: {water!r} is a sea's water model; the EKF's water options that carry it: "
                    f"{', '.join(repr(c) for c in carriers)}")
        return (f"{message}: {water!r} is a sea's water model the EKF does not carry (it sees its push "
                "as a disturbance of the neutral point; drifter.estimators.ekf.WATER_OPTIONS)")
    return message


# Indices of the full model state: depth, velocity, actuator, offset, air, gain, drag, the
# water's velocity, its quadrature (waves: dw/dt / omega), the waves' frequency, the push
# [unit]: its oscillator and its random part, and the push per metre of the waves' heave.
D, V, U, B, AIR, GAIN, DRAG, W, WQ, OMEGA, PC, PQ, PR, HEAVE = range(14)
_MOVED = (D, V, U, W, WQ, PC, PQ, PR)  # the states the model step moves


class EKF(GaussianEstimator):
    """Extended Kalman filter (see the module docstring); options :class:`EKFOptions`."""

    name = "ekf"
    Options = EKFOptions
    _SNAPSHOT = (*GaussianEstimator._SNAPSHOT, "_held")

    def _setup(self) -> None:
        super()._setup()
        o, p = self.options, self.params
        # The filter's states: a subset of the full model state, in this order.
        omega = [OMEGA] * (o.wave_period_std > 0)
        waves = [W, WQ] + [HEAVE] * o.heave + omega
        water = {"none": [], "ou": [W], "waves": waves, "push": [PC, PQ, PR] + omega}[o.water]
        self._states = [D, V, U, B] + [AIR] * o.estimate_air + [GAIN, DRAG] * o.estimate_mechanics + water
        self.n = len(self._states)
        omega = 2.0 * math.pi / o.wave_period
        self._defaults = [0.0, 0.0, 0.0, 0.0, p.air_volume, 1.0, 1.0, 0.0, 0.0, omega, 0.0, 0.0, 0.0, 0.0]
        self._consts = (p.m, p.k, p.k_uF, p.k_p, p.k_dp, p.hull_volume, p.hull_compressibility)
        self._mins = (p.valve_min_on, p.pump_min_on)
        # The finite differences' bumps of the filter's states, and the state's copies they make.
        self._bumps = np.array([_STEPS[state] for state in self._states])
        self._bumped = np.hstack([np.zeros((self.n, 1)), np.diag(self._bumps)])
        # The same with the actuator bumped down (for a move up that ends on its target).
        self._bumps_down = self._bumps * np.where(np.arange(self.n) == 2, -1.0, 1.0)
        self._bumped_down = np.hstack([np.zeros((self.n, 1)), np.diag(self._bumps_down)])
        # The states the model step leaves as they are (their Jacobian rows the identity's).
        self._still = np.array([state not in _MOVED for state in self._states])

    def _reset(self) -> None:
        super()._reset()
        self._held = math.nan  # the target of the last interval
        self._buffer: tuple[Any, ...] | None = None  # the step function's (substeps, buffer, call, arrays)

    def __getstate__(self) -> dict[str, Any]:
        # The step function's buffer points into this object's arrays: a copy makes its own.
        return {**self.__dict__, "_buffer": None}

    def _prior(self) -> tuple[np.ndarray, np.ndarray]:
        mean, var = super()._prior()
        o = self.options
        omega = self._defaults[OMEGA]
        w, q = o.water_start * math.cos(o.water_phase), o.water_start * math.sin(o.water_phase)
        extra = {AIR: (self.params.air_volume, o.air_std**2), GAIN: (1.0, o.mechanics_std**2),
                 DRAG: (1.0, o.mechanics_std**2), W: (w, o.water_std**2), WQ: (q, o.water_std**2),
                 OMEGA: (omega, (o.wave_period_std * omega) ** 2), PC: (0.0, o.push_std**2),
                 PQ: (0.0, o.push_std**2), PR: (0.0, o.push_random**2), HEAVE: (0.0, o.heave_std**2)}
        for state in self._states[4:]:
            mean = np.append(mean, extra[state][0])
            var = np.append(var, extra[state][1])
        return mean, var

    def _full(self, x: np.ndarray) -> list[float]:
        """The full model state from the filter's."""
        full = list(self._defaults)
        for i, state in enumerate(self._states):
            full[state] = float(x[i])
        return full

    def _neutral(self, depth: float) -> float:
        m, k, k_uF, k_p, k_dp, hull, gamma = self._consts
        full = self._full(self.x)
        force = air_force(depth, k_dp, max(full[AIR], 0.0)) + hull_force(depth, k_dp, hull, gamma)
        return full[B] - force / (k_uF * full[GAIN])

    def _predict(self, dt: float, u_c: float) -> None:
        o = self.options
        full = self._full(self.x)
        new = u_c != self._held
        finished = o.finished_moves and self._finished(u_c - full[U], new, full[D], dt)
        mean, F = self._transition(full, u_c, dt, new, finished)
        for i, state in enumerate(self._states[4:], start=4):
            mean[i] = _bound(state, mean[i], self._defaults[OMEGA])
        self._held = u_c
        Q = process_noise(dt, self._accel_noise(full[V], full[U] - full[B]), o.actuator_drift,
                          o.offset_drift, self.n)
        if not finished:
            move = o.move_error * (mean[2] - full[U])
            Q[2, 2] += move * move
        Q[3, 3] = self._offset_noise(full[V], dt)
        for i, state in enumerate(self._states[4:], start=4):
            Q[i, i] = self._drift(state, dt)
        if o.water == "ou":
            self._carried(Q, dt)
        if mean[0] <= 0.0:
            # At the surface the model's floor hides whether the drifter is about to leave:
            # keep the velocity uncertain, so that leaving is taken for motion, not for a
            # wrong neutral offset.
            Q[1, 1] += o.velocity_std**2 * dt
        P = F @ self.P @ F.T + Q
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(P))):
            raise FloatingPointError(f"ekf: the covariance diverged at t = {self._t} s")
        self.x, self.P = mean, P

    def _finished(self, ahead: float, new: bool, depth: float, dt: float) -> bool:
        """Whether the actuator's move to a target ``ahead`` [unit] of it ends on it within the
        sample however its device's rate errs by ``move_error``: a device stops on its target,
        so such a move is known exactly (its error is the forecast's only while it runs). A
        new target's minimum run may overshoot it (``pump_min_on``, ``valve_min_on``). No move
        (``ahead`` 0) ends where it is."""
        p, (valve_min, pump_min) = self.params, self._mins
        rate, least = (p.valve_rate(max(depth, 0.0)), valve_min) if ahead > 0.0 else (p.k_p, pump_min)
        size = abs(ahead)
        return size <= (1.0 - self.options.move_error) * rate * dt and not (new and size < least * rate)

    def _transition(self, full: list[float], u_c: float, dt: float, new: bool,
                    finished: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The model step's mean and its finite-difference Jacobian (the filter's states): the
        step a CasADi function of the state (:func:`_step_function`) mapped over the state and
        its ``n`` bumped copies, one call for the ``n + 1`` steps. The rows of the states the
        model does not move (the offset, the air, the factors, the frequency, the heave's
        push) are the identity's. ``finished``: the move ends on its target (:meth:`_finished`)."""
        n = _substeps(dt)
        if self._buffer is None or self._buffer[0] != n:
            function = _step_function(self, n)
            buffer, call = function.buffer()
            columns = self.n + 1
            arrays = tuple(np.zeros((rows, columns), order="F") for rows in (self.n, 3, self.n))
            for i, array in enumerate(arrays[:2]):
                buffer.set_arg(i, memoryview(array.reshape(-1, order="F")))
            buffer.set_res(0, memoryview(arrays[2].reshape(-1, order="F")))
            self._buffer = (n, buffer, call, arrays)  # the buffer kept alive: its call writes the arrays
        _, _, call, (x, inputs, moved) = self._buffer
        # A move up that ends on its target: the actuator bumped down, away from it. A bump across
        # the target is no derivative (the device would reverse), and a filter that knows its
        # actuator holds it a hair from the target.
        down = finished and u_c > full[U]
        steps, bumped = (self._bumps_down, self._bumped_down) if down else (self._bumps, self._bumped)
        np.add(np.array([full[state] for state in self._states])[:, None], bumped, out=x)
        inputs[:, :] = np.array([u_c, float(new), dt])[:, None]
        call()
        mean = moved[:, 0].copy()
        # A difference across the surface's floor is no derivative: those states bumped the other way.
        crossed = (moved[0, 1:] == 0.0) != (mean[0] == 0.0)
        if crossed.any():
            after = moved[:, 1:].copy()
            steps = np.where(crossed, -steps, steps)
            x[:, 1:] = x[:, :1] + np.diag(steps)
            call()
            after[:, crossed] = moved[:, 1:][:, crossed]
        else:
            after = moved[:, 1:]
        F = (after - mean[:, None]) / steps
        F[self._still] = np.eye(self.n)[self._still]
        return mean, F

    def _carried(self, Q: np.ndarray, dt: float) -> None:
        """The ``"ou"`` water's random acceleration carries the drifter with it: the drag acts
        on the velocity relative to the water, which the water's acceleration does not change
        (the sea's plant moves in the water's frame). So the velocity takes the water's random
        increment over a step, and the depth half of it times ``dt``: their noise is the
        water's, fully correlated (independent noise on the water alone left the filter
        taking the drifter's motion for a wrong neutral point: a 2 cm/s error in 2 cm/s
        turbulence, against 0.6 cm/s carried)."""
        i = self._states.index(W)
        g = np.zeros(self.n)
        g[0], g[1], g[i] = 0.5 * dt, 1.0, 1.0
        q = Q[i, i]
        Q += q * np.outer(g, g)
        Q[i, i] = q

    def _drift(self, state: int, dt: float) -> float:
        """Process noise variance of an extra state over ``dt`` [s]."""
        o = self.options
        if state == W and o.water == "ou":
            return o.water_std**2 * -math.expm1(-2.0 * dt / o.water_correlation)
        if state == PR:
            return o.push_random**2 * -math.expm1(-2.0 * dt / o.water_correlation)
        rate = {AIR: o.air_drift, GAIN: o.mechanics_drift, DRAG: o.mechanics_drift, W: o.water_drift,
                WQ: o.water_drift, OMEGA: 1e-6, PC: o.push_drift, PQ: o.push_drift, HEAVE: 1e-4}[state]
        return rate * rate * dt

    def _water(self, x: list[float], tau: Any, fn: Any = math) -> tuple[Any, Any]:
        """The water's velocity [m/s] and its rate [m/s^2] ``tau`` s after the state ``x``
        (``fn``: :mod:`math` for one ``tau``, :mod:`numpy` for an array of them, or the model
        step's operations: :meth:`_step`)."""
        kind = self.options.water
        if kind in ("none", "push"):
            return 0.0, 0.0
        w, q, omega = x[W], x[WQ], x[OMEGA]
        if kind == "ou":
            decay = fn.exp(-tau / self.options.water_correlation)
            return w * decay, -w * decay / self.options.water_correlation
        c, s = fn.cos(omega * tau), fn.sin(omega * tau)
        return w * c + q * s, omega * (q * c - w * s)

    def _push(self, x: list[float], tau: Any, fn: Any = math) -> Any:
        """The push on the neutral point [unit] ``tau`` s after the state ``x`` beyond the water's
        velocity: ``"push"``, and the waves' heave with ``heave`` (``fn`` as for :meth:`_water`)."""
        o = self.options
        if o.water != "push" and not o.heave:
            return 0.0
        c, s = fn.cos(x[OMEGA] * tau), fn.sin(x[OMEGA] * tau)
        if o.heave:
            return -x[HEAVE] * (x[WQ] * c - x[W] * s) / x[OMEGA]  # c eta, eta = -q / omega turned by tau
        return x[PC] * c + x[PQ] * s + x[PR] * fn.exp(-tau / self.options.water_correlation)

    def net_std(self) -> float:
        """Standard deviation [unit] of the net actuator: actuator less neutral point and push."""
        return self._std(actuator=True)

    def neutral_std(self) -> float:
        """Standard deviation [unit] of the neutral point and the push (:meth:`net_std` less the
        actuator's own uncertainty)."""
        return self._std(actuator=False)

    def _std(self, actuator: bool) -> float:
        grad = np.zeros(self.n)
        grad[2], grad[3] = (1.0 if actuator else 0.0), -1.0
        full = self._full(self.x)
        for i, state in enumerate(self._states):
            if state in (PC, PR):
                grad[i] = -1.0
            elif state == HEAVE:  # the push c eta, eta = -q / omega
                grad[i] = full[WQ] / full[OMEGA]
            elif state == WQ and self.options.heave:
                grad[i] = full[HEAVE] / full[OMEGA]
        return math.sqrt(max(float(grad @ self.P @ grad), 0.0))

    def push_forecast(self, taus: np.ndarray) -> np.ndarray:
        if self.options.water != "push" and not self.options.heave:
            return super().push_forecast(taus)
        return self._push(self._full(self.x), np.ravel(np.asarray(taus, dtype=float)), np)

    def water_forecast(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.options.water in ("none", "push"):
            return super().water_forecast(taus)
        return self._water(self._full(self.x), np.ravel(np.asarray(taus, dtype=float)), np)

    def random_water(self) -> tuple[float, float]:
        """With ``water = "ou"``: ``(water_std, water_correlation)``."""
        if self.options.water != "ou":
            return super().random_water()
        return self.options.water_std, self.options.water_correlation

    def estimate(self) -> tuple[float, float, float, float]:
        """``(depth, velocity, actuator, neutral point)``; in moving water the neutral point
        carries the water's push.

        The controller's model is still water, ``m v' = k_uF (u - neutral) - k v|v|``; the
        truth is ``m v' = k_uF (u - offset) - k (v - w)|v - w| + m dw/dt``. So the
        neutral point reported is the static one less ``(m dw/dt - k (v - w)|v - w| + k
        v|v|) / k_uF``, with ``w`` predicted ``lead`` s ahead: on it the controller's model
        is the truth.
        """
        d, v, u, neutral = super().estimate()
        return d, v, u, self._shifted(neutral, self._full(self.x))

    def _shifted(self, neutral: Any, x: list[Any], ops: Any = math) -> Any:
        """The static neutral point ``neutral`` [unit] with the water's push on it
        (:meth:`estimate`), from the full state ``x`` (``ops`` as for :meth:`_water`, with
        ``fabs``)."""
        if self.options.water == "none":
            return neutral
        if self.options.water == "push":
            return neutral + self._push(x, self.options.lead, ops)
        m, k, k_uF = self._consts[:3]
        k_uF, k = k_uF * x[GAIN], k * x[DRAG]
        v = x[V]
        w, dw = self._water(x, self.options.lead, ops)
        push = m * dw - k * (v - w) * ops.fabs(v - w) + k * v * ops.fabs(v)
        return neutral - push / k_uF + self._push(x, self.options.lead, ops)

    def _step(self, x: list[Any], u_c: Any, dt: Any, new: Any, substeps: int | None = None,
              ops: Any = None, pieces: Any = None) -> list[Any]:
        """The model over ``dt``: the full state after it (offset, air, factors unchanged).

        ``new``: whether ``u_c`` is a new target (a new target starts a device, which runs
        its minimum on-time; an old one not yet reached is the same run going on). On floats
        by default; ``ops`` (:func:`_expression_ops`) and ``substeps`` build it on CasADi
        expressions. The actuator's move (:meth:`_move`), the RK4 sub-step (:meth:`_rk4`) and
        the water's own motion (:meth:`_turn`) are the pieces the C port is generated from
        (:func:`model_functions`); ``pieces`` gives them as such functions, ``(move, rk4,
        turn)`` of the same arguments.
        """
        ops = ops or _FLOAT
        own = (self._move, self._rk4, self._turn)
        move, rk4, turn = pieces or (functools.partial(piece, ops=ops) for piece in own)
        du, run, rate = move(x, u_c, dt, new)
        n = substeps or _substeps(dt)
        h = dt / n
        d, v, t = x[D], x[V], 0.0
        for _ in range(n):
            step_d, step_v = rk4(x, t, d, v, h, rate, run)
            d, v = ops.floor(d + step_d, v + step_v)  # the surface: a rising drifter stops there
            t += h
        return [d, v, x[U] + du, *turn(x, dt)[B:]]

    def _turn(self, x: list[Any], dt: Any, ops: Any) -> list[Any]:
        """The full state after ``dt`` [s] as the water's own motion moves it (its oscillators
        turned, its random parts decayed); depth, velocity and actuator as they were."""
        w, q = x[W], x[WQ]
        pc, ps, pr = x[PC], x[PQ], x[PR]
        if self.options.water == "push":
            c, s = ops.cos(x[OMEGA] * dt), ops.sin(x[OMEGA] * dt)
            pc, ps = pc * c + ps * s, ps * c - pc * s
            pr *= ops.exp(-dt / self.options.water_correlation)
        if self.options.water == "ou":
            w *= ops.exp(-dt / self.options.water_correlation)
        elif self.options.water == "waves":
            c, s = ops.cos(x[OMEGA] * dt), ops.sin(x[OMEGA] * dt)
            w, q = w * c + q * s, q * c - w * s
        return [*x[D:W], w, q, x[OMEGA], pc, ps, pr, x[HEAVE]]

    def _move(self, x: list[Any], u_c: Any, dt: Any, new: Any, ops: Any) -> tuple[Any, Any, Any]:
        """The actuator over the step (the law of :func:`drifter.physics.actuator_move`):
        ``(its move [unit], the time its device ran [s], the rate [unit/s] it ran at)``."""
        k_p = self._consts[3]
        up = self.params.valve_rate(ops.max(x[D], 0.0))
        # The law moves by the gap alone: from 0 toward the gap, its end is the move itself.
        du, run = actuator_move(0.0, u_c - x[U], dt, up, k_p, self._mins[0] * new, self._mins[1] * new)
        return du, run, ops.ratio(du, run)

    def _rk4(self, x: list[Any], t: Any, d: Any, v: Any, h: Any, rate: Any, run: Any,
             ops: Any) -> tuple[Any, Any]:
        """One RK4 sub-step of ``h`` [s] from depth ``d`` and velocity ``v`` at ``t`` [s] into the
        step (the actuator running at ``rate`` for ``run`` s from ``x``'s): their increments."""
        m, k, k_uF, k_p, k_dp, hull, gamma = self._consts
        u, b, air, gain, drag_factor = x[U], x[B], ops.max(x[AIR], 0.0), x[GAIN], x[DRAG]
        k_uF, k = k_uF * gain, k * drag_factor
        water, push = self._water, self._push

        def accel(t: Any, d: Any, v: Any) -> Any:
            ut = u + rate * ops.min(t, run)
            force = (k_uF * (ut - b - push(x, t, ops)) + air_force(d, k_dp, air)
                     + hull_force(d, k_dp, hull, gamma))
            w, dw = water(x, t, ops)
            return (force - drag(v - w, k)) / m + dw

        a1 = accel(t, d, v)
        d2, v2 = d + 0.5 * h * v, v + 0.5 * h * a1
        a2 = accel(t + 0.5 * h, d2, v2)
        d3, v3 = d + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = accel(t + 0.5 * h, d3, v3)
        d4, v4 = d + h * v3, v + h * a3
        a4 = accel(t + h, d4, v4)
        return h * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0, h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0


class _FLOAT:  # noqa: N801 - a namespace
    """The model step's operations on floats (the step as a plain function: :meth:`EKF._step`)."""

    cos, sin, exp, fabs, max, min = math.cos, math.sin, math.exp, abs, max, min

    @staticmethod
    def ratio(num: float, den: float) -> float:
        return num / den if den > 0.0 else 0.0

    @staticmethod
    def floor(d: float, v: float) -> tuple[float, float]:
        return (0.0, 0.0) if d < 0.0 else (d, v)


def _expression_ops() -> Any:
    """The same operations on CasADi expressions, their branches as ``if_else``."""
    import casadi

    def floor(d: Any, v: Any) -> tuple[Any, Any]:
        below = d < 0.0
        return casadi.if_else(below, 0.0, d), casadi.if_else(below, 0.0, v)

    def ratio(num: Any, den: Any) -> Any:
        return casadi.if_else(den > 0.0, num / casadi.fmax(den, 1e-300), 0.0)

    return SimpleNamespace(cos=casadi.cos, sin=casadi.sin, exp=casadi.exp, fabs=casadi.fabs, max=casadi.fmax,
                           min=casadi.fmin, ratio=ratio, floor=floor)


def _substeps(dt: float) -> int:
    """The RK4 sub-steps of a model step of ``dt`` [s]: at most ``_MAX_SUBSTEP`` s each."""
    return max(1, math.ceil(dt / _MAX_SUBSTEP - 1e-9))


_FUNCTIONS: dict[tuple[Any, ...], Any] = {}
_KEPT = 64  # functions kept (drifters, options and sub-steps), the oldest dropped first


def _kept(key: tuple[Any, ...], make: Any) -> Any:
    """``make()``, built once per ``key`` (the last :data:`_KEPT` kept)."""
    if key not in _FUNCTIONS:
        if len(_FUNCTIONS) >= _KEPT:
            del _FUNCTIONS[next(iter(_FUNCTIONS))]
        _FUNCTIONS[key] = make()
    return _FUNCTIONS[key]


def _symbolic_state(ekf: EKF) -> tuple[Any, list[Any]]:
    """The filter's states as a CasADi symbol, and the full model state over it."""
    import casadi

    x = casadi.SX.sym("x", ekf.n)
    full: list[Any] = list(ekf._defaults)
    for i, state in enumerate(ekf._states):
        full[state] = x[i]
    return x, full


def model_functions(ekf: EKF) -> dict[str, Any]:
    """The filter's model as CasADi functions of its states ``x`` [n]: the pieces
    :meth:`EKF._step` composes, which the filters evaluate (:func:`_step_function`) and the C
    port is generated from (:mod:`drifter.embedded._ekf`), and the neutral point it reports.

    Returns
    -------
    dict
        ``"move"``: ``(x, [u_c, new, dt]) -> [du, run, rate]``, the actuator over the step
        (:meth:`EKF._move`); ``"rk4"``: ``(x, [t, d, v, h, rate, run]) -> [step_d, step_v]``,
        one sub-step's increments (:meth:`EKF._rk4`); ``"turn"``: ``(x, [dt]) -> x'``, the
        water's own motion over the step (:meth:`EKF._turn`; depth, velocity and actuator
        as they were); ``"shifted"``: ``(x, [neutral]) -> [neutral']``, the static neutral
        point with the water's push on it (:meth:`EKF._shifted`).
    """

    def make() -> dict[str, Any]:
        import casadi

        x, full = _symbolic_state(ekf)
        ops = _expression_ops()
        move, rk4, dt, neutral = (casadi.SX.sym("inputs", n) for n in (3, 6, 1, 1))
        outputs = {"move": (move, ekf._move(full, move[0], move[2], move[1], ops)),
                   "rk4": (rk4, ekf._rk4(full, *(rk4[i] for i in range(6)), ops)),
                   "turn": (dt, [ekf._turn(full, dt[0], ops)[state] for state in ekf._states]),
                   "shifted": (neutral, [ekf._shifted(neutral[0], full, ops)])}
        return {name: casadi.Function(name, [x, given], [casadi.vertcat(*out)], ["x", "inputs"], ["out"])
                for name, (given, out) in outputs.items()}

    return _kept((type(ekf), ekf.params, ekf.options, "pieces"), make)


def _step_function(ekf: EKF, substeps: int) -> Any:
    """The filter's model step as a CasADi function mapped over ``n + 1`` columns: ``(X,
    [u_c, new, dt]) -> X'``, each column of the filter's states moved on by ``dt`` [s] in
    ``substeps`` RK4 sub-steps, composed of the pieces of :func:`model_functions` (built once
    per drifter, options and sub-steps)."""

    def make() -> Any:
        import casadi

        functions = model_functions(ekf)
        x, full = _symbolic_state(ekf)
        inputs = casadi.SX.sym("inputs", 3)  # the target, whether it is new, the step [s]

        def move(_: Any, u_c: Any, dt: Any, new: Any) -> tuple[Any, ...]:
            out = functions["move"](x, casadi.vertcat(u_c, new, dt))
            return out[0], out[1], out[2]

        def rk4(_: Any, *args: Any) -> tuple[Any, ...]:
            out = functions["rk4"](x, casadi.vertcat(*args))
            return out[0], out[1]

        def turn(_: Any, dt: Any) -> list[Any]:
            turned, out = list(full), functions["turn"](x, dt)
            for i, state in enumerate(ekf._states):
                turned[state] = out[i]
            return turned

        nxt = ekf._step(full, inputs[0], inputs[2], inputs[1], substeps, _expression_ops(), (move, rk4, turn))
        mean = casadi.vertcat(*[nxt[state] for state in ekf._states])
        return casadi.Function("ekf_step", [x, inputs], [mean]).map(ekf.n + 1)

    return _kept((type(ekf), ekf.params, ekf.options, substeps), make)


def _bound(state: int, value: float, omega: float) -> float:
    """An extra state kept physical: air >= 0, factors in [0.5, 2], frequency within 4x its prior,
    the heave's push per metre <= 0 (stable stratification: isopycnals heaved down bring the
    lighter water from above, and the drifter grows heavier)."""
    if state == AIR:
        return max(value, 0.0)
    if state == HEAVE:
        return min(value, 0.0)
    if state in (GAIN, DRAG):
        return min(max(value, 0.5), 2.0)
    if state == OMEGA:
        return min(max(value, 0.25 * omega), 4.0 * omega)
    return value
