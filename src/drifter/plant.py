"""The drifter plant: the exact hybrid pump/valve reference and two paper-style variants.

State ``x = [d, v, u]``: depth [m, positive down, ``d >= 0``], vertical velocity
[m/s, positive down] and actuator output ``u`` [unit, positive sinks]. Over one
sample of length ``dt`` the plant holds the controller's target ``u_c``::

    dd/dt = v
    dv/dt = (k_uF u - k v |v|) / m
    du/dt = +f(d)   (valve open)  while u < u_c
          = -k_p    (pump on)     while u > u_c
          = 0                     once u == u_c

Plants
------
``Plant`` ("exact", the reference)
    The actuator stops exactly when it reaches ``u_c`` inside the sample (pump:
    analytically, ``(u - u_c) / k_p``; valve: when the stop is predicted within the
    sample the valve phase is integrated with ``u`` as the independent variable,
    ``dt/du = 1 / f(d)``, so the stop is the end of the interval and the end of the
    sample is the located event; otherwise over t with the stop as the located
    event), so the pump and valve never chatter and never run together.
    While the actuator is stopped the mechanics ``m v' = F - k v|v|`` with constant
    ``F`` are solved in closed form (tanh / tan / ``1/(1 + c t)`` branches, distance as
    log cosh / log cos / log), including the time the velocity crosses zero and the
    time the drifter reaches the surface. While the actuator moves, an adaptive
    Dormand-Prince 5(4) integrator with error control is used, and every event
    (actuator stop, velocity zero crossing, surface contact) is located by re-stepping
    from the start of the step that contains it (Newton with bisection safeguard), so
    the right-hand side is smooth on every integrated piece (``v|v|`` is replaced by
    ``s v^2`` with the sign ``s`` of the piece).
``SgnPlant`` ("sgn")
    Eq. (8) literally, ``sgn`` switching, integrated by fixed-step RK4 (option ``h``,
    default 0.01 s) as the paper did in Simulink: the actuator chatters around ``u_c``
    and the pump/valve reversals inside a sample are counted in ``switches``.
``SigmoidPlant`` ("sigmoid")
    Eq. (15) with ``S(x) = tanh(ks x / 2)`` (option ``ks``, default 100) for the
    actuator and for the drag sign. The single target is mapped to the two inputs as
    ``u_v = max(u_c, x3)``, ``u_p = min(u_c, x3)``: the idle input equals the actuator
    output, as the complementarity constraint ``(u_v - x3)(u_p - x3) = 0`` demands, so
    its sigmoid term is ``S(0) = 0``. Setting ``u_v = u_p = u_c`` would be wrong: both
    terms would then be active at once (``S(u_c - x3) f(d) - S(x3 - u_c) k_p``, e.g. with
    ``u_c > x3`` the valve term and a negative "pump" term add up to
    ``S(u_c - x3) (f(d) + k_p)``), i.e. both rates summed, faster than either device.
    Integrated by adaptive Dormand-Prince 5(4) (the sigmoid makes it stiff near the
    target: ``ks k_p / 2 ~ 400 /s``, beyond fixed-step RK4 stability at 0.01 s).

Choices where the paper is silent (see ``docs/plant.md``)
--------------------------------------------------------
- ``u_c`` outside ``[u_min, u_max]`` is clamped to the end stops: the bladder cannot
  move past them, the device runs until the stop and halts there.
- Surface: ``d >= 0``. A drifter at ``d = 0`` with ``k_uF u <= 0`` (net force up or
  zero) and ``v <= 0`` floats: it rests at ``d = 0, v = 0``. A rising drifter that
  reaches ``d = 0`` stops there inelastically (``v = 0``): the hull breaches the
  surface and the momentum is absorbed (no bounce, no flying). It leaves the surface
  as soon as ``k_uF u > 0``: the instant the valve drives ``u`` above 0 (located
  exactly inside the sample) or at once if ``u > 0`` already. An input state at the
  surface with ``v < 0`` is treated as having just arrived: ``v`` is set to 0.
- The valve rate is ``f(d) = params.valve_rate(d)``; if it is zero (``dp0 <= 0`` and a
  shallow drifter) the valve is open but passes no oil: time counts as valve time.
- The variants (sgn, sigmoid) enforce the surface by projection after every
  integrator step (``d < 0`` -> ``d = 0, v = 0``), which is accurate to one step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drifter.params import DrifterParams

__all__ = [
    "Plant",
    "SgnPlant",
    "SigmoidPlant",
    "StepReport",
    "make_plant",
    "plant_names",
]

_LN2 = math.log(2.0)

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980), FSAL.
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# Error weights: 5th-order minus embedded 4th-order solution.
_E1, _E3, _E4, _E5, _E6, _E7 = (
    71 / 57600,
    -71 / 16695,
    71 / 1920,
    -17253 / 339200,
    22 / 525,
    -1 / 40,
)

VALVE, PUMP, IDLE = 1, -1, 0
# Actuator resolution [unit]: closer than this to the target counts as there, and closer
# than this to 0 as neutral. Far below any flow sensor; it keeps the event location from
# chasing velocity sign changes of a force at round-off level (k_uF * 1e-12 ~ 1e-14 N).
_U_RES = 1e-12
# Pieces per sample (events: v = 0, surface, lift-off, stop): a handful in practice.
_MAX_PIECES = 1000


@dataclass(frozen=True, slots=True)
class StepReport:
    """What happened over one sample.

    Attributes
    ----------
    x : ndarray, shape (3,)
        State at the end of the sample: depth m, velocity m/s, actuator unit.
    pump_time, valve_time : float
        Time [s] the pump ran / the valve was open during the sample.
    travel : float
        Actuator path length ``integral |du/dt| dt`` over the sample [unit].
    switches : int
        Pump <-> valve reversals inside the sample (0 for the exact plant).
    first_mode, last_mode : int
        First / last device active in the sample: +1 valve, -1 pump, 0 none.
    """

    x: np.ndarray
    pump_time: float
    valve_time: float
    travel: float
    switches: int
    first_mode: int
    last_mode: int


# -- input validation ----------------------------------------------------------------------


def _check_inputs(x: object, u_c: object, dt: object) -> tuple[float, float, float, float, float]:
    """Validate ``(x, u_c, dt)``; return ``d, v, u, u_c, dt`` as floats."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"state x must have shape (3,) [depth, velocity, actuator], got {arr.shape}")
    d, v, u = arr.tolist()  # plain floats: the integrators below are pure Python
    if not (math.isfinite(d) and math.isfinite(v) and math.isfinite(u)):
        raise ValueError(f"state x must be finite, got {[d, v, u]}")
    if d < 0.0:
        raise ValueError(f"depth x[0] must be >= 0 m (positive down), got {d!r}")
    try:
        uc = float(u_c)  # type: ignore[arg-type]
        step = float(dt)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"u_c and dt must be numbers, got u_c={u_c!r}, dt={dt!r}") from None
    if not math.isfinite(uc):
        raise ValueError(f"actuator target u_c must be finite, got {uc!r}")
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"time step dt must be a positive finite number [s], got {step!r}")
    return d, v, u, uc, step


