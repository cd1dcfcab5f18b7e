"""Buoyancy realities against their physics: the neutral offset, trapped air (Boyle), the hull;
and the actuator's starts and minimum on-times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drifter import physics
from drifter.params import DrifterParams, ParameterError
from drifter.plant import PUMP, VALVE, ActuatorState, Plant, make_plant

P = DrifterParams()


def test_boyle_air_force_at_depth():
    # 15 mL at the surface is half as large at 10.33 m (twice the absolute pressure).
    d_half = physics.P_ATM / P.k_dp
    assert physics.air_force(d_half, P.k_dp, 15.0) == pytest.approx(P.k_dp * 7.5, rel=1e-12)
    assert physics.air_force(0.0, P.k_dp, 15.0) == 0.0
    # V(d) = V0 p0 / (p0 + rho g d): the lost buoyancy is rho g (V0 - V(d)), rho g = k_dp * 1e6 N/m^3
    d = 10.0
    v_d = 15e-6 * physics.P_ATM / (physics.P_ATM + P.k_dp * d)
    assert physics.air_force(d, P.k_dp, 15.0) == pytest.approx(P.k_dp * 1e6 * (15e-6 - v_d), rel=1e-12)


def test_hull_force_is_linear_in_pressure():
    f = physics.hull_force(np.array([0.0, 10.0, 20.0]), P.k_dp, 20.0, 3.78e-4)
    # rho g dV with dV = V gamma p: 20 L x 3.78e-4 /MPa x 0.098 MPa = 0.74 mL at 10 m
    assert f[1] == pytest.approx(P.k_dp * 1e6 * 20e-3 * 3.78e-4 * P.k_dp * 10.0, rel=1e-12)
    assert f[2] == pytest.approx(2 * f[1], rel=1e-12)


@pytest.mark.parametrize("params", [
    P.replace(neutral_offset=30.0),
    P.replace(neutral_offset=-12.0, air_volume=15.0),
    P.replace(neutral_offset=5.0, air_volume=8.0, hull_compressibility=3.78e-4),
])
def test_a_drifter_at_its_neutral_point_stays_at_rest(params):
    plant = Plant(params)
    for depth in (2.0, 10.0):
        u = params.neutral_point(depth)
        x = np.array([depth, 0.0, u])
        for _ in range(30):
            x = plant.step(x, u, 1.0)
        assert abs(x[0] - depth) < 1e-9 and abs(x[1]) < 1e-12 and x[2] == u


def test_trapped_air_is_an_anti_spring():
    params = P.replace(air_volume=15.0)
    plant = Plant(params)
    u = params.neutral_point(10.0)
    deeper, shallower = np.array([10.05, 0.0, u]), np.array([9.95, 0.0, u])
    for _ in range(120):
        deeper, shallower = plant.step(deeper, u, 1.0), plant.step(shallower, u, 1.0)
    # a little below its neutral depth it keeps sinking, a little above it keeps rising
    assert deeper[0] > 10.1 and deeper[1] > 0.0
    assert shallower[0] < 9.9 and shallower[1] < 0.0


def _reference(params, x0, u, duration):
    """solve_ivp of m v' = k_uF (u - u0) + F(d) - k v|v| with the actuator fixed, away from the surface."""
    def rhs(_t, y):
        force = params.k_uF * (u - params.neutral_offset) + params.depth_force(y[0])
        return [y[1], (force - params.k * y[1] * abs(y[1])) / params.m]

    sol = solve_ivp(rhs, (0.0, duration), x0, method="DOP853", rtol=1e-12, atol=1e-13)
    return sol.y[:, -1]


@pytest.mark.parametrize("u", [40.0, -40.0, 3.0])
def test_depth_dependent_force_matches_a_reference_integration(u):
    params = P.replace(neutral_offset=10.0, air_volume=15.0, hull_compressibility=3.78e-4)
    plant = Plant(params)
    x = np.array([20.0, 0.05, u])
    for _ in range(10):
        x = plant.step(x, u, 1.0)
    ref = _reference(params, [20.0, 0.05], u, 10.0)
    np.testing.assert_allclose(x[:2], ref, rtol=1e-8, atol=1e-9)


