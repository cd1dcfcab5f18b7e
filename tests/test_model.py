"""Controller-side model: sigmoid, analytic Jacobian, exact ZOH discretization."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drifter.model import (
    discretize,
    discretize_chain,
    jacobian,
    sigmoid,
    sigmoid_slope,
    smooth_rhs,
    valve_rate_slope,
)
from drifter.params import DrifterParams

P = DrifterParams()


def test_sigmoid_is_eq14_and_its_slope_is_the_derivative():
    x = np.linspace(-0.2, 0.2, 41)
    for ks in (1.0, 10.0, 100.0):
        np.testing.assert_allclose(sigmoid(x, ks), 2 / (1 + np.exp(-ks * x)) - 1, atol=1e-14)
        h = 1e-7
        fd = (sigmoid(x + h, ks) - sigmoid(x - h, ks)) / (2 * h)
        np.testing.assert_allclose(sigmoid_slope(x, ks), fd, rtol=1e-6, atol=1e-9)


def test_valve_rate_slope_matches_finite_difference():
    for d in (0.01, 1.0, 10.0, 50.0):
        h = 1e-6
        fd = (P.valve_rate(d + h) - P.valve_rate(d - h)) / (2 * h)
        assert valve_rate_slope(P, d) == pytest.approx(fd, rel=1e-6)
    # no flow and no slope where the pressure argument is not positive
    closed = P.replace(dp0=-0.01)
    assert valve_rate_slope(closed, 0.5) == 0.0


def _fd_jacobian(x, u_v, u_p, ks, valve, pump, h=1e-7):
    f = lambda xx, uv, up: smooth_rhs(xx, uv, up, P, ks, valve, pump)  # noqa: E731
    A = np.zeros((3, 3))
    B = np.zeros((3, 2))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        A[:, j] = (f(x + e, u_v, u_p) - f(x - e, u_v, u_p)) / (2 * h)
    B[:, 0] = (f(x, u_v + h, u_p) - f(x, u_v - h, u_p)) / (2 * h)
    B[:, 1] = (f(x, u_v, u_p + h) - f(x, u_v, u_p - h)) / (2 * h)
    return A, B


@pytest.mark.parametrize("ks", [1.0, 100.0])
@pytest.mark.parametrize("valve,pump", [(True, True), (True, False), (False, True)])
def test_jacobian_matches_finite_differences(ks, valve, pump):
    rng = np.random.default_rng(7)
    for _ in range(20):
        # targets within a few sigmoid widths of x3 so the slopes are not all ~0
        x = np.array([rng.uniform(0.5, 20), rng.uniform(-0.3, 0.3), rng.uniform(-50, 50)])
        u_v = x[2] + rng.uniform(0, 3 / ks)
        u_p = x[2] - rng.uniform(0, 3 / ks)
        A, B = jacobian(x, u_v, u_p, P, ks, valve, pump)
        A_fd, B_fd = _fd_jacobian(x, u_v, u_p, ks, valve, pump)
        np.testing.assert_allclose(A, A_fd, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(B, B_fd, rtol=1e-5, atol=1e-7)


def test_branch_model_equals_full_model_on_its_branch():
    """With the idle input at x3, its sigmoid term is S(0) = 0: the branch model is eq. (15)."""
    x = np.array([4.0, 0.05, 12.0])
    for ks in (1.0, 100.0):
        np.testing.assert_allclose(
            smooth_rhs(x, x[2], 11.9, P, ks), smooth_rhs(x, x[2], 11.9, P, ks, valve=False)
        )
        np.testing.assert_allclose(
            smooth_rhs(x, 12.1, x[2], P, ks), smooth_rhs(x, 12.1, x[2], P, ks, pump=False)
        )


def test_discretize_is_the_exact_zoh_of_the_linear_system():
    x = np.array([3.0, 0.1, 5.0])
    Ac, Bc = jacobian(x, 5.05, 4.95, P, 10.0)
    Ad, Bd = discretize(Ac, Bc, 1.0)
    x0 = np.array([0.3, -0.02, 1.0])
    u = np.array([2.0, -1.0])
    sol = solve_ivp(lambda t, z: Ac @ z + Bc @ u, (0, 1), x0, rtol=1e-12, atol=1e-14, method="Radau")
    np.testing.assert_allclose(Ad @ x0 + Bd @ u, sol.y[:, -1], rtol=1e-8, atol=1e-11)


@pytest.mark.parametrize(
    "a,g", [(0.0, 56.0), (-0.3, 411.0), (-1e-9, 3.0), (-2.0, 1.5), (-0.1, 0.137), (-1.0, 1e-3)]
)
def test_closed_form_chain_zoh_matches_expm(a, g):
    b = P.k_uF / P.m
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, a, b], [0.0, 0.0, -g]])
    Ad, Bd = discretize(Ac, np.array([[0.0], [0.0], [g]]), 1.0)
    Ad2, Bd2 = discretize_chain(a, b, g, 1.0)
    np.testing.assert_allclose(Ad2, Ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Bd2, Bd[:, 0], rtol=1e-12, atol=1e-15)
    assert math.isclose(Bd2[2] + Ad2[2, 2], 1.0, rel_tol=1e-14)  # the lag conserves its DC gain