def _check_actuator(u: float, p: DrifterParams) -> float:
    """An actuator output beyond the end stops is impossible: refuse it (tiny round-off is clipped)."""
    slack = 1e-9 * (p.u_max - p.u_min)
    if u < p.u_min - slack or u > p.u_max + slack:
        raise ValueError(
            f"actuator x[2] = {u!r} is outside the end stops [{p.u_min}, {p.u_max}] unit"
        )
    return min(max(u, p.u_min), p.u_max)


# -- closed-form mechanics for a constant actuator -------------------------------------------


def _start(x: object, u_c: object, dt: object, p: DrifterParams) -> tuple[float, float, float, float, float]:
    """Validated ``d, v, u, u_c, dt``; ``u_c`` clamped to the actuator's end stops."""
    d, v, u, uc, dt = _check_inputs(x, u_c, dt)
    return d, v, _check_actuator(u, p), min(max(uc, p.u_min), p.u_max), dt


def _logcosh(z: float) -> float:
    """``log(cosh(z))`` without overflow."""
    z = abs(z)
    return z + math.log1p(math.exp(-2.0 * z)) - _LN2


class _Mechanics:
    """Closed-form solutions of ``v' = a - c v|v|`` (``a = k_uF u / m``, ``c = k / m``).

    In the frame ``w = s v`` with ``s = sign(a)`` the equation is ``w' = A - c w|w|``,
    ``A = |a| > 0``. With ``wt = sqrt(A / c)`` (terminal speed) and ``lam = sqrt(A c)``:

    - ``w >= 0`` (moving with the force): ``w = wt tanh(lam t + phi)`` (or coth above
      ``wt``); by the addition theorem ``w = wt (T + r) / (1 + r T)``, ``T = tanh(lam t)``,
      ``r = w0 / wt``, and the distance is ``(log cosh(lam t) + log1p(r T)) / c``.
    - ``w < 0`` (against the force): ``w = wt tan(lam t + phi)``, ``phi = atan(w0 / wt)``,
      until ``w = 0`` at ``t0 = -phi / lam``; distance ``log(cos phi / cos(lam t + phi)) / c``.
    - ``a = 0``: ``v = v0 / (1 + c |v0| t)``, distance ``sign(v0) log1p(c |v0| t) / c``.
    """

    def __init__(self, p: DrifterParams) -> None:
        self.c = p.k / p.m
        self.g = p.k_uF / p.m  # acceleration per actuator unit [m/s^2/unit]

    def advance(self, d: float, v: float, u: float, duration: float) -> tuple[float, float]:
        """State ``(d, v)`` after ``duration`` s with the actuator fixed at ``u``, surface included."""
        c = self.c
        a = self.g * u
        remaining = duration
        for _ in range(8):  # at most: opposing -> v = 0 -> surface -> leave -> free
            if remaining <= 0.0:
                break
            if d <= 0.0 and v <= 0.0:
                d, v = 0.0, 0.0
                if a <= 0.0:
                    return 0.0, 0.0  # floats at the surface
            if a == 0.0:
                return self._coast(d, v, remaining)
            s = 1.0 if a > 0.0 else -1.0
            big_a = abs(a)
            wt = math.sqrt(big_a / c)
            lam = math.sqrt(big_a * c)
            w = s * v
            if w < 0.0:
                rho = w / wt
                phi = math.atan(rho)
                t0 = -phi / lam
                if s > 0.0:  # rising against a sinking force: may reach the surface first
                    e_cd = c * d
                    if 2.0 * e_cd <= math.log1p(rho * rho):
                        ratio = min(1.0, math.exp(e_cd) / math.sqrt(1.0 + rho * rho))
                        t_hit = (-math.acos(ratio) - phi) / lam
                        if t_hit <= remaining:
                            d, v = 0.0, 0.0
                            remaining -= max(t_hit, 0.0)
                            continue
                if t0 >= remaining:
                    # tan(lam t + phi) by the addition theorem: cos(phi) = 1/sqrt(1 + rho^2)
                    # is never formed, so a tiny force (|rho| huge) keeps full precision.
                    tau = lam * remaining
                    disp = -math.log(math.cos(tau) - rho * math.sin(tau)) / c
                    tan_tau = math.tan(tau)
                    w_end = wt * (tan_tau + rho) / (1.0 - rho * tan_tau)
                    return max(d + s * disp, 0.0), s * w_end
                disp = -0.5 * math.log1p(rho * rho) / c
                d = max(d + s * disp, 0.0)
                v = 0.0
                remaining -= t0
                continue
            r = w / wt
            if s < 0.0:  # rising with the force: the surface may come first
                t_hit = self._surface_time_with_force(d, r, lam)
                if t_hit <= remaining:
                    return 0.0, 0.0  # stops inelastically and floats (a < 0)
            tau = lam * remaining
            big_t = math.tanh(tau)
            w_end = wt * (big_t + r) / (1.0 + r * big_t)
            disp = (_logcosh(tau) + math.log1p(r * big_t)) / c
            return max(d + s * disp, 0.0), s * w_end
        return d, v

    def _surface_time_with_force(self, d: float, r: float, lam: float) -> float:
        """Time to rise the distance ``d`` on the tanh branch (``r = w0 / wt >= 0``).

        Solves ``cosh(lam t) + r sinh(lam t) = exp(c d)`` for ``y = exp(lam t)``:
        ``(1 + r) y^2 - 2 E y + (1 - r) = 0``, written with ``q = exp(-c d)`` to avoid overflow.
        """
        cd = self.c * d
        q = math.exp(-cd)
        log_y = cd + math.log1p(math.sqrt(max(0.0, 1.0 - (1.0 - r * r) * q * q))) - math.log1p(r)
        return max(log_y, 0.0) / lam

    def _coast(self, d: float, v: float, duration: float) -> tuple[float, float]:
        """Zero net force: ``v = v0 / (1 + c |v0| t)``; a rising drifter may reach the surface."""
        if v == 0.0:
            return d, 0.0
        c = self.c
        speed = abs(v)
        reach = math.log1p(c * speed * duration) / c  # distance covered in ``duration``
        if v < 0.0 and reach >= d:
            return 0.0, 0.0
        disp = math.copysign(reach, v)
        return max(d + disp, 0.0), v / (1.0 + c * speed * duration)


