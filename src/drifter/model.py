"""Controller-side models of the drifter: the sigmoid-smoothed two-input model (eq. 14-15).

The plant (:mod:`drifter.plant`) is the truth; this module holds the approximations
that controllers linearize and predict with.
"""

from __future__ import annotations

import math

import numpy as np

from drifter.params import DrifterParams

__all__ = ["sigmoid", "smooth_rhs"]


def sigmoid(x: float | np.ndarray, ks: float) -> float | np.ndarray:
    """``S(x) = 2 / (1 + exp(-ks x)) - 1`` of eq. (14), equal to ``tanh(ks x / 2)``.

    The tanh form is the same function without overflow for large ``|ks x|``.
    """
    return np.tanh(0.5 * ks * x)


def smooth_rhs(x: np.ndarray, u_v: float, u_p: float, params: DrifterParams, ks: float) -> np.ndarray:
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

    Returns
    -------
    ndarray, shape (3,)
        ``[dd/dt m/s, dv/dt m/s^2, du/dt unit/s]``.
    """
    d, v, u = x
    p = params
    accel = (p.k_uF * u - p.k * v * v * math.tanh(0.5 * ks * v)) / p.m
    du = math.tanh(0.5 * ks * (u_v - u)) * p.valve_rate(d) - math.tanh(0.5 * ks * (u - u_p)) * p.k_p
    return np.array([v, accel, du])
