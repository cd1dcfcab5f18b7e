"""The exact reference plant: the actuator stops exactly at its target, no chattering.

Over one sample the plant holds the controller's target ``u_c``. The actuator stops
exactly when it reaches ``u_c`` inside the sample (pump: analytically,
``(u - u_c) / k_p``; valve: when the stop is predicted within the sample the valve
phase is integrated with ``u`` as the independent variable, ``dt/du = 1 / f(d)``, so the
stop is the end of the interval and the end of the sample is the located event;
otherwise over t with the stop as the located event), so pump and valve never chatter
and never run together. While the actuator is stopped the mechanics are solved in
closed form (:class:`~drifter.plant.mechanics.Mechanics`); while it moves, adaptive
Dormand-Prince 5(4) (:mod:`drifter.plant.integrator`) with every event located
(actuator stop, velocity zero crossing, surface contact), so the right-hand side is
smooth on every integrated piece (the drag on its branch,
:func:`drifter.physics.drag_on_branch`).
"""

from __future__ import annotations

import math

import numpy as np

from drifter.params import DrifterParams
from drifter.physics import G, drag_on_branch, valve_rate
from drifter.plant.base import IDLE, PUMP, STOPPED, VALVE, ActuatorState, ModeLog, StepReport, start_state
from drifter.plant.integrator import integrate
from drifter.plant.mechanics import Mechanics
from drifter.sea import Sea

__all__ = ["Plant"]

# Actuator resolution [unit]: closer than this to the target counts as there, and closer
# than this to 0 as neutral. Far below any flow sensor; it keeps the event location from
# chasing velocity sign changes of a force at round-off level (k_uF * 1e-12 ~ 1e-14 N).
_U_RES = 1e-12
# Pieces per sample (events: v = 0, surface, lift-off, stop): a handful in practice.
_MAX_PIECES = 1000


