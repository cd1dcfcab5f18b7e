"""Seeds: one SeedSequence a run, a stream for each random part by its name; another seed
draws another sea, the same seed the same run bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from drifter import seeding
from drifter.campaign.execute import simulate_run
from drifter.campaign.runner import run_in_memory
from drifter.campaign.spec import CampaignSpec
from drifter.envs import DepthKeepingEnv
from drifter.safety.faults import make_fault
from drifter.sea import InternalWaves, Sea, Turbulence
from drifter.sensors import Sensors

METRICS = ("steady_rmse_m", "steady_p95_m", "rmse_m", "energy_j")  # pid starts every sample


def turbulence_campaign(seeds):
    return CampaignSpec.from_mapping({"campaign": {
        "controllers": ["pid"], "scenarios": ["turbulence"], "seeds": seeds, "estimator": "none"}})


def test_the_seeds_of_a_turbulence_campaign_draw_three_seas():
    rows = run_in_memory(turbulence_campaign(3), workers=1)
    assert [row["status"] for row in rows] == ["ok"] * 3
    for metric in METRICS:
        values = [row[metric] for row in rows]
        assert len(set(values)) == 3, (metric, values)


def test_the_same_seed_is_the_same_run_bit_for_bit():
    spec = turbulence_campaign([0, 5])
    run = spec.runs()[1]
    first = simulate_run(spec, run)
    again = simulate_run(turbulence_campaign([5]), turbulence_campaign([5]).runs()[0])  # a fresh spec
    for name in ("depth", "velocity", "actuator", "water_velocity"):
        np.testing.assert_array_equal(first.series[name], again.series[name])
    other = simulate_run(spec, spec.runs()[0])
    assert not np.array_equal(first.series["water_velocity"], other.series["water_velocity"])


def _held_states(env, seed, steps=60):
    env.reset(seed=seed)
    states = []
    for _ in range(steps):
        states.append(env.step(env.action(env.state[2]))[4]["state"])
    return np.array(states)


def test_the_envs_resets_of_other_seeds_meet_other_water():
    sea = Sea([InternalWaves(amplitude=1.0, period=300.0), Turbulence(std=0.02, seed=4)], profile=None)
    env = DepthKeepingEnv(setpoint=5.0, sea=sea, x0=(5.0, 0.0, 0.0), duration=60, sensors=Sensors.ideal())
    a, b, c = _held_states(env, 1), _held_states(env, 1), _held_states(env, 2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, 0], c[:, 0])  # the held drifter moved with other water
    assert env.episode_sea.water.models[1] is not sea.water.models[1]  # the sea given is left as it is
    assert env.episode_sea.water.models[0] is sea.water.models[0]  # nothing random in a wave


def _noise(sensors, n=200):
    sensors.reset()
    return [sensors.read(float(k), [10.0, 0.0, 30.0]) for k in range(n)]


def test_a_parts_stream_is_its_own_adding_a_fault_or_a_model_changes_no_other():
    alone = seeding.seed_run(3, sensors=Sensors.default())
    spiked = seeding.seed_run(3, sensors=Sensors.default(), faults=[make_fault("pressure-spikes")])
    assert _noise(alone.sensors) == _noise(spiked.sensors)
    assert spiked.faults[0].settings() == make_fault("pressure-spikes").settings()  # its options kept
    # the spikes of the run are not those of the fault's own seed, nor the noise's stream
    own = make_fault("pressure-spikes")
    assert [own._rng.random() for _ in range(50)] != [spiked.faults[0]._rng.random() for _ in range(50)]
    one = seeding.seed_run(3, sea=Sea([Turbulence(seed=1)]))
    two = seeding.seed_run(3, sea=Sea([InternalWaves(), Turbulence(seed=1), Turbulence(seed=1)]))
    times = np.arange(0.0, 300.0, 7.0)
    first = [one.sea.water.models[0].velocity(t, 1.0) for t in times]
    assert first == [two.sea.water.models[1].velocity(t, 1.0) for t in times]  # before it: a wave
    assert first != [two.sea.water.models[2].velocity(t, 1.0) for t in times]  # the second its own


def test_a_components_own_seed_is_the_base_of_its_stream():
    times = np.arange(0.0, 100.0, 3.0)
    stream = seeding.child(seeding.run_sequence(2), "sea")

    def water(model):
        return [model.velocity(t, 1.0) for t in times]

    assert water(Turbulence(seed=1).reseeded(stream)) == water(Turbulence(seed=1).reseeded(stream))
    assert water(Turbulence(seed=1).reseeded(stream)) != water(Turbulence(seed=2).reseeded(stream))
    assert water(Turbulence(seed=1).reseeded(stream)) != water(Turbulence(seed=1))
    # no stream: the seed's own draws, as ever
    rng = np.random.default_rng(1)
    rng.standard_normal(4096)  # a block's increments, then the stationary start
    assert Turbulence(seed=1, std=1.0).velocity(0.0, 1.0) == rng.standard_normal()
    default = Sensors.default()
    assert _noise(Sensors.default(7)) == _noise(Sensors(default.pressure, default.flow, 7))
    assert _noise(default.reseeded(None)) == _noise(default)


def test_a_stream_is_keyed_by_the_parts_name():
    root = seeding.run_sequence(4)
    assert seeding.child(root, "sensors").spawn_key == (seeding.key("sensors"),)
    assert seeding.child(root, "sea", "turbulence", 0).spawn_key == (
        seeding.key("sea"), seeding.key("turbulence"), 0)
    draws = {name: seeding.generator(0, seeding.child(root, name)).random() for name in ("a", "b", "sensors")}
    assert len(set(draws.values())) == 3
    assert seeding.generator(5).random() == np.random.default_rng(5).random()
    with pytest.raises(ValueError, match="seed"):
        seeding.run_sequence(-1)


def test_a_scenario_run_of_a_seed_reseeds_its_sea_and_one_without_keeps_the_scenarios(tmp_path):
    from drifter import DrifterParams, make_pilot, simulate
    from drifter.experiments.scenarios import ScenarioRun
    from drifter.experiments.scenarios import simulate_run as scenario_run
    from drifter.missions.scenario import load_scenario

    path = tmp_path / "churn.toml"
    path.write_text('[scenario]\nsettle = 60.0\n'
                    'mission = { segments = [{ depth = 4.0, duration = 120.0 }] }\n'
                    '[scenario.sea]\n'
                    'water = [{ model = "turbulence", std = 0.02, correlation = 60.0, seed = 1 }]\n')

    def water(seed):
        result, _ = scenario_run(ScenarioRun(str(path), "pid", seed=seed))
        return np.asarray(result.series["water_velocity"])

    own, one, two = water(None), water(1), water(2)
    np.testing.assert_array_equal(one, water(1))
    assert not np.array_equal(one, two) and not np.array_equal(own, one)
    scenario = load_scenario(path)  # no seed: the scenario's own draws, as they were
    truth = scenario.truth()
    plain = simulate(make_pilot("pid", DrifterParams()),
                     scenario.mission.setpoint(scenario.sea, 0.0, truth), scenario.duration,
                     params=truth, x0=[0.0, 0.0, truth.neutral_point(0.0)], sensors=scenario.sensors,
                     sea=scenario.sea)
    np.testing.assert_array_equal(own, plain.series["water_velocity"])


def test_the_fault_tables_seed_reseeds_the_sensors_and_the_fault():
    from drifter.experiments.fault_table import Scenario, run_scenario

    short = {"controller": "pid", "fault": "pressure-spikes", "onset": 30.0, "mission_time": 120.0,
             "duration": 200.0}
    rows = [run_scenario(Scenario(**short, seed=seed)) for seed in (3, 3, 4)]
    assert rows[0] == rows[1] and rows[0]["max_depth_m"] != rows[2]["max_depth_m"]
