"""The prediction model of ``rate-mpc``: the drifter's motion, condensed over the horizon.

Over each interval of the horizon the drag ``k v|v|`` (:func:`drifter.physics.drag`) is
linearised at a given velocity and the interval's linear ODE is discretised exactly
(:func:`interval_coefficients`); the actuator moves as the plant's does, full device
rate then hold (:func:`actuator_forcing`, closed form, linearised in the rate); the
result is condensed to ``y = c + G w`` for depth, velocity and actuator
(:func:`predict`), with no Python loop over the horizon.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from drifter.params import DrifterParams
from drifter.physics import drag, drag_slope

__all__ = ["MechanicsModel", "Prediction", "actuator_forcing", "interval_coefficients", "predict"]


def _kernels(a: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """``exp(-a x)`` and its iterated integrals ``psi0, chi0, chi1`` at ``x``, in one pass.

    ``psi0(x) = int_0^x exp(-a s) ds``, ``chi0 = int_0^x psi0``, ``chi1 = int_0^x chi0``;
    closed forms ``(1 - E) / a``, ``(x - psi0) / a``, ``(x^2 / 2 - chi0) / a`` where
    ``a x >= 1e-3``, Taylor series below (error ``(a x)^4 / 120`` relative), where the closed
    forms cancel.
    """
    ax = a * x
    small = ax < 1e-3
    safe = np.where(small, 1.0, a)
    E = np.exp(-ax)
    psi0 = np.where(small, x * (1 - ax / 2 + ax * ax / 6 - ax**3 / 24), -np.expm1(-ax) / safe)
    chi0 = np.where(small, x * x * (0.5 - ax / 6 + ax * ax / 24 - ax**3 / 120),
                    (x - psi0) / safe)
    chi1 = np.where(small, x**3 * (1 / 6 - ax / 24 + ax * ax / 120 - ax**3 / 720),
                    (0.5 * x * x - chi0) / safe)
    return E, psi0, chi0, chi1


def interval_coefficients(alpha: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Exact discretisation of ``v' = -alpha v + g(t)`` over one sample of length ``h``.

    For ``v' = -alpha v + b`` with constant ``b``::

        v(h) = E v0 + psi0 b,    d(h) = d0 + psi0 v0 + chi0 b

    with ``E = exp(-alpha h)``, ``psi0 = (1 - E) / alpha``, ``chi0 = (h - psi0) / alpha``
    (Taylor series for small ``alpha h``, where these forms cancel; see :func:`_kernels`).

    Parameters
    ----------
    alpha : ndarray, shape (N,)
        Linearised drag rate per sample [1/s], ``>= 0``.
    h : float or ndarray, shape (N,)
        Interval lengths [s].

    Returns
    -------
    E, psi0, chi0 : ndarray, shape (N,)
    """
    a = np.asarray(alpha, dtype=float)
    E, psi0, chi0, _ = _kernels(a, np.broadcast_to(np.asarray(h, dtype=float), a.shape))
    return E, psi0, chi0


def actuator_forcing(alpha: np.ndarray, h: float, w: np.ndarray, up_rate: np.ndarray,
                     down_rate: float) -> tuple[np.ndarray, ...]:
    """Response to the plant's actuator move over one sample, and its slope in the rate.

    The plant realises a mean rate ``w`` over a sample of length ``h`` by running one
    device at its full rate ``R`` (``up_rate`` for the valve, ``down_rate`` for the pump)
    for ``tau = |w| h / R`` and then holding: ``u(t) = u_j + w h min(t, tau) / tau``.
    With ``v' = -alpha v + beta u + ...`` this returns, per sample, the forced parts of
    ``v(h)`` and ``d(h)`` divided by ``beta`` (``Fv``, ``Fd``) and their derivatives in
    ``w`` (``sv = h psi0(h - tau)``, ``sd = h chi0(h - tau)``). ``F`` is C1 in ``w``
    (also at ``w = 0``). In closed form, with ``g = exp(-alpha (h - tau))``::

        int_0^tau t exp(-alpha (h - t)) dt = g chi0(tau)
        int_0^tau t psi0(h - t) dt         = psi0(h - tau) tau^2 / 2 + g chi1(tau)

    (the second from ``psi0(a + b) = psi0(a) + exp(-alpha a) psi0(b)``).

    Parameters
    ----------
    alpha : ndarray, shape (N,)
        Linearised drag rate [1/s].
    h : float or ndarray, shape (N,)
        Interval lengths [s].
    w : ndarray, shape (N,)
        Mean rates [unit/s].
    up_rate : ndarray, shape (N,)
        Valve rate per sample [unit/s].
    down_rate : float
        Pump rate [unit/s].
    """
    n = np.shape(w)[0]
    h = np.broadcast_to(np.asarray(h, dtype=float), (n,))
    rate = np.where(w > 0, up_rate, down_rate)
    tau = np.clip(np.abs(w) * h / np.maximum(rate, 1e-12), 0.0, h)
    rest = h - tau
    # One pass over [rest, tau] for every kernel needed.
    E, psi0, chi0, chi1 = _kernels(np.concatenate([alpha, alpha]), np.concatenate([rest, tau]))
    g, psi_rest, chi_rest = E[:n], psi0[:n], chi0[:n]
    chi0_tau, chi1_tau = chi0[n:], chi1[n:]
    inv_tau = np.where(tau > 0, 1.0 / np.where(tau > 0, tau, 1.0), 0.0)
    ramp_v = g * chi0_tau * inv_tau
    ramp_d = (psi_rest * 0.5 * tau * tau + g * chi1_tau) * inv_tau
    sv = h * psi_rest
    sd = h * chi_rest
    return w * (h * ramp_v + sv), w * (h * ramp_d + sd), sv, sd


