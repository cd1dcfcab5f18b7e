"""Closed-form mechanics of the drifter while its actuator is stopped.

With the actuator fixed at ``u`` the motion ``m v' = k_uF u - k v|v|`` (the quadratic
drag law of :func:`drifter.physics.drag`) has closed-form solutions on each branch of
the velocity's sign; :class:`Mechanics` joins them, with the surface as a boundary.
"""

from __future__ import annotations

import math

from drifter.params import DrifterParams

__all__ = ["Mechanics"]

_LN2 = math.log(2.0)
# An acceleration [m/s^2] below this is none: its terminal speed sqrt(a / c) is so small
# that the closed forms' ratio v / v_terminal would overflow when squared.
_NEGLIGIBLE = 1e-200


def _logcosh(z: float) -> float:
    """``log(cosh(z))`` without overflow."""
    z = abs(z)
    return z + math.log1p(math.exp(-2.0 * z)) - _LN2


class Mechanics:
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
            if abs(a) < _NEGLIGIBLE:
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

