"""The paper-style plant variants: eq. (8) with literal ``sgn`` switching, and eq. (15) smoothed.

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

Both enforce the surface by projection after every integrator step
(:func:`drifter.physics.project_surface`), which is accurate to one step. Both are the
paper's still water: the time ``t`` of :meth:`advance` does not enter them, and a sea
(:mod:`drifter.sea`) is for the exact plant alone.
"""

from __future__ import annotations

import math

import numpy as np

from drifter.params import DrifterParams
from drifter.physics import SIGMOID_STEEPNESS, acceleration, drag_sigmoid, project_surface, valve_rate
from drifter.plant.base import IDLE, PUMP, VALVE, ActuatorState, ModeLog, StepReport, start_state
from drifter.plant.exact import Plant
from drifter.plant.integrator import dp5_step

__all__ = ["SgnPlant", "SigmoidPlant"]


def _projected_start(x: object, u_c: object, dt: object,
                     p: DrifterParams) -> tuple[float, float, float, float, float]:
    """:func:`~drifter.plant.base.start_state` with the surface projected (the variants' rule)."""
    d, v, u, uc, dt = start_state(x, u_c, dt, p)
    d, v = project_surface(d, v)
    return d, v, u, uc, dt


def _ideal_actuator(plant: Plant) -> None:
    """The paper-style variants model its ideal actuator: no minimum on-times."""
    p = plant.params
    if p.pump_min_on > 0.0 or p.valve_min_on > 0.0:
        raise ValueError(f"the {plant.name!r} plant models the paper's ideal actuator; minimum "
                         "on-times (pump_min_on, valve_min_on) need the exact plant")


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
        _ideal_actuator(self)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"integrator step h must be a positive finite number [s], got {h!r}")
        self.h = float(h)

    def advance(self, x: object, u_c: float, dt: float, actuator: ActuatorState | None = None,
                t: float = 0.0) -> StepReport:
        p = self.params
        d, v, u, uc, dt = _projected_start(x, u_c, dt, p)
        m, k, kuf, kp = p.m, p.k, p.k_uF, p.k_p
        kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0
        off, extra = p.neutral_offset, self._extra or (lambda d: 0.0)

        def rhs(d: float, v: float, u: float) -> tuple[float, float, float]:
            e = uc - u
            if e > 0.0:
                du = valve_rate(d, kpq, kdp, dp0)
            elif e < 0.0:
                du = -kp
            else:
                du = 0.0
            return v, acceleration(v, u - off, m, k, kuf) + extra(d), du

        n = max(1, math.ceil(dt / self.h - 1e-9))
        h = dt / n
        log = ModeLog((actuator or ActuatorState()).device)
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
            d, v = project_surface(d, v)
        return StepReport(
            x=np.array([d, v, u]),
            pump_time=pump_time,
            valve_time=valve_time,
            travel=travel,
            switches=log.switches,
            first_mode=log.first,
            last_mode=log.last,
            starts=log.starts,
            actuator=ActuatorState(log.on),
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
        Sigmoid steepness [1/unit in the actuator, s/m in the drag]; default
        :data:`drifter.physics.SIGMOID_STEEPNESS` (the paper's 100).
    rtol, atol : float
        Tolerances of the adaptive Dormand-Prince 5(4) integrator.
    """

    name = "sigmoid"

    def __init__(
        self,
        params: DrifterParams | None = None,
        ks: float = SIGMOID_STEEPNESS,
        rtol: float = 1e-8,
        atol: float = 1e-9,
    ) -> None:
        super().__init__(params, rtol=rtol, atol=atol)
        _ideal_actuator(self)
        if not (math.isfinite(ks) and ks > 0):
            raise ValueError(f"sigmoid steepness ks must be a positive finite number, got {ks!r}")
        self.ks = float(ks)

    def advance(self, x: object, u_c: float, dt: float, actuator: ActuatorState | None = None,
                t: float = 0.0) -> StepReport:
        p = self.params
        d, v, u, uc, dt = _projected_start(x, u_c, dt, p)
        m, k, kuf, kp = p.m, p.k, p.k_uF, p.k_p
        kpq, kdp, dp0 = p.k_pq, p.k_dp, p.dp0
        off, extra = p.neutral_offset, self._extra or (lambda d: 0.0)
        ks = self.ks
        half_ks = 0.5 * ks
        tanh = math.tanh

        def rhs(t: float, d: float, v: float, u: float) -> tuple[float, float, float]:
            f = valve_rate(d, kpq, kdp, dp0)
            u_v = uc if uc > u else u
            u_p = uc if uc < u else u
            du = tanh(half_ks * (u_v - u)) * f - tanh(half_ks * (u - u_p)) * kp
            return v, (kuf * (u - off) - drag_sigmoid(v, k, ks)) / m + extra(d), du

        def duties(u: float) -> tuple[float, float]:
            """``(S_valve, S_pump)`` at actuator output ``u``."""
            return max(0.0, tanh(half_ks * (uc - u))), max(0.0, tanh(half_ks * (u - uc)))

        log = ModeLog((actuator or ActuatorState()).device)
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
            y1, k7, err = dp5_step(rhs, t, y, k1, h, self.rtol, self.atol)
            if err > 1.0:
                h *= max(0.2, 0.9 * err**-0.2)
                continue
            log.add(VALVE if sv0 > 0.01 else (PUMP if sp0 > 0.01 else IDLE))
            u_new = min(max(y1[2], p.u_min), p.u_max)
            sv1, sp1 = duties(u_new)
            valve_time += 0.5 * h * (sv0 + sv1)
            pump_time += 0.5 * h * (sp0 + sp1)
            travel += abs(u_new - y[2])
            d_new, v_new = project_surface(y1[0], y1[1])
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
            starts=log.starts,
            actuator=ActuatorState(log.on),
        )