# -- the exact plant -------------------------------------------------------------------------


class Plant:
    """The exact reference plant: the actuator stops exactly at its target (no chattering).

    Parameters
    ----------
    params : DrifterParams, optional
        Paper values by default.
    rtol, atol : float
        Error tolerances of the Dormand-Prince 5(4) integrator used while the actuator
        moves (mixed absolute/relative per component, in the state's units).
    """

    name = "exact"

    def __init__(
        self, params: DrifterParams | None = None, rtol: float = 1e-10, atol: float = 1e-10
    ) -> None:
        self.params = params if params is not None else DrifterParams()
        if not (math.isfinite(rtol) and math.isfinite(atol) and rtol > 0 and atol > 0):
            raise ValueError(f"rtol and atol must be positive finite numbers, got {rtol!r}, {atol!r}")
        self.rtol = float(rtol)
        self.atol = float(atol)
        self._mech = _Mechanics(self.params)
        # Time-domain right-hand sides per (velocity sign, device), built once.
        self._rhs_cache = {(s, mode): self._rhs_time(s, mode) for s in (1.0, -1.0) for mode in (PUMP, VALVE)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, params={self.params!r})"

    def step(self, x: object, u_c: float, dt: float) -> np.ndarray:
        """State after holding ``u_c`` for ``dt`` s: ``advance(x, u_c, dt).x``."""
        return self.advance(x, u_c, dt).x

    def advance(self, x: object, u_c: float, dt: float) -> StepReport:
        """Hold the target ``u_c`` [unit] for ``dt`` [s] from state ``x`` (shape (3,)).

        ``u_c`` outside the end stops is clamped to them. Raises ``ValueError`` on a
        non-finite or ill-shaped state, negative depth, non-finite ``u_c`` or ``dt <= 0``.
        """
        p = self.params
        d, v, u, uc, dt = _start(x, u_c, dt, p)
        if d == 0.0 and v < 0.0:
            v = 0.0  # just arrived at the surface: the inelastic stop
        t = 0.0
        pump_time = valve_time = 0.0
        u_start = u
        mode = IDLE
        for _ in range(_MAX_PIECES):
            if t >= dt or u == uc:
                break
            mode = VALVE if uc > u else PUMP
            if (p.k_p if mode == PUMP else p.valve_rate(d)) > 0.0:
                # A flowing device covers a sub-resolution sliver in no time: snap to the
                # target, or through a round-off force k_uF u (whose sign changes the event
                # location would otherwise chase at ever smaller time steps) to neutral.
                if abs(uc - u) <= _U_RES:
                    u = uc
                    break
                if abs(u) <= _U_RES and (uc - u) * u <= 0.0:
                    u = 0.0
            t_new, d, v, u = self._move(d, v, u, uc, mode, dt - t)
            if mode == VALVE:
                valve_time += t_new
            else:
                pump_time += t_new
            t += t_new
        else:
            raise RuntimeError(f"plant: no progress after {_MAX_PIECES} pieces from x={x!r}, u_c={u_c!r}")
        if t < dt:
            d, v = self._mech.advance(d, v, u, dt - t)
        return StepReport(
            x=np.array([d, v, u]),
            pump_time=pump_time,
            valve_time=valve_time,
            travel=abs(u - u_start),
            switches=0,
            first_mode=mode,
            last_mode=mode,
        )

    # -- actuator moving ------------------------------------------------------------------

    def _move(
        self, d: float, v: float, u: float, uc: float, mode: int, horizon: float
    ) -> tuple[float, float, float, float]:
        """One piece of the moving-actuator phase, at most ``horizon`` s.

        Returns ``(elapsed, d, v, u)``; the piece ends at the actuator stop, the horizon,
        or an event (surface contact, lift-off, velocity zero crossing) after which the
        caller continues with a fresh piece.
        """
        p = self.params
        resting = d <= 0.0 and v <= 0.0 and (u < 0.0 or (u <= 0.0 and mode == PUMP))
        if resting:
            return self._move_at_surface(u, uc, mode, horizon)
        s = _drag_sign(v, u, mode)
        if mode == PUMP:
            # u is linear in t: the stop time is exact, the integration simply ends there.
            t_stop = (u - uc) / p.k_p
            span = min(t_stop, horizon)
            events = _mechanical_events(s, 0)
            elapsed, (d, v, u), event = self._integrate(self._rhs_cache[s, PUMP], (d, v, u), span, events)
            if event == "end" and t_stop <= horizon:
                u = uc
            return elapsed, *_snap(event, d, v), u
        if p.dp0 > 0.0 and (uc - u) <= horizon * p.valve_rate(max(d + v * horizon, 0.0)):
            # The valve probably reaches its target within the sample: integrate over u
            # (u' = f(d) > 0), so the stop is the end of the interval; the end of the sample
            # becomes the event (located only if the prediction was wrong).
            events = (("horizon", 0, horizon, 1.0, True), *_mechanical_events(s, 1))
            span, (t, d, v), event = self._integrate(self._rhs_valve_u(s, u), (0.0, d, v), uc - u, events)
            if event == "end":
                return t, *_snap(event, d, v), uc
            return (horizon if event == "horizon" else t), *_snap(event, d, v), u + span
        events = (("stop", 2, uc, 1.0, True), *_mechanical_events(s, 0))
        elapsed, (d, v, u_end), event = self._integrate(self._rhs_cache[s, VALVE], (d, v, u), horizon, events)
        return elapsed, *_snap(event, d, v), (uc if event == "stop" else u_end)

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
        """``d(d, v, u)/dt`` on a piece with velocity sign ``s`` (``v|v| = s v^2``)."""
        p = self.params
        g = p.k_uF / p.m
        sc = s * p.k / p.m
        if mode == PUMP:
            kp = -p.k_p

            def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
                return v, g * u - sc * v * v, kp
        else:
            kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0

            def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
                q = kdp * d + dp0
                return v, g * u - sc * v * v, (kpq * math.sqrt(q) if q > 0.0 else 0.0)

        return rhs

    def _rhs_valve_u(self, s: float, u0: float):  # noqa: ANN202 - internal closure factory
        """``d(t, d, v)/du`` while the valve is open: time is a state, ``u = u0 + x`` independent.

        Needs ``f(d) > 0`` on the path, guaranteed when ``dp0 > 0`` (then ``f >= f(0)``).
        """
        p = self.params
        g = p.k_uF / p.m
        sc = s * p.k / p.m
        kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0

        def rhs(x: float, t: float, d: float, v: float) -> tuple[float, float, float]:
            # A trial stage far above the surface (rejected by error control) must not
            # leave the domain of sqrt: floor the pressure difference.
            inv_f = 1.0 / (kpq * math.sqrt(max(kdp * d + dp0, 1e-12)))
            return inv_f, v * inv_f, (g * (u0 + x) - sc * v * v) * inv_f

        return rhs

    def _integrate(self, rhs, y, span, events):  # noqa: ANN001, ANN202
        """Adaptive DP5(4) over ``span`` of the independent variable, ending at the first event.

        ``events`` are ``(name, index, target, sign, inclusive)``: the event fires when
        ``sign * (y[index] - target) > 0`` (or ``== 0`` if inclusive) at the end of an
        accepted step; it is then located inside that step by :func:`_locate`, the
        earliest of several wins. Returns ``(elapsed, y, name)``, name ``"end"`` if none.
        """
        rtol, atol = self.rtol, self.atol
        k1 = rhs(0.0, *y)
        x = 0.0
        h = span
        while True:
            last = h >= span - x
            if last:
                h = span - x
            y1, k7, err = _dp5_step(rhs, x, y, k1, h, rtol, atol)
            if err > 1.0:
                h *= max(0.2, 0.9 * err**-0.2)
                continue
            hits = [
                (name, i, target)
                for name, i, target, sign, inclusive in events
                if sign * (y1[i] - target) > 0.0 or (inclusive and y1[i] == target)
            ]
            if hits:
                located = [(*_locate(rhs, x, y, k1, h, y1, i, target), name) for name, i, target in hits]
                tau, y_ev, name = min(located, key=lambda item: item[0])
                return x + tau, y_ev, name
            y, k1 = y1, k7
            if last:
                return span, y, "end"
            x += h
            h *= min(5.0, 0.9 * err**-0.2) if err > 0.0 else 5.0


