"""The on-board pilot and the closed loop on readings: the interface, what is recorded, the hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drifter import DrifterParams, make_controller, make_estimator, make_pilot, simulate
from drifter.energy import actuator_energy, starts_per_hour
from drifter.estimators.bank import BankOptions
from drifter.estimators.ekf import EKFOptions
from drifter.pilot import DEFAULT_ESTIMATOR, PRESETS, default_estimator
from drifter.planner import HoldPlanner
from drifter.sensors import Sensors

P = DrifterParams()


def test_the_pilot_returns_absolute_targets_from_readings():
    pilot = make_pilot("pid", P, "ekf", hold=False)
    assert pilot.name == "pid+ekf" and pilot.dt == 1.0
    u = pilot.step(0.0, 0.0, 30.0, 5.0)  # the first update holds the actuator's own reading
    assert P.u_min <= u <= P.u_max
    assert math.isfinite(pilot.neutral)
    u2 = pilot.step(1.0, math.nan, math.nan, 5.0)  # readings missing: predicted, never NaN
    assert math.isfinite(u2) and np.all(np.isfinite(pilot.x_hat))


def test_make_pilot_checks_its_parts():
    with pytest.raises(ValueError, match="differ"):
        make_pilot(make_controller("pid", P), P, make_estimator("ekf", P, dt=2.0))
    with pytest.raises(ValueError, match="controller options"):
        make_pilot(make_controller("pid", P), P, kp=1.0)
    pilot = make_pilot("rate-mpc", P)
    assert isinstance(pilot.planner, HoldPlanner)
    assert pilot.settings()["controller"]["adapt_mechanics"] is False  # rate-mpc's pilot default
    assert pilot.settings()["estimator"]["name"] == DEFAULT_ESTIMATOR == "ekf-bank"


def test_the_default_estimator_is_the_bank_but_where_the_water_is_named_or_still():
    # The bank of EKFs, unless the options name the EKF's own water model or the pilot holds in
    # the water's frame (where the water is still): then the EKF.
    assert default_estimator() == default_estimator({"depth_latency": 2}) == "ekf-bank"
    assert default_estimator({"water": "ou"}) == default_estimator({"heave": False}) == "ekf"
    assert default_estimator(EKFOptions()) == "ekf" and default_estimator(BankOptions()) == "ekf-bank"
    assert default_estimator(water_frame=True) == "ekf"
    assert make_pilot("rate-mpc", P, estimator_options={"water": "ou"}).estimator.name == "ekf"
    assert make_pilot("rate-mpc", P, pilot_options={"water_frame": True}).estimator.name == "ekf"
    assert make_pilot("rate-mpc", P, **PRESETS["still"]).estimator.name == "ekf"


def test_simulate_records_truth_readings_and_estimates():
    truth = P.replace(neutral_offset=25.0)
    res = simulate(make_pilot("rate-mpc", P), 3.0, 400.0, params=truth, x0=[0.0, 0.0, 25.0],
                   sensors=Sensors.default(2))
    n = len(res.t) - 1
    for column in ("depth_reading", "actuator_reading", "est_depth", "est_velocity", "est_actuator",
                   "est_neutral"):
        assert np.all(np.isfinite(res.series[column][:n]))
    assert np.std(res.depth_reading[:n] - res.depth[:n]) == pytest.approx(0.01, rel=0.15)
    assert abs(res.est_neutral[n - 1] - 25.0) < 0.5
    assert res.meta["sensors"]["pressure"]["noise"] == 0.01
    assert res.meta["pilot"]["estimator"]["name"] == DEFAULT_ESTIMATOR


def test_a_bare_controller_given_sensors_sees_raw_readings():
    res = simulate(make_controller("pid", P), 3.0, 50.0, sensors=Sensors.default(1))
    assert res.meta["pilot"]["estimator"]["name"] == "raw"
    n = len(res.t) - 1
    # the raw velocity is the finite difference of the depth readings
    np.testing.assert_allclose(res.est_velocity[1:n], np.diff(res.depth_reading[:n]), atol=1e-12)


def test_the_hold_leaves_the_actuator_still_between_reversals():
    res = simulate(make_pilot("rate-mpc", P), 5.0, 1800.0, x0=[0.0, 0.0, 0.0], sensors=Sensors.default(4))
    since = 900.0
    assert starts_per_hour(res, since) < 120  # without the hold: a start every sample
    assert np.abs(res.depth[900:] - 5.0).max() < 0.03
    assert actuator_energy(res, P) > 0.0



@pytest.mark.parametrize("seed", [0, 2])
def test_the_default_pilot_holds_a_drifter_livelier_than_its_datasheet(seed):
    # Drag 20 % lower, buoyancy gain 20 % higher, pump and valve 20 % slower than the pilot's
    # params: the estimated neutral point swings with the unexpected accelerations, and a
    # controller that followed it limit-cycled by +-0.5 m (rate-mpc's rate weight 1e-4).
    truth = P.scaled({"k": 0.8, "k_uF": 1.2, "k_p": 0.8, "k_pq": 0.8}).replace(neutral_offset=30.0)
    res = simulate(make_pilot("rate-mpc", P), 10.0, 1500.0, params=truth, x0=[0.0, 0.0, 30.0],
                   sensors=Sensors.default(seed))
    hold = res.t >= 600.0
    assert np.sqrt(np.mean((res.depth[hold] - 10.0) ** 2)) <= 0.02  # m: the corners' goal


@pytest.mark.parametrize(("controller", "bound"), [("rate-mpc", 0.03), ("mccmpc", 0.02)])
def test_the_default_pilot_lands_an_ascent_on_a_drifter_braking_weaker_than_its_datasheet(controller, bound):
    # Drag 20 % higher and buoyancy gain, pump and valve 20 % lower than the pilot's params: the
    # slow valve brakes a 10 -> 2 m ascent more weakly than the plan expects. rate-mpc plans
    # on half the valve's rate (its pilot's ascent_margin; measured 2.6 %), mccmpc keeps within
    # the valve's braking envelope (ascent_envelope; measured 1.0 %); without them these
    # ascents overshot by a quarter of the step, to the surface.
    truth = P.scaled({"k": 1.2, "k_uF": 0.8, "k_p": 0.8, "k_pq": 0.8}).replace(neutral_offset=30.0)
    res = simulate(make_pilot(controller, P), 2.0, 400.0, params=truth,
                   x0=[10.0, 0.0, truth.neutral_point(10.0)], sensors=Sensors.default(0))
    assert (2.0 - res.depth.min()) / 8.0 <= bound


def test_the_water_frame_reads_the_depth_from_the_setpoint_at_its_last_jump():
    # The setpoint moves by 5 cm a sample (the water's heave), then jumps by a metre: the
    # estimator reads the depth less the motion since the last jump, the controller holds
    # the setpoint at that jump.
    from drifter.pilot import SETPOINT_JUMP

    pilot = make_pilot("rate-mpc", pilot_options={"water_frame": True})
    seen, targets = [], []
    update, step = pilot.estimator.update, pilot.controller.step
    pilot.estimator.update = lambda t, depth, a, u: seen.append(depth) or update(t, depth, a, u)
    pilot.controller.step = lambda t, x, r: targets.append(r) or step(t, x, r)
    setpoints = [9.0, 9.05, 9.1, 10.1, 10.15]
    assert 0.05 < SETPOINT_JUMP < 1.0
    for k, r in enumerate(setpoints):
        pilot.step(float(k), 9.0, 0.0, r)
    np.testing.assert_allclose(seen, [9.0, 8.95, 8.9, 9.0, 8.95])
    np.testing.assert_array_equal(targets, [9.0, 9.0, 9.0, 10.1, 10.1])
    with pytest.raises(ValueError, match="water_frame"):
        make_pilot("rate-mpc", pilot_options={"water_frame": "yes"})


@pytest.mark.slow
def test_a_pilot_in_the_water_frame_keeps_an_isopycnal_with_few_starts():
    # The isopycnal scenario: the 1023.9 kg/m^3 surface heaved 2 m every 10 min. A drifter
    # left neutral on it follows it within 18 mm; the default pilot chases its depth, 0.11 m
    # p95 at 2930 starts an hour (measured); in the water frame it holds 29 mm at 76.
    from drifter.experiments.scenarios import ScenarioRun, run_scenario

    water = run_scenario(ScenarioRun("isopycnal", "rate-mpc", pilot={"pilot_options": {"water_frame": True}}))
    ground = run_scenario(ScenarioRun("isopycnal", "rate-mpc", pilot={}))
    assert water["p95_m"] <= 0.04 and water["starts_per_h"] <= 120.0
    assert ground["starts_per_h"] >= 1000.0
