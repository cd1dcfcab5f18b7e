"""Swell as linear wave theory says: the pressure field, a drifter in it, what its sensor reads.

Under a deep-water wave the pressure is constant along the water's paths to first order;
a drifter reads only what it does not follow of the water.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drifter import DrifterParams, make_controller, simulate
from drifter.experiments.scenarios import measured_depth, passive_run
from drifter.missions.scenario import hold_mask, hold_metrics
from drifter.plant import Plant
from drifter.sea import InternalWaves, Sea, SurfaceWaves
from drifter.sensors import Sensors

P = DrifterParams()
SWELL = SurfaceWaves(amplitude=0.5, period=8.0)


def _linear_pressure(waves: SurfaceWaves, t: float, z: float) -> float:
    """Linear theory's ``p / (rho g) = z' + eta exp(-k z')``, ``z'`` below the mean level."""
    below_mean = z + waves.surface(t)
    eta = -waves.surface(t)  # the surface's elevation, positive up
    return below_mean + eta * math.exp(-waves.wavenumber * below_mean)


def _particle_path(velocity, z0: float, times: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """The water's path from depth ``z0``, integrated from ``velocity(t, z)`` (RK4, 100 steps a second)."""
    z, path = z0, [z0]
    for t0, t1 in zip(times[:-1], times[1:], strict=True):
        t, n = t0, max(1, math.ceil((t1 - t0) / 0.01))
        h = (t1 - t0) / n
        for _ in range(n):
            k1 = velocity(t, z)
            k2 = velocity(t + h / 2, z + h / 2 * k1)
            k3 = velocity(t + h / 2, z + h / 2 * k2)
            k4 = velocity(t + h, z + h * k3)
            z += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
        path.append(z)
    return np.array(path)


def test_pressure_along_the_waters_path_is_constant():
    times = np.arange(0.0, 16.5, 0.5)
    path = _particle_path(SWELL.velocity, 3.0, times)
    assert np.ptp(path) == pytest.approx(2 * 0.5 * (1 - math.exp(-SWELL.wavenumber * 3.0)), rel=0.02)
    pressure = np.array([SWELL.pressure_depth(t, z) for t, z in zip(times, path, strict=True)])
    assert np.max(np.abs(pressure - 3.0)) < 1e-9  # exactly constant in the model (RK4's error)
    # the sea's lid (the flow tapered over the top 0.2 m) changes the path by exp(-3 / 0.2) of it
    in_sea = _particle_path(Sea([SWELL]).velocity, 3.0, times)
    assert np.max(np.abs(in_sea - path)) < 1e-6 * np.ptp(path)
    linear = np.array([_linear_pressure(SWELL, t, z) for t, z in zip(times, path, strict=True)])
    a2k = SWELL.amplitude**2 * SWELL.wavenumber
    assert np.max(np.abs(linear - 3.0)) < a2k  # linear theory's: constant to first order


def test_the_pressure_field_is_linear_theorys_to_first_order():
    errors = []
    for amplitude in (0.4, 0.2, 0.1):
        waves = SurfaceWaves(amplitude=amplitude, period=8.0)
        grid = [(t, z) for t in np.linspace(0.0, 8.0, 17) for z in (0.5, 3.0, 10.0)]
        errors.append(max(abs(waves.pressure_depth(t, z) - _linear_pressure(waves, t, z)) for t, z in grid))
        assert errors[-1] < amplitude**2 * waves.wavenumber
    # the difference is second order: halving the amplitude quarters it
    assert errors[1] / errors[0] == pytest.approx(0.25, abs=0.03)
    assert errors[2] / errors[1] == pytest.approx(0.25, abs=0.03)


def test_the_pressure_swing_at_fixed_depth_decays_as_exp_minus_kz():
    k = SWELL.wavenumber
    times = np.linspace(0.0, 8.0, 161)
    for depth in (1.0, 3.0, 10.0, 30.0):  # below the mean level, fixed in space
        swing = [SWELL.pressure_depth(t, depth - SWELL.surface(t)) - depth for t in times]
        amplitude = (max(swing) - min(swing)) / 2
        assert amplitude == pytest.approx(0.5 * math.exp(-k * depth), abs=0.5 * 0.5 * k)
    assert SWELL.pressure_depth(2.0, 0.0) == 0.0  # the free surface is at zero pressure
    assert SWELL.heave(2.0, 3.0) == pytest.approx(3.0 - SWELL.pressure_depth(2.0, 3.0), abs=1e-12)


def test_the_waters_acceleration_is_its_velocitys_rate_in_the_inertial_frame():
    h = 1e-3
    path = _particle_path(SWELL.velocity, 3.0, np.arange(0.0, 6.0 + h / 2, h))
    # the inertial velocity is the velocity below the surface plus the surface's own
    times = np.arange(path.size) * h
    inertial = np.array([SWELL.velocity(t, z) + SWELL.amplitude * SWELL.omega * math.cos(SWELL.omega * t)
                         for t, z in zip(times, path, strict=True)])
    rate = np.gradient(inertial, h)
    for i in (300, 1700, 5000):
        assert SWELL.acceleration(times[i], path[i]) == pytest.approx(rate[i], rel=1e-4, abs=1e-7)


def test_a_passive_neutral_drifter_reads_a_constant_pressure():
    sea = Sea([SWELL])
    plant = Plant(P, sea=sea)
    x = np.array([3.0, sea.velocity(0.0, 3.0), 0.0])
    depths, pressures = [], []
    for k in range(80):
        x = plant.step(x, 0.0, 1.0, t=float(k))
        depths.append(x[0])
        pressures.append(sea.pressure_depth(k + 1.0, x[0]))
    swing = 0.5 * (1 - math.exp(-SWELL.wavenumber * 3.0))  # below the moving surface: 8.6 cm
    assert (max(depths) - min(depths)) / 2 == pytest.approx(swing, rel=0.03)
    assert np.ptp(pressures) < 1e-6 * swing


def test_trapped_air_is_squeezed_by_the_pressure_not_by_the_depth_below_the_surface():
    # Neutral at 3 m with air, an unstable balance: a force that swung with the depth below
    # the surface would push it off by centimetres within minutes.
    params = P.replace(air_volume=5.0)
    sea = Sea([SWELL])
    plant = Plant(params, sea=sea)
    u = params.neutral_point(3.0)
    x = np.array([3.0, sea.velocity(0.0, 3.0), u])
    for k in range(300):
        x = plant.step(x, u, 1.0, t=float(k))
    assert abs(sea.pressure_depth(300.0, x[0]) - 3.0) < 1e-5


def test_in_the_pressure_depth_swell_is_still_water_to_first_order():
    """A heavy drifter sinking through the swell reads the still-water dive within a k of its travel."""
    sea = Sea([SWELL])
    swell, still = Plant(P, sea=sea), Plant(P)
    x = np.array([3.0, sea.velocity(0.0, 3.0), 0.0])
    y = np.array([3.0, 0.0, 0.0])
    ak = SWELL.amplitude * SWELL.wavenumber
    for k in range(60):
        x = swell.step(x, 40.0, 1.0, t=float(k))
        y = still.step(y, 40.0, 1.0)
        pressure = sea.pressure_depth(k + 1.0, x[0])
        assert abs(pressure - y[0]) <= 2 * ak * (y[0] - 3.0) + 1e-9
    assert y[0] - 3.0 > 1.0  # it travelled


def test_the_waters_acceleration_scales_the_net_buoyancy():
    # At a crest's passage the water at 3 m accelerates up at a omega^2 exp(-k z0): the
    # pressure gradient is rho (g - a), and a heavy drifter sinks faster through the water.
    sea = Sea([SWELL])
    plant = Plant(P, sea=sea)
    t0, dt, u = 2.0, 1e-3, 40.0  # omega t0 = pi / 2
    x = np.array([3.0, sea.velocity(t0, 3.0), u])
    x = plant.step(x, u, dt, t=t0)
    relative = x[1] - sea.velocity(t0 + dt, x[0])
    up = sea.acceleration(t0, 3.0)
    rest = SWELL.pressure_depth(t0, 3.0)
    assert up == pytest.approx(-0.5 * SWELL.omega**2 * math.exp(-SWELL.wavenumber * rest))
    assert relative / dt == pytest.approx(P.k_uF * u / P.m * (1.0 - up / 9.81), rel=1e-4)


def test_drag_takes_the_relative_motion_and_the_wave_gives_none():
    # Released at rest in the mean level's frame, a neutral drifter is dragged into
    # the orbit: its kinetic energy relative to the water only falls.
    sea = Sea([SWELL])
    plant = Plant(P, sea=sea)
    x, relative = np.array([3.0, -SWELL.amplitude * SWELL.omega, 0.0]), []
    for k in range(120):
        x = plant.step(x, 0.0, 0.25, t=0.25 * k)
        relative.append(abs(x[1] - sea.velocity(0.25 * (k + 1), x[0])))
    assert relative[0] > 0.1
    assert np.all(np.diff(relative) <= 1e-12)
    assert relative[-1] < 0.1 * relative[0]


def test_at_the_surface_the_drifter_rides_it_and_never_rises_through():
    sea = Sea([SWELL])
    plant = Plant(P, sea=sea)
    x = np.array([0.0, 0.0, -50.0])  # light, afloat: it rides the surface, pressure zero
    for k in range(20):
        x = plant.step(x, -50.0, 1.0, t=float(k))
        assert x[0] == 0.0 and x[1] == 0.0
        assert sea.pressure_depth(k + 1.0, x[0]) == 0.0
    x = np.array([2.0, -0.3, -100.0])  # rising fast: stopped at the surface, no bounce
    for k in range(30):
        x = plant.step(x, -100.0, 1.0, t=float(k))
        assert x[0] >= 0.0
    assert x[0] == 0.0 and x[1] == 0.0


@settings(max_examples=60, deadline=None)
@given(d=st.one_of(st.just(0.0), st.floats(0.0, 30.0)), v=st.floats(-0.4, 0.4), u=st.floats(-100.0, 100.0),
       u_c=st.floats(-200.0, 200.0), t=st.floats(0.0, 100.0), dt=st.floats(0.01, 5.0))
def test_in_swell_the_actuator_still_never_chatters_and_the_drifter_stays_below_the_surface(d, v, u, u_c, t,
                                                                                             dt):
    params = P.replace(air_volume=5.0)  # the depth force at the pressure depth, integrated
    report = Plant(params, sea=Sea([SWELL])).advance(np.array([d, v, u]), u_c, dt, t=t)
    assert np.all(np.isfinite(report.x)) and report.x[0] >= 0.0
    assert report.pump_time * report.valve_time == 0.0 and report.switches == 0
    lo, hi = sorted((u, min(max(u_c, params.u_min), params.u_max)))
    assert lo <= report.x[2] <= hi


def test_steeper_than_breaking_is_refused():
    SurfaceWaves(amplitude=2.0, period=8.0)  # a k = 0.13
    with pytest.raises(ValueError, match="breaks"):
        SurfaceWaves(amplitude=1.0, period=2.0)  # a k = 1.0: its particle map folds


def test_other_water_is_hydrostatic_and_models_compose_their_pressure():
    waves = Sea([InternalWaves(3.0, 600.0)])
    assert waves.water.hydrostatic and waves.pressure_depth(100.0, 7.0) == 7.0
    both = Sea([InternalWaves(3.0, 600.0), SWELL])
    assert not both.water.hydrostatic and both.water.accelerates
    assert both.pressure_depth(2.0, 7.0) == pytest.approx(SWELL.pressure_depth(2.0, 7.0), abs=1e-15)
    assert both.depth_of_pressure(2.0, both.pressure_depth(2.0, 7.0)) == pytest.approx(7.0, abs=1e-12)
    res = simulate(make_controller("pid", P), 5.0, 60.0, params=P, sea=waves)
    assert np.array_equal(res.pressure_depth, res.depth)


def test_the_sensor_reads_the_pressure_depth_and_the_metrics_are_of_it():
    sea = Sea([SWELL])
    res = simulate(make_controller("pid", P), 3.0, 120.0, params=P, sea=sea, sensors=Sensors.ideal())
    assert np.array_equal(res.depth_reading[:-1], res.pressure_depth[:-1])
    assert np.max(np.abs(res.pressure_depth - res.depth)[res.depth > 1.0]) > 0.02
    assert np.array_equal(measured_depth(res), res.pressure_depth)


def test_the_passive_drifter_of_the_swell_scenario_holds_its_pressure():
    result, scenario = passive_run("surface-waves")
    mask = hold_mask(result, scenario)
    metrics = hold_metrics(result, mask, scenario.truth())
    assert metrics["p95_m"] < 1e-6 and metrics["starts_per_h"] == 0.0 and not metrics["surfaced"]
    below = np.percentile(np.abs(result.depth - result.setpoint)[mask], 95)
    assert below == pytest.approx(0.5 * (1 - math.exp(-SWELL.wavenumber * 3.0)), rel=0.02)


def test_the_depth_keeping_env_observes_and_rewards_the_pressure_depth():
    from drifter.envs import DepthKeepingEnv

    sea = Sea([SWELL])
    env = DepthKeepingEnv(setpoint=3.0, duration=30.0, x0=[3.0, sea.velocity(0.0, 3.0), 0.0],
                          sensors=Sensors.ideal(), sea=sea)
    env.reset(seed=1)
    for _ in range(10):
        obs, _, _, _, info = env.step(env.action(0.0))
        t, depth = info["t"], info["state"][0]
        assert obs[0] == pytest.approx(sea.pressure_depth(t, depth), abs=1e-12)
        assert info["depth_error_m"] == pytest.approx(sea.pressure_depth(t, depth) - 3.0, abs=1e-12)
    assert abs(depth - sea.pressure_depth(t, depth)) > 0.01  # the two differ under swell


def test_a_sea_with_swell_pickles_for_the_worker_processes():
    import pickle

    for water in ([InternalWaves(3.0, 600.0)], [InternalWaves(3.0, 600.0), SWELL]):
        sea = Sea(water)
        again = pickle.loads(pickle.dumps(sea))
        for name in ("velocity", "heave", "pressure_depth", "acceleration"):
            assert getattr(again, name)(2.0, 7.0) == getattr(sea, name)(2.0, 7.0), name