def _drag_sign(v: float, u: float, mode: int) -> float:
    """Sign of ``v`` on the coming piece: ``v``'s own, else the force's, else the actuator's direction."""
    if v != 0.0:
        return 1.0 if v > 0.0 else -1.0
    if u != 0.0:
        return 1.0 if u > 0.0 else -1.0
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


def _dp5_step(rhs, x, y, k1, h, rtol, atol):  # noqa: ANN001, ANN202 - hot path, plain floats
    """One Dormand-Prince 5(4) step of ``dy/dx = rhs(x, *y)`` from ``x``: ``(y_new, f(y_new), err)``.

    ``err`` is the RMS of the embedded error estimate scaled by ``atol + rtol |y|``.
    """
    d, v, u = y
    a1, b1, c1 = k1
    a2, b2, c2 = rhs(x + 0.2 * h, d + h * _A21 * a1, v + h * _A21 * b1, u + h * _A21 * c1)
    a3, b3, c3 = rhs(
        x + 0.3 * h,
        d + h * (_A31 * a1 + _A32 * a2),
        v + h * (_A31 * b1 + _A32 * b2),
        u + h * (_A31 * c1 + _A32 * c2),
    )
    a4, b4, c4 = rhs(
        x + 0.8 * h,
        d + h * (_A41 * a1 + _A42 * a2 + _A43 * a3),
        v + h * (_A41 * b1 + _A42 * b2 + _A43 * b3),
        u + h * (_A41 * c1 + _A42 * c2 + _A43 * c3),
    )
    a5, b5, c5 = rhs(
        x + h * (8 / 9),
        d + h * (_A51 * a1 + _A52 * a2 + _A53 * a3 + _A54 * a4),
        v + h * (_A51 * b1 + _A52 * b2 + _A53 * b3 + _A54 * b4),
        u + h * (_A51 * c1 + _A52 * c2 + _A53 * c3 + _A54 * c4),
    )
    a6, b6, c6 = rhs(
        x + h,
        d + h * (_A61 * a1 + _A62 * a2 + _A63 * a3 + _A64 * a4 + _A65 * a5),
        v + h * (_A61 * b1 + _A62 * b2 + _A63 * b3 + _A64 * b4 + _A65 * b5),
        u + h * (_A61 * c1 + _A62 * c2 + _A63 * c3 + _A64 * c4 + _A65 * c5),
    )
    dn = d + h * (_B1 * a1 + _B3 * a3 + _B4 * a4 + _B5 * a5 + _B6 * a6)
    vn = v + h * (_B1 * b1 + _B3 * b3 + _B4 * b4 + _B5 * b5 + _B6 * b6)
    un = u + h * (_B1 * c1 + _B3 * c3 + _B4 * c4 + _B5 * c5 + _B6 * c6)
    k7 = rhs(x + h, dn, vn, un)
    a7, b7, c7 = k7
    ed = h * (_E1 * a1 + _E3 * a3 + _E4 * a4 + _E5 * a5 + _E6 * a6 + _E7 * a7)
    ev = h * (_E1 * b1 + _E3 * b3 + _E4 * b4 + _E5 * b5 + _E6 * b6 + _E7 * b7)
    eu = h * (_E1 * c1 + _E3 * c3 + _E4 * c4 + _E5 * c5 + _E6 * c6 + _E7 * c7)
    sd = atol + rtol * max(abs(d), abs(dn))
    sv = atol + rtol * max(abs(v), abs(vn))
    su = atol + rtol * max(abs(u), abs(un))
    err = math.sqrt(((ed / sd) ** 2 + (ev / sv) ** 2 + (eu / su) ** 2) / 3.0)
    return (dn, vn, un), k7, err