@dataclass
class Prediction:
    """Affine prediction over the horizon: ``y = c + G w`` for each output.

    Attributes
    ----------
    d_c, d_G : ndarray, shape (N,), (N, N)
        Depths at samples ``1 .. N`` [m].
    v_c, v_G : ndarray, shape (N,), (N, N)
        Velocities at samples ``1 .. N`` [m/s].
    u_c, u_G : ndarray, shape (N,), (N, N)
        Actuator outputs at samples ``1 .. N`` [unit].
    """

    d_c: np.ndarray
    d_G: np.ndarray
    v_c: np.ndarray
    v_G: np.ndarray
    u_c: np.ndarray
    u_G: np.ndarray


@dataclass(frozen=True)
class MechanicsModel:
    """What the prediction needs: ``dv/dt = beta u - kappa v|v|``, pump rate, valve scale.

    Attributes
    ----------
    beta : float
        ``k_uF / m`` [m/s^2/unit].
    kappa : float
        ``k / m`` [1/m].
    pump_rate : float
        Pump rate [unit/s].
    valve_scale : float
        Factor on the model's valve rate ``f(d)``.
    """

    beta: float
    kappa: float
    pump_rate: float
    valve_scale: float = 1.0

    @classmethod
    def from_params(cls, p: DrifterParams) -> MechanicsModel:
        return cls(p.k_uF / p.m, p.k / p.m, p.k_p, 1.0)



@functools.lru_cache(maxsize=16)
def _triangles(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strictly lower, lower (with diagonal) triangular ones, and the diagonal indices."""
    return np.tri(n, n, -1), np.tri(n, n, 0), np.diag_indices(n)


def predict(x: np.ndarray, v_lin: np.ndarray, w_lin: np.ndarray, up_rate: np.ndarray,
            model: MechanicsModel, h: float) -> Prediction:
    """Condensed prediction of the drag-linearised model, vectorised (no Python loop).

    Over sample ``j`` the drag ``k v|v|`` is linearised at ``v_lin[j]``:
    ``k v|v| ~ k (2 |vl| v - vl |vl|)``, so ``v' = -alpha_j v + beta u + c_j`` with
    ``alpha_j = 2 k |vl| / m``, ``c_j = k vl |vl| / m``, ``beta = k_uF / m``. The actuator
    moves as the plant's does (full device rate, then hold; :func:`actuator_forcing`),
    linearised in the rate at ``w_lin``; ``u_{j+1} = u_j + w_j h`` exactly. Each sample
    is discretised exactly (:func:`interval_coefficients`); products of the ``E_j`` are
    exponentials of cumulative sums, so the condensed matrices need no recursion.

    Parameters
    ----------
    x : ndarray, shape (3,)
        Measured state [m, m/s, unit].
    v_lin : ndarray, shape (N,)
        Linearisation velocities per sample [m/s].
    w_lin : ndarray, shape (N,)
        Linearisation rates per sample [unit/s].
    up_rate : ndarray, shape (N,)
        Valve rate per sample [unit/s].
    model : MechanicsModel
        ``beta = k_uF / m``, ``kappa = k / m`` and the pump rate used by the prediction.
    h : float or ndarray, shape (N,)
        Interval lengths [s] (the first is the controller's sample time).
    """
    n = v_lin.size
    h = np.broadcast_to(np.asarray(h, dtype=float), (n,))
    beta = model.beta
    alpha = drag_slope(v_lin, model.kappa)
    c = drag(v_lin, model.kappa)
    E, psi0, chi0 = interval_coefficients(alpha, h)
    Fv, Fd, sv, sd = actuator_forcing(alpha, h, w_lin, up_rate, model.pump_rate)
    d0, v0, u0 = float(x[0]), float(x[1]), float(x[2])
    strict, lower, diag = _triangles(n)  # [i < j], [i <= j]
    # Actuator: u_j = u0 + sum_{i<j} h_i w_i (interval starts), u at the nodes likewise.
    u_G_start = strict * h[None, :]
    # Velocity input over sample l: psi0_l (beta u_l + c_l) + beta Fv_l(w_l), linearised.
    M = beta * psi0[:, None] * u_G_start
    M[diag] = beta * sv
    a = psi0 * (beta * u0 + c) + beta * (Fv - sv * w_lin)
    # Transition from the end of sample l to sample j (>= l + 1): exp(-(C_j - C_{l+1})).
    C = np.concatenate([[0.0], np.cumsum(alpha * h)])
    expo = C[1:, None] - C[None, 1:]  # row j-1 (sample j), column l: C_j - C_{l+1}
    P = np.exp(-np.maximum(expo, 0.0)) * lower
    v_c = np.exp(-C[1:]) * v0 + P @ a
    v_G = P @ M
    # Depth increments over sample j use v_j (start of sample): v_0 measured, then v_1..
    vs_c = np.concatenate([[v0], v_c[:-1]])
    vs_G = np.vstack([np.zeros((1, n)), v_G[:-1]])
    inc_c = psi0 * vs_c + chi0 * (beta * u0 + c) + beta * (Fd - sd * w_lin)
    inc_G = psi0[:, None] * vs_G + beta * chi0[:, None] * u_G_start
    inc_G[diag] += beta * sd
    d_c = d0 + np.cumsum(inc_c)
    d_G = np.cumsum(inc_G, axis=0)
    u_c = np.full(n, u0)
    u_G = lower * h[None, :]
    return Prediction(d_c, d_G, v_c, v_G, u_c, u_G)