def test_offset_shifts_terminal_velocity_and_the_surface_rule():
    params = P.replace(neutral_offset=30.0)
    plant = Plant(params)
    x = np.array([5.0, 0.0, 130.0])
    for _ in range(200):
        x = plant.step(x, 130.0, 1.0)
    assert x[1] == pytest.approx(params.terminal_velocity(100.0), rel=1e-9)
    # at the surface with u between 0 and the offset the drifter is still buoyant: it floats
    x = np.array([0.0, 0.0, 20.0])
    assert np.array_equal(plant.step(x, 20.0, 5.0), [0.0, 0.0, 20.0])


def test_neutral_offset_outside_the_end_stops_is_refused():
    with pytest.raises(ParameterError, match="neutral_offset"):
        P.replace(neutral_offset=500.0)
    with pytest.raises(ParameterError, match="air_volume"):
        P.replace(air_volume=-1.0)


# -- starts and minimum on-times --------------------------------------------------------


def test_a_started_pump_overshoots_a_closer_target():
    params = P.replace(pump_min_on=0.2, valve_min_on=0.05)
    rep = Plant(params).advance([5.0, 0.0, 50.0], 49.5, 1.0)
    assert rep.pump_time == pytest.approx(0.2, abs=1e-12)
    assert rep.x[2] == pytest.approx(50.0 - 0.2 * params.k_p, abs=1e-9)
    assert rep.starts == 1 and rep.actuator == ActuatorState(0, 0.0, 49.5)
    # held again, the target counts as met: no reversal, no start
    again = Plant(params).advance(rep.x, 49.5, 1.0, rep.actuator)
    assert again.starts == 0 and again.x[2] == rep.x[2]


def test_a_far_target_runs_on_without_new_starts_or_minimum_runs():
    params = P.replace(pump_min_on=0.2)
    plant = Plant(params)
    rep = plant.advance([5.0, 0.0, 50.0], 30.0, 1.0)
    assert rep.starts == 1 and rep.actuator[:2] == (PUMP, 0.0)
    # still pumping into the next sample: no start, and the target is met exactly
    rep2 = plant.advance(rep.x, rep.x[2] - 0.5, 1.0, rep.actuator)
    assert rep2.starts == 0 and rep2.x[2] == pytest.approx(rep.x[2] - 0.5, abs=1e-12)
    assert rep2.actuator == ActuatorState()


def test_a_minimum_run_longer_than_a_sample_carries_over():
    params = P.replace(valve_min_on=1.5)
    plant = Plant(params)
    rep = plant.advance([5.0, 0.0, 0.0], 0.1, 1.0)
    assert rep.valve_time == pytest.approx(1.0) and rep.actuator.device == VALVE
    assert rep.actuator.remaining == pytest.approx(0.5) and rep.actuator.target == 0.1
    rep2 = plant.advance(rep.x, 0.1, 1.0, rep.actuator)  # the same target, passed: 0.5 s more, stop
    assert rep2.valve_time == pytest.approx(0.5) and rep2.starts == 0
    assert rep2.actuator == ActuatorState(0, 0.0, 0.1)


def test_reversal_after_a_carried_minimum_run_is_a_start():
    params = P.replace(valve_min_on=1.5)
    plant = Plant(params)
    rep = plant.advance([5.0, 0.0, 0.0], 0.1, 1.0)
    rep2 = plant.advance(rep.x, -5.0, 1.0, rep.actuator)
    assert rep2.valve_time == pytest.approx(0.5) and rep2.pump_time == pytest.approx(0.5)
    assert rep2.starts == 1 and rep2.switches == 1


def test_the_paper_variants_refuse_minimum_on_times():
    for name in ("sgn", "sigmoid"):
        with pytest.raises(ValueError, match="ideal actuator"):
            make_plant(name, P.replace(pump_min_on=0.2))


def test_simulate_counts_starts():
    from drifter import make_controller, simulate

    res = simulate(make_controller("rate-mpc", P), 3.0, 200.0)
    n = len(res.t) - 1
    moved = (res.pump_time[:n] + res.valve_time[:n]) > 0
    assert 1 <= int(np.nansum(res.starts)) <= int(moved.sum())
    assert math.isnan(res.starts[-1])