def _locate(rhs, x0, y0, k1, h, y1, index, target):  # noqa: ANN001, ANN202
    """Offset ``tau`` in ``[0, h]`` from ``x0`` where component ``index`` equals ``target``.

    The solution at ``tau`` is one DP5 step of length ``tau`` from ``y0`` (as accurate as
    the accepted step of length ``h``). Newton on ``tau`` with the component's time
    derivative from the right-hand side, safeguarded by bisection on the bracket.
    Returns ``(tau, y(tau))``.
    """
    g_lo = y0[index] - target
    g_hi = y1[index] - target
    if g_hi == 0.0:
        return h, y1
    lo, hi = 0.0, h
    if g_lo == 0.0:
        # The piece starts on the indicator's zero (leaving the surface, or from v = 0):
        # the wanted root is the later one. Probe towards 0 for a point of the opposite
        # sign to bracket it (near 0 the indicator has the sign of the motion).
        probe = h
        for _ in range(60):
            probe *= 0.5
            y_probe, _, _ = _dp5_step(rhs, x0, y0, k1, probe, 1.0, 1.0)
            g_probe = y_probe[index] - target
            if g_probe * g_hi < 0.0:
                lo, g_lo = probe, g_probe
                break
        else:
            return probe, y_probe  # no return before 1e-18 h: the event is at the start
    tau = lo + (hi - lo) * g_lo / (g_lo - g_hi)
    y_tau = y1
    for _ in range(60):
        if not (lo < tau < hi):
            tau = 0.5 * (lo + hi)
        y_tau, k_tau, _ = _dp5_step(rhs, x0, y0, k1, tau, 1.0, 1.0)
        g = y_tau[index] - target
        if g == 0.0:
            break
        if (g > 0.0) == (g_lo > 0.0):
            lo, g_lo = tau, g
        else:
            hi = tau
        slope = k_tau[index]
        if slope == 0.0:
            tau = 0.5 * (lo + hi)
            continue
        correction = g / slope
        if abs(correction) <= 1e-14 * h or hi - lo <= 1e-14 * h:
            break  # the state error left is |correction * slope| = |g|: negligible
        tau -= correction
    return tau, y_tau