class Plant:
    """The exact reference plant: the actuator stops exactly at its target (no chattering).

    Parameters
    ----------
    params : DrifterParams, optional
        Paper values by default. A neutral offset shifts the force (the closed forms still
        apply); air or a compressible hull make the force depth-dependent, and the plant
        then integrates the stopped phase too. Minimum on-times make a started device run
        at least that long (overshooting a closer target, which then counts as reached).
    rtol, atol : float
        Error tolerances of the Dormand-Prince 5(4) integrator (mixed absolute/relative
        per component, in the state's units).
    sea : Sea, optional
        The water the drifter moves in (:mod:`drifter.sea`); None or still water of
        uniform density: the paper's still water. In a moving or stratified sea the
        plant integrates the mechanics in the water's frame, ``(d, v_r, u)`` with ``v_r``
        the velocity relative to the water (drag on it, events on its zero crossings),
        while the actuator is stopped too; the state in and out keeps the absolute
        velocity. Trapped air, the hull and the valve feel the sea's pressure depth, and
        the net buoyancy scales by ``1 - a / g`` in water accelerating at ``a``
        (:mod:`drifter.sea`).
    load : float
        A constant extra downward force [N] beyond the params' (the faults of
        :mod:`drifter.safety.faults`: buoyancy lost to an oil leak, positive; a released drop
        weight, ``-params.drop_weight``). It shifts the neutral point by ``load / k_uF``
        units, so the closed forms still apply; the neutral point may then lie beyond the
        end stops (a drifter that floats or sinks whatever its bladder does).
    """

    name = "exact"

    def __init__(
        self, params: DrifterParams | None = None, rtol: float = 1e-10, atol: float = 1e-10,
        sea: Sea | None = None,
        load: float = 0.0,
    ) -> None:
        self.params = p = params if params is not None else DrifterParams()
        if not (math.isfinite(rtol) and math.isfinite(atol) and rtol > 0 and atol > 0):
            raise ValueError(f"rtol and atol must be positive finite numbers, got {rtol!r}, {atol!r}")
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.load = float(load)
        if not math.isfinite(self.load):
            raise ValueError(f"load must be a finite force [N], got {load!r}")
        self._mech = Mechanics(p)
        self._g = p.k_uF / p.m
        # The actuator in the force's coordinate w = u - neutral_offset + load / k_uF (k_uF w: net force
        # at the surface); the depth-dependent rest of the force as an acceleration.
        self._off = p.neutral_offset - self.load / p.k_uF
        self._extra = (lambda d: p.depth_force(d) / p.m) if p.depth_dependent else None
        # Absolute time [s] at the start of the piece being integrated (the sea's clock).
        self._clock = [0.0]
        self.sea = sea if sea is not None and not sea.still else None
        if self.sea is not None:
            self._other = self._sea_acceleration()
            self._net = self._sea_net()
            self._extra = lambda d: self._other(self._clock[0], d)
            # The valve works against the pressure outside: its depth is the pressure depth.
            self._valve_depth = (lambda t, d: d) if self.sea.water.hydrostatic else self.sea.pressure_depth
        self._min_on = {PUMP: p.pump_min_on, VALVE: p.valve_min_on}
        self._valve = (p.k_pq, p.k_dp, p.dp0)
        self._far = {PUMP: p.u_min - self._off, VALVE: p.u_max - self._off}
        # Time-domain right-hand sides per (velocity sign, device), built once.
        rhs = self._rhs_time if self.sea is None else self._rhs_sea
        self._rhs_cache = {(s, mode): rhs(s, mode) for s in (1.0, -1.0) for mode in (PUMP, VALVE, IDLE)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, params={self.params!r})"

    def step(self, x: object, u_c: float, dt: float, t: float = 0.0) -> np.ndarray:
        """State after holding ``u_c`` for ``dt`` s from time ``t``, the actuator stopped at the start."""
        return self.advance(x, u_c, dt, t=t).x

    def advance(self, x: object, u_c: float, dt: float, actuator: ActuatorState | None = None,
                t: float = 0.0) -> StepReport:
        """Hold the target ``u_c`` [unit] for ``dt`` [s] from state ``x`` (shape (3,)) at time ``t`` [s].

        ``actuator`` is the device state at the start (the previous report's
        ``actuator``; ``None``: every device stopped). ``u_c`` outside the end stops is
        clamped to them. ``t`` matters only in a moving sea. Raises ``ValueError`` on a
        non-finite or ill-shaped state, negative depth, non-finite ``u_c`` or ``dt <= 0``.
        """
        d, v, u, uc, dt = start_state(x, u_c, dt, self.params)
        if d == 0.0 and v < 0.0:
            v = 0.0  # just arrived at the surface: the inelastic stop
        t0 = float(t)
        if self.sea is not None:
            v -= self.sea.velocity(t0, d)  # the water's frame (the water is still at the surface)
        w, wc = u - self._off, uc - self._off
        state = actuator or STOPPED
        log = ModeLog(state.device)
        # The device on, the end of its minimum run [s], whether it heads for this target,
        # whether the target is reached (nothing more moves this sample).
        device = state.device
        until = state.remaining if device != IDLE else 0.0
        aimed = (wc - w) * device > 0.0 or uc == state.target
        # A target met by a minimum run's overshoot stays met while it is held.
        done = device == IDLE and uc == state.target
        t = pump_time = valve_time = travel = 0.0
        clock = self._clock
        for _ in range(_MAX_PIECES):
            if t >= dt:
                break
            clock[0] = t0 + t
            forced = device != IDLE and t < until
            if forced and w == self._far[device]:
                until, forced = t, False  # at the end stop: the minimum run cannot go on
            if forced:
                mode, target, horizon = device, self._far[device], min(until, dt) - t
            else:
                if device != IDLE and aimed and (wc - w) * device <= 0.0:
                    done = True  # a minimum run reached or passed the target: it counts as reached
                if done or w == wc:
                    device = IDLE
                    log.stop()
                    break
                mode = VALVE if wc > w else PUMP
                if mode != device:  # a start
                    device, until, aimed = mode, t + self._min_on[mode], True
                    if until > t:
                        continue
                target, horizon = wc, dt - t
                if (self.params.k_p if mode == PUMP else valve_rate(d, *self._valve)) > 0.0:
                    # A flowing device covers a sub-resolution sliver in no time: snap to
                    # the target, or through a round-off force k_uF w (whose sign changes the
                    # event location would otherwise chase at ever smaller steps) to neutral.
                    if abs(wc - w) <= _U_RES:
                        w = wc
                        continue
                    if abs(w) <= _U_RES and (wc - w) * w <= 0.0:
                        w = 0.0
            elapsed, d, v, w_new = self._move(d, v, w, target, mode, horizon)
            log.add(mode)
            travel += abs(w_new - w)
            w = w_new
            if mode == VALVE:
                valve_time += elapsed
            else:
                pump_time += elapsed
            t += elapsed
        else:
            raise RuntimeError(f"plant: no progress after {_MAX_PIECES} pieces from x={x!r}, u_c={u_c!r}")
        if device != IDLE:
            end = ActuatorState(device, max(0.0, until - dt), uc)
        else:
            end = ActuatorState(IDLE, 0.0, uc) if done and w != wc else STOPPED
        if t < dt:
            clock[0] = t0 + t
            d, v = self._coast(d, v, w, dt - t)
        if self.sea is not None and d > 0.0:
            v += self.sea.velocity(t0 + dt, d)
        return StepReport(
            x=np.array([d, v, uc if w == wc else w + self._off]),
            pump_time=pump_time,
            valve_time=valve_time,
            travel=travel,
            switches=log.switches,
            first_mode=log.first,
            last_mode=log.last,
            starts=log.starts,
            actuator=end,
        )

    # -- actuator stopped -----------------------------------------------------------------

    def _coast(self, d: float, v: float, w: float, duration: float) -> tuple[float, float]:
        """The mechanics with the actuator fixed: closed form, or integrated when the force
        depends on depth."""
        if self._extra is None:
            return self._mech.advance(d, v, w, duration)
        t = 0.0
        start = self._clock[0]
        for _ in range(_MAX_PIECES):
            if t >= duration:
                return d, v
            if d <= 0.0 and v <= 0.0 and w <= 0.0:
                return 0.0, 0.0  # floats (the depth force is zero at the surface)
            self._clock[0] = start + t
            s = _drag_sign(v, self._g * w + self._extra(d), IDLE) or 1.0
            elapsed, (d, v, _), event = self._integrate(self._rhs_cache[s, IDLE], (d, v, w), duration - t,
                                                        self._events(s, 0))
            d, v = _snap(event, d, v)
            t += elapsed
        raise RuntimeError(f"plant: no progress coasting from d={d!r}, v={v!r}")

    # -- actuator moving ------------------------------------------------------------------

    def _move(
        self, d: float, v: float, u: float, uc: float, mode: int, horizon: float
    ) -> tuple[float, float, float, float]:
        """One piece of the moving-actuator phase, at most ``horizon`` s (``u`` in force units).

        Returns ``(elapsed, d, v, u)``; the piece ends at the actuator stop, the horizon,
        or an event (surface contact, lift-off, velocity zero crossing) after which the
        caller continues with a fresh piece.
        """
        p = self.params
        resting = d <= 0.0 and v <= 0.0 and (u < 0.0 or (u <= 0.0 and mode == PUMP))
        if resting:
            return self._move_at_surface(u, uc, mode, horizon)
        force = self._g * u + (self._extra(d) if self._extra is not None else 0.0)
        s = _drag_sign(v, force, mode)
        if mode == PUMP:
            # u is linear in t: the stop time is exact, the integration simply ends there.
            t_stop = (u - uc) / p.k_p
            span = min(t_stop, horizon)
            events = self._events(s, 0)
            elapsed, (d, v, u), event = self._integrate(self._rhs_cache[s, PUMP], (d, v, u), span, events)
            if event == "end" and t_stop <= horizon:
                u = uc
            return elapsed, *_snap(event, d, v), u
        if p.dp0 > 0.0 and (uc - u) <= horizon * valve_rate(max(d + v * horizon, 0.0), *self._valve):
            # The valve probably reaches its target within the sample: integrate over u
            # (u' = f(d) > 0), so the stop is the end of the interval; the end of the sample
            # becomes the event (located only if the prediction was wrong).
            events = (("horizon", 0, horizon, 1.0, True), *self._events(s, 1))
            span, (t, d, v), event = self._integrate(self._rhs_valve_u(s, u), (0.0, d, v), uc - u, events)
            if event == "end":
                return t, *_snap(event, d, v), uc
            return (horizon if event == "horizon" else t), *_snap(event, d, v), u + span
        events = (("stop", 2, uc, 1.0, True), *self._events(s, 0))
        elapsed, (d, v, u_end), event = self._integrate(self._rhs_cache[s, VALVE], (d, v, u), horizon, events)
        return elapsed, *_snap(event, d, v), (uc if event == "stop" else u_end)

    def _integrate(self, rhs, y, span, events):  # noqa: ANN001, ANN202 - hot path, plain floats
        return integrate(rhs, y, span, events, self.rtol, self.atol)

    def _events(self, s: float, offset: int) -> tuple[tuple[str, int, float, float, bool], ...]:
        events = _mechanical_events(s, offset)
        if self.sea is not None and s > 0.0:
            # In a moving sea the depth is not monotone on a piece: a sinking one may surface too.
            return (("surface", offset, 0.0, -1.0, False), *events)
        return events

    def _move_at_surface(
        self, u: float, uc: float, mode: int, horizon: float
    ) -> tuple[float, float, float, float]:
        """Floating at the surface (``u <= 0``) while the actuator moves: ``u`` is linear in t."""
        p = self.params
        if mode == PUMP:  # more buoyancy: keeps floating
            t_stop = (u - uc) / p.k_p
            if t_stop <= horizon:
                return t_stop, 0.0, 0.0, uc
            return horizon, 0.0, 0.0, u - p.k_p * horizon
        rate = p.valve_rate(0.0)
        goal = min(uc, 0.0)  # lift-off at u = 0 if the target is beyond it
        if rate <= 0.0:
            return horizon, 0.0, 0.0, u  # valve open, no pressure difference: no flow
        t_goal = (goal - u) / rate
        if t_goal <= horizon:
            return t_goal, 0.0, 0.0, goal
        return horizon, 0.0, 0.0, u + rate * horizon

    def _rhs_time(self, s: float, mode: int):  # noqa: ANN202 - internal closure factory
        """``d(d, v, u)/dt`` on a piece with velocity sign ``s`` (drag on its branch)."""
        p = self.params
        g, c, extra = self._g, p.k / p.m, self._extra
        du = {PUMP: lambda d: -p.k_p, IDLE: lambda d: 0.0}.get(
            mode, lambda d: valve_rate(d, p.k_pq, p.k_dp, p.dp0))
        if mode == PUMP and extra is None:
            kp = -p.k_p

            def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
                return v, g * u - drag_on_branch(v, c, s), kp
        elif mode == VALVE and extra is None:
            kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0

            def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
                return v, g * u - drag_on_branch(v, c, s), valve_rate(d, kpq, kdp, dp0)
        else:
            force = extra or (lambda d: 0.0)

            def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
                return v, g * u + force(d) - drag_on_branch(v, c, s), du(d)

        return rhs

    # -- in a sea -------------------------------------------------------------------------

    def _sea_acceleration(self):  # noqa: ANN202 - internal closure factory
        """``(t, d) -> (F_depth(p(t, d)) + F_sea(t, d)) / m`` [m/s^2], ``p`` the pressure depth.

        Trapped air and the hull are squeezed by the pressure, not by the depth below the
        moving surface: under swell the two differ.
        """
        p, sea = self.params, self.sea
        force, volume, m = sea.buoyancy_force, p.hull_volume, p.m
        if not p.depth_dependent:
            return lambda t, d: force(t, d, volume) / m
        if sea.water.hydrostatic:
            return lambda t, d: (p.depth_force(d) + force(t, d, volume)) / m
        pressure = sea.pressure_depth
        return lambda t, d: (p.depth_force(pressure(t, d)) + force(t, d, volume)) / m

    def _sea_net(self):  # noqa: ANN202 - internal closure factory
        """``(t, d, w) -> (k_uF w + F_depth + F_sea) / m (1 - a(t, d) / g)`` [m/s^2]: the net buoyancy.

        In water accelerating at ``a`` (positive down) the pressure gradient is ``rho (g -
        a)``, so buoyancy and weight differ by ``1 - a / g`` of their still-water
        difference; the rest of the water's acceleration is carried by the effective mass.
        """
        g, other = self._g, self._other
        if not self.sea.water.accelerates:
            return lambda t, d, w: g * w + other(t, d)
        acceleration = self.sea.acceleration
        return lambda t, d, w: (g * w + other(t, d)) * (1.0 - acceleration(t, d) / G)

    def _rhs_sea(self, s: float, mode: int):  # noqa: ANN202 - internal closure factory
        """``d(d, v_r, u)/dt`` in the water's frame on a piece with relative-velocity sign ``s``."""
        p, clock = self.params, self._clock
        c, water, net, at = p.k / p.m, self.sea.velocity, self._net, self._valve_depth
        du = {PUMP: lambda t, d: -p.k_p, IDLE: lambda t, d: 0.0}.get(
            mode, lambda t, d: valve_rate(at(t, d), p.k_pq, p.k_dp, p.dp0))

        def rhs(tau: float, d: float, vr: float, u: float) -> tuple[float, float, float]:
            t = clock[0] + tau
            return vr + water(t, d), net(t, d, u) - drag_on_branch(vr, c, s), du(t, d)

        return rhs

    def _rhs_valve_u(self, s: float, u0: float):  # noqa: ANN202 - internal closure factory
        """``d(t, d, v)/du`` while the valve is open: time is a state, ``u = u0 + x`` independent.

        Needs ``f(d) > 0`` on the path, guaranteed when ``dp0 > 0`` (then ``f >= f(0)``).
        """
        p = self.params
        g = self._g
        c = p.k / p.m
        kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0
        start = self._clock[0]
        if self.sea is not None:
            water, net, at = self.sea.velocity, self._net, self._valve_depth
        else:
            extra = self._extra or (lambda d: 0.0)
            water, at = (lambda t, d: 0.0), (lambda t, d: d)

            def net(t: float, d: float, w: float) -> float:
                return g * w + extra(d)

        def rhs(x: float, t: float, d: float, v: float) -> tuple[float, float, float]:
            now = start + t
            # A trial stage far above the surface (rejected by error control) must not
            # leave the domain of sqrt: floor the pressure difference.
            inv_f = 1.0 / valve_rate(at(now, d), kpq, kdp, dp0, floor=1e-12)
            return (inv_f, (v + water(now, d)) * inv_f,
                    (net(now, d, u0 + x) - drag_on_branch(v, c, s)) * inv_f)

        return rhs


def _drag_sign(v: float, force: float, mode: int) -> float:
    """Sign of ``v`` on the coming piece: ``v``'s own, else the force's, else the actuator's direction."""
    if v != 0.0:
        return 1.0 if v > 0.0 else -1.0
    if force != 0.0:
        return 1.0 if force > 0.0 else -1.0
    return float(mode)


def _mechanical_events(s: float, offset: int) -> tuple[tuple[str, int, float, float, bool], ...]:
    """Surface contact (rising pieces only: ``d`` is monotone on a piece) and ``v = 0``.

    ``offset`` is the index of ``d`` in the integrated state (0 over t, 1 over u).
    """
    vzero = ("vzero", offset + 1, 0.0, -s, False)
    if s < 0.0:
        return (("surface", offset, 0.0, -1.0, False), vzero)
    return (vzero,)


def _snap(event: str, d: float, v: float) -> tuple[float, float]:
    """Put the event's variable exactly on its value; depth never below 0."""
    if event == "surface":
        return 0.0, 0.0
    if event == "vzero":
        return max(d, 0.0), 0.0
    return max(d, 0.0), v
