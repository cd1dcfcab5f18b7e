"""Adaptive Dormand-Prince 5(4) with located events, on plain floats (the plants' hot path).

The right-hand side is ``rhs(x, d, v, u) -> (dd, dv, du)`` of an independent variable
``x`` (time, or the actuator output while the valve runs). Events are located inside
the accepted step that contains them, so the right-hand side only ever needs to be
smooth between events.
"""

from __future__ import annotations

import math

__all__ = ["dp5_step", "integrate", "locate"]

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


def dp5_step(rhs, x, y, k1, h, rtol, atol):  # noqa: ANN001, ANN202 - hot path, plain floats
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


def locate(rhs, x0, y0, k1, h, y1, index, target):  # noqa: ANN001, ANN202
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
            y_probe, _, _ = dp5_step(rhs, x0, y0, k1, probe, 1.0, 1.0)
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
        y_tau, k_tau, _ = dp5_step(rhs, x0, y0, k1, tau, 1.0, 1.0)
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


def integrate(rhs, y, span, events, rtol, atol):  # noqa: ANN001, ANN201
    """Adaptive DP5(4) over ``span`` of the independent variable, ending at the first event.

    ``events`` are ``(name, index, target, sign, inclusive)``: the event fires when
    ``sign * (y[index] - target) > 0`` (or ``== 0`` if inclusive) at the end of an
    accepted step; it is then located inside that step by :func:`locate`, the
    earliest of several wins. Returns ``(elapsed, y, name)``, name ``"end"`` if none.
    """
    k1 = rhs(0.0, *y)
    x = 0.0
    h = span
    while True:
        last = h >= span - x
        if last:
            h = span - x
        y1, k7, err = dp5_step(rhs, x, y, k1, h, rtol, atol)
        if err > 1.0:
            h *= max(0.2, 0.9 * err**-0.2)
            continue
        hits = [
            (name, i, target)
            for name, i, target, sign, inclusive in events
            if sign * (y1[i] - target) > 0.0 or (inclusive and y1[i] == target)
        ]
        if hits:
            located = [(*locate(rhs, x, y, k1, h, y1, i, target), name) for name, i, target in hits]
            tau, y_ev, name = min(located, key=lambda item: item[0])
            return x + tau, y_ev, name
        y, k1 = y1, k7
        if last:
            return span, y, "end"
        x += h
        h *= min(5.0, 0.9 * err**-0.2) if err > 0.0 else 5.0