# -- paper-style variants ----------------------------------------------------------------------


def _project_surface(d: float, v: float) -> tuple[float, float]:
    """Surface by projection: a drifter above ``d = 0`` (or rising at it) is put at rest on it."""
    if d < 0.0 or (d == 0.0 and v < 0.0):
        return 0.0, 0.0
    return d, v


class _ModeLog:
    """Running record of which device was active, for switch counting."""

    __slots__ = ("first", "last", "switches")

    def __init__(self) -> None:
        self.first = IDLE
        self.last = IDLE
        self.switches = 0

    def add(self, mode: int) -> None:
        if mode == IDLE:
            return
        if self.first == IDLE:
            self.first = mode
        elif mode != self.last:
            self.switches += 1
        self.last = mode


class SgnPlant(Plant):
    """Eq. (8) literally: ``sgn`` switching, fixed-step RK4 (the paper's Simulink setting).

    The actuator overshoots ``u_c`` within an integrator step and the other device takes
    over: it chatters around the target, at the integrator's step ``h``. Each pump/valve
    reversal inside a sample is counted in ``StepReport.switches``. Because the RK4
    stages near the target evaluate both branches of ``sgn``, the device of a sub-step
    is the one whose net effect it shows: valve if ``u`` rose over it, pump if it fell
    (this is also how ``pump_time`` and ``valve_time`` are attributed).

    Parameters
    ----------
    params : DrifterParams, optional
    h : float
        Integrator step [s]; a sample of ``dt`` is split into ``ceil(dt / h)`` equal steps.
    """

    name = "sgn"

    def __init__(self, params: DrifterParams | None = None, h: float = 0.01) -> None:
        super().__init__(params)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"integrator step h must be a positive finite number [s], got {h!r}")
        self.h = float(h)

    def advance(self, x: object, u_c: float, dt: float) -> StepReport:
        p = self.params
        d, v, u, uc, dt = _start(x, u_c, dt, p)
        d, v = _project_surface(d, v)
        m, k, kuf, kp = p.m, p.k, p.k_uF, p.k_p
        kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0

        def rhs(d: float, v: float, u: float) -> tuple[float, float, float]:
            e = uc - u
            if e > 0.0:
                q = kdp * d + dp0
                du = kpq * math.sqrt(q) if q > 0.0 else 0.0
            elif e < 0.0:
                du = -kp
            else:
                du = 0.0
            return v, (kuf * u - k * v * abs(v)) / m, du

        n = max(1, math.ceil(dt / self.h - 1e-9))
        h = dt / n
        log = _ModeLog()
        pump_time = valve_time = travel = 0.0
        for _ in range(n):
            a1, b1, c1 = rhs(d, v, u)
            a2, b2, c2 = rhs(d + 0.5 * h * a1, v + 0.5 * h * b1, u + 0.5 * h * c1)
            a3, b3, c3 = rhs(d + 0.5 * h * a2, v + 0.5 * h * b2, u + 0.5 * h * c2)
            a4, b4, c4 = rhs(d + h * a3, v + h * b3, u + h * c3)
            d += h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0
            v += h * (b1 + 2.0 * b2 + 2.0 * b3 + b4) / 6.0
            u_new = min(max(u + h * (c1 + 2.0 * c2 + 2.0 * c3 + c4) / 6.0, p.u_min), p.u_max)
            # The RK4 stages mix the devices near the target; the sub-step's device is
            # the one whose net effect it shows.
            mode = VALVE if u_new > u else (PUMP if u_new < u else IDLE)
            log.add(mode)
            if mode == VALVE:
                valve_time += h
            elif mode == PUMP:
                pump_time += h
            travel += abs(u_new - u)
            u = u_new
            d, v = _project_surface(d, v)
        return StepReport(
            x=np.array([d, v, u]),
            pump_time=pump_time,
            valve_time=valve_time,
            travel=travel,
            switches=log.switches,
            first_mode=log.first,
            last_mode=log.last,
        )


