"""The run layer: a RunSpec built once by execute, the same run as the loop given the same parts."""

from __future__ import annotations

import numpy as np
import pytest

from drifter import DrifterParams, make_pilot, simulate
from drifter.runs import Agent, RunSpec, execute
from drifter.seeding import seed_run
from drifter.sensors import Sensors

P = DrifterParams()
TRUTH = P.replace(neutral_offset=20.0)


def test_execute_is_the_loop_on_the_parts_the_spec_names():
    spec = RunSpec(Agent("pid", pilot={"hold": False}), 3.0, 120.0, TRUTH, P, Sensors.default(4), seed=9)
    result = execute(spec)
    sensors = seed_run(9, sensors=Sensors.default(4)).sensors
    expected = simulate(make_pilot("pid", P, hold=False), 3.0, 120.0, params=TRUTH,
                        x0=[0.0, 0.0, TRUTH.neutral_point(0.0)], sensors=sensors)
    for name in ("depth", "actuator", "u_c", "depth_reading", "est_depth"):
        np.testing.assert_array_equal(result.series[name], expected.series[name])


def test_a_seed_reproduces_a_run_and_another_draws_other_noise():
    def run(seed: int) -> np.ndarray:
        spec = RunSpec(Agent("pid", pilot={"hold": False}), 3.0, 60.0, TRUTH, P, Sensors.default(), seed=seed)
        return execute(spec).depth_reading

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_a_controller_alone_is_given_the_true_state():
    result = execute(RunSpec(Agent("mccmpc"), 3.0, 200.0))
    assert abs(result.depth[-1] - 3.0) < 0.06 and "depth_reading" not in result.series


def test_a_mission_is_flown_in_the_run_sea():
    # An isopycnal's depth moves with the internal waves: the setpoint is the mission's in this sea.
    from drifter.missions.scenario import load_scenario

    scenario = load_scenario("isopycnal")
    truth = scenario.truth(P)
    spec = RunSpec(Agent("rate-mpc", pilot={}), scenario.mission, 300.0, truth, P, sea=scenario.sea)
    result = execute(spec)
    follow = scenario.mission.setpoint(scenario.sea, 0.0, truth)
    np.testing.assert_allclose(result.setpoint, [follow(t) for t in result.t])
    assert np.ptp(result.setpoint) > 0.1  # m: the isopycnal heaved


def test_an_agent_refuses_what_it_cannot_be():
    with pytest.raises(ValueError, match="supervisor watches a pilot"):
        Agent("pid", supervisor={})
    with pytest.raises(ValueError, match="own 'hold' option"):
        Agent("pid", pilot={}, hold=True)
