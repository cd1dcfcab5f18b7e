"""Controller-side models of the drifter: the sigmoid-smoothed two-input model (eq. 14-15),
its analytic Jacobian (eq. 16) and its exact zero-order-hold discretization (eq. 17).

The plant (:mod:`drifter.plant`) is the truth; this module holds the approximations
that controllers linearize and predict with.

Branches of the complementarity
-------------------------------
Eq. (15) has a valve term ``S(u_v - x3) f(d)`` and a pump term ``-S(x3 - u_p) k_p``.
On the branch where a device is idle its input equals the actuator output at every
instant (``u_v == x3`` or ``u_p == x3``, the complementarity of eq. 11), so its sigmoid
term is ``S(0) = 0`` identically, with every derivative along the branch. The flags
``valve`` / ``pump`` of :func:`smooth_rhs` and :func:`jacobian` drop a term to give the
branch model (``valve=False``: the valve-idle branch, case a of eq. 22). With both flags
true the functions are eq. (15) as printed.

Discretization
--------------
:func:`discretize` is the reference: ``scipy.linalg.expm`` of the augmented matrix
``[[Ac, Bc], [0, 0]] dt``. It costs 0.1-0.9 ms per call on this machine (scipy's
Python-level overhead and, for the stiff sigmoid, many squarings), more than the whole
MCCMPC step budget. Every linearization at an idle actuator has the chain structure
``d' = v, v' = a v + b u, u' = -g (u - w)`` (``S(0) = 0`` removes ``df3/dd``), whose
exact ZOH has a closed form: :func:`discretize_chain` (5 us), checked against
:func:`discretize` to 1e-12 in the tests and falling back to it where the closed form
would lose accuracy.
"""

from __future__ import annotations

import math

import numpy as np

from drifter import physics
from drifter.params import DrifterParams

__all__ = [
    "discretize",
    "discretize_chain",
    "jacobian",
    "sigmoid",
    "sigmoid_slope",
    "smooth_rhs",
    "valve_rate_slope",
]


def sigmoid(x: float | np.ndarray, ks: float) -> float | np.ndarray:
    """``S(x) = 2 / (1 + exp(-ks x)) - 1`` of eq. (14), equal to ``tanh(ks x / 2)``.

    The tanh form is the same function without overflow for large ``|ks x|``.
    """
    return np.tanh(0.5 * ks * x)


def sigmoid_slope(x: float | np.ndarray, ks: float) -> float | np.ndarray:
    """``dS/dx = (ks / 2) (1 - tanh^2(ks x / 2))``; ``ks / 2`` at ``x = 0``."""
    t = np.tanh(0.5 * ks * x)
    return 0.5 * ks * (1.0 - t * t)


def valve_rate_slope(params: DrifterParams, depth: float) -> float:
    """``df/dd`` [unit/s/m] of the valve rate ``f(d) = k_pq sqrt(k_dp d + dp0)`` (eq. 6).

    Zero where the pressure argument is not positive (``f`` is clamped to 0 there).
    """
    return physics.valve_rate_slope(depth, params.k_pq, params.k_dp, params.dp0)


def smooth_rhs(
    x: np.ndarray,
    u_v: float,
    u_p: float,
    params: DrifterParams,
    ks: float,
    valve: bool = True,
    pump: bool = True,
) -> np.ndarray:
    """Right-hand side of the two-input smooth model, eq. (15).

    Parameters
    ----------
    x : ndarray, shape (3,)
        ``[depth m, velocity m/s, actuator unit]``.
    u_v, u_p : float
        Valve and pump targets [unit] (``u_v >= x3 >= u_p`` in the paper's constraints).
    params : DrifterParams
    ks : float
        Sigmoid steepness [1/unit for the actuator terms, s/m for the drag term].
    valve, pump : bool
        Keep the valve / pump term (false: that device is idle on this branch, its
        term is identically zero; see the module docstring).

    Returns
    -------
    ndarray, shape (3,)
        ``[dd/dt m/s, dv/dt m/s^2, du/dt unit/s]``.
    """
    d, v, u = x
    p = params
    accel = (p.k_uF * u - physics.drag_sigmoid(v, p.k, ks)) / p.m
    du = 0.0
    if valve:
        du += math.tanh(0.5 * ks * (u_v - u)) * p.valve_rate(d)
    if pump:
        du -= math.tanh(0.5 * ks * (u - u_p)) * p.k_p
    return np.array([v, accel, du])