class SigmoidPlant(Plant):
    """Eq. (15): ``sgn`` replaced by ``S(x) = tanh(ks x / 2)`` in the actuator and the drag.

    The single target maps to ``u_v = max(u_c, x3)``, ``u_p = min(u_c, x3)`` (the idle
    input equals ``x3``, so its term vanishes; see the module docstring for why
    ``u_v = u_p = u_c`` would add both rates). The actuator approaches ``u_c``
    asymptotically with rate ``ks/2 * f(d)`` or ``ks/2 * k_p`` [1/s] near the target.

    ``pump_time`` and ``valve_time`` are the equivalent full-rate times
    ``integral S(.) dt`` (a sigmoid device is throttled, not on/off); a device counts
    as active for ``first_mode``/``last_mode``/``switches`` when its ``S`` exceeds 1 %.

    Parameters
    ----------
    params : DrifterParams, optional
    ks : float
        Sigmoid steepness (paper: 100) [1/unit in the actuator, s/m in the drag].
    rtol, atol : float
        Tolerances of the adaptive Dormand-Prince 5(4) integrator.
    """

    name = "sigmoid"

    def __init__(
        self,
        params: DrifterParams | None = None,
        ks: float = 100.0,
        rtol: float = 1e-8,
        atol: float = 1e-9,
    ) -> None:
        super().__init__(params, rtol=rtol, atol=atol)
        if not (math.isfinite(ks) and ks > 0):
            raise ValueError(f"sigmoid steepness ks must be a positive finite number, got {ks!r}")
        self.ks = float(ks)

    def advance(self, x: object, u_c: float, dt: float) -> StepReport:
        p = self.params
        d, v, u, uc, dt = _start(x, u_c, dt, p)
        d, v = _project_surface(d, v)
        m, k, kuf, kp = p.m, p.k, p.k_uF, p.k_p
        kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0
        half_ks = 0.5 * self.ks
        tanh = math.tanh

        def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
            q = kdp * d + dp0
            f = kpq * math.sqrt(q) if q > 0.0 else 0.0
            u_v = uc if uc > u else u
            u_p = uc if uc < u else u
            du = tanh(half_ks * (u_v - u)) * f - tanh(half_ks * (u - u_p)) * kp
            return v, (kuf * u - k * v * v * tanh(half_ks * v)) / m, du

        def duties(u: float) -> tuple[float, float]:
            """``(S_valve, S_pump)`` at actuator output ``u``."""
            return max(0.0, tanh(half_ks * (uc - u))), max(0.0, tanh(half_ks * (u - uc)))

        log = _ModeLog()
        pump_time = valve_time = travel = 0.0
        y = (d, v, u)
        k1 = rhs(0.0, *y)
        t = 0.0
        h = min(dt, 0.01)
        sv0, sp0 = duties(u)
        while t < dt:
            last = h >= dt - t
            if last:
                h = dt - t
            y1, k7, err = _dp5_step(rhs, t, y, k1, h, self.rtol, self.atol)
            if err > 1.0:
                h *= max(0.2, 0.9 * err**-0.2)
                continue
            log.add(VALVE if sv0 > 0.01 else (PUMP if sp0 > 0.01 else IDLE))
            u_new = min(max(y1[2], p.u_min), p.u_max)
            sv1, sp1 = duties(u_new)
            valve_time += 0.5 * h * (sv0 + sv1)
            pump_time += 0.5 * h * (sp0 + sp1)
            travel += abs(u_new - y[2])
            d_new, v_new = _project_surface(y1[0], y1[1])
            y = (d_new, v_new, u_new)
            k1 = k7 if (d_new, v_new, u_new) == y1 else rhs(t + h, *y)
            sv0, sp0 = sv1, sp1
            t = dt if last else t + h
            h *= min(5.0, 0.9 * err**-0.2) if err > 0.0 else 5.0
        return StepReport(
            x=np.array(y),
            pump_time=min(pump_time, dt),
            valve_time=min(valve_time, dt),
            travel=travel,
            switches=log.switches,
            first_mode=log.first,
            last_mode=log.last,
        )


# -- registry ----------------------------------------------------------------------------------

_PLANTS: dict[str, type[Plant]] = {"exact": Plant, "sgn": SgnPlant, "sigmoid": SigmoidPlant}


def plant_names() -> list[str]:
    """Names accepted by :func:`make_plant`."""
    return list(_PLANTS)


def make_plant(name: str, params: DrifterParams | None = None, **options: float) -> Plant:
    """A plant by name: ``"exact"`` (reference), ``"sgn"`` (eq. 8, RK4) or ``"sigmoid"`` (eq. 15).

    ``options`` go to the constructor (exact: ``rtol``, ``atol``; sgn: ``h``; sigmoid:
    ``ks``, ``rtol``, ``atol``). An unknown name or option raises ``ValueError``.
    """
    try:
        cls = _PLANTS[name]
    except KeyError:
        raise ValueError(f"unknown plant {name!r}; known plants: {plant_names()}") from None
    try:
        return cls(params, **options)
    except TypeError as exc:
        raise ValueError(f"bad option for plant {name!r}: {exc}") from None