def jacobian(
    x: np.ndarray,
    u_v: float,
    u_p: float,
    params: DrifterParams,
    ks: float,
    valve: bool = True,
    pump: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobian of :func:`smooth_rhs`: ``Ac = df/dx``, ``Bc = df/d[u_v, u_p]`` (eq. 16).

    Parameters are those of :func:`smooth_rhs`.

    Returns
    -------
    Ac : ndarray, shape (3, 3)
        Units: rows [m/s, m/s^2, unit/s] per column [m, m/s, unit].
    Bc : ndarray, shape (3, 2)
        Columns: valve target, pump target [1/s in the actuator row].
    """
    d, v, u = x
    p = params
    Ac = np.zeros((3, 3))
    Bc = np.zeros((3, 2))
    Ac[0, 1] = 1.0
    # d/dv of -k v^2 S(v) / m = -k (2 v S(v) + v^2 S'(v)) / m
    Ac[1, 1] = -physics.drag_sigmoid_slope(v, p.k, ks) / p.m
    Ac[1, 2] = p.k_uF / p.m
    if valve:
        slope = sigmoid_slope(u_v - u, ks)
        f = p.valve_rate(d)
        Ac[2, 0] += sigmoid(u_v - u, ks) * valve_rate_slope(p, d)
        Ac[2, 2] -= slope * f
        Bc[2, 0] = slope * f
    if pump:
        slope = sigmoid_slope(u - u_p, ks)
        Ac[2, 2] -= slope * p.k_p
        Bc[2, 1] = slope * p.k_p
    return Ac, Bc


def discretize(Ac: np.ndarray, Bc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization (eq. 17) by ``scipy.linalg.expm``.

    ``expm([[Ac, Bc], [0, 0]] dt) = [[Ad, Bd], [0, I]]``.

    Parameters
    ----------
    Ac : ndarray, shape (n, n)
    Bc : ndarray, shape (n, m)
    dt : float
        Sample time [s].

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n, m)
    """
    import scipy.linalg  # 0.15 s to import: only where the closed form does not serve

    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Ac
    M[:n, n:] = Bc
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def _phi1(z: float, T: float) -> float:
    """``(exp(z) - 1) / (z / T)`` for ``z = lam T``, i.e. ``int_0^T exp(lam s) ds`` (stable)."""
    return T if z == 0.0 else math.expm1(z) / z * T


def _phi2(z: float, T: float) -> float:
    """``int_0^T int_0^s exp(lam q) dq ds = (exp(z) - 1 - z) T^2 / z^2`` for ``z = lam T``.

    A Taylor series for ``|z| < 0.1`` (truncation below 1e-16 relative) avoids the
    cancellation of the closed form.
    """
    if abs(z) < 0.1:
        term, total = 0.5, 0.5
        for n in range(3, 11):
            term *= z / n
            total += term
        return total * T * T
    return (math.expm1(z) - z) / (z * z) * T * T


def discretize_chain(a: float, b: float, g: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of the single-input chain ``d' = v, v' = a v + b u, u' = -g (u - w)``.

    This is the structure of every linearization of eq. (15) at an idle actuator
    (``S(0) = 0`` removes ``df3/dd``), with input ``w`` (a target) entering the actuator
    row with gain ``g``. Closed form by direct integration (``a <= 0`` the linearized drag,
    ``b = k_uF / m``, ``g`` the actuator slope)::

        h = (e^{aT} - e^{-gT}) / (a + g),   H = (phi1(a) - phi1(-g)) / (a + g)
        Ad = [[1, phi1(a), b H], [0, e^{aT}, b h], [0, 0, e^{-gT}]]
        Bd = [b (phi2(a) - H), b (phi1(a) - h), 1 - e^{-gT}]

    The formulas lose accuracy when ``a + g`` is near 0; for ``(a + g) dt < 1`` this
    function falls back to :func:`discretize` (scipy's expm). A test checks both paths
    against :func:`discretize` to 1e-12.

    Returns
    -------
    Ad : ndarray, shape (3, 3)
    Bd : ndarray, shape (3,)
    """
    T = dt
    if (a + g) * T < 1.0:
        Ac = np.array([[0.0, 1.0, 0.0], [0.0, a, b], [0.0, 0.0, -g]])
        Ad, Bd = discretize(Ac, np.array([[0.0], [0.0], [g]]), dt)
        return Ad, Bd[:, 0]
    s = a + g
    eg = math.exp(-g * T)
    p1a = _phi1(a * T, T)
    # h = e^{-gT} (e^{sT} - 1) / s, written as e^{aT} (1 - e^{-sT}) / s: the first form
    # overflows (inf * 0) once s T > 709, e.g. the pump at dt = 2 s or the valve below ~58 m.
    h = math.exp(a * T) * -math.expm1(-s * T) / s
    H = (p1a - _phi1(-g * T, T)) / s
    Ad = np.array([[1.0, p1a, b * H], [0.0, math.exp(a * T), b * h], [0.0, 0.0, eg]])
    Bd = np.array([b * (_phi2(a * T, T) - H), b * (p1a - h), -math.expm1(-g * T)])
    return Ad, Bd
