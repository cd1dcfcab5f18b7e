"""The Gymnasium environment: API checks, determinism, the plant's loop, reward and commands."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from drifter import DrifterParams, make_pilot, simulate
from drifter.energy import actuator_energy
from drifter.envs import ENV_ID, DepthKeepingEnv, PumpHoldValve
from drifter.missions.mission import MISSIONS
from drifter.sea import InternalWaves, Sea, Turbulence
from drifter.sensors import PressureSensor, Sensors

P = DrifterParams()


def test_registered_env_passes_gymnasiums_checker_without_a_warning():
    env = gym.make(ENV_ID, duration=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    assert env.unwrapped.spec.id == "drifter/DepthKeeping-v0"


def _episode(seed: int, steps: int = 80) -> tuple[np.ndarray, np.ndarray]:
    env = DepthKeepingEnv(duration=steps)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, reward, _, _, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
    return np.array(observations), np.array(rewards)


def test_an_episode_is_fixed_by_its_seed():
    a, ra = _episode(7)
    b, rb = _episode(7)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)
    c, _ = _episode(8)
    assert not np.array_equal(a[:, 2], c[:, 2])  # another drawn dive depth


class _Replay:
    """A controller that issues recorded targets: simulate's loop fed the env's actions."""

    name, dt = "replay", 1.0

    def __init__(self, targets: list[float]) -> None:
        self.params, self.targets = P, targets

    def reset(self) -> None:
        self.k = 0

    def step(self, t: float, x: np.ndarray, r: float) -> float:
        self.k += 1
        return self.targets[self.k - 1]


def test_the_env_runs_simulates_loop_and_its_reward_is_error_starts_and_energy():
    env = DepthKeepingEnv(setpoint=4.0, duration=120)
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    targets, infos, rewards = [], [], []
    for k in range(120):
        action = env.action(env.state[2]) if k % 3 else rng.uniform(-1, 1, 1)
        _, reward, terminated, truncated, info = env.step(action)
        targets.append(info["target"])
        infos.append(info)
        rewards.append(reward)
        assert not terminated and truncated == (k == 119)
    res = simulate(_Replay(targets), 4.0, 120, params=P)
    np.testing.assert_array_equal(res.x[1:], [i["state"] for i in infos])
    np.testing.assert_array_equal(res.starts[:-1], [i["starts"] for i in infos])
    assert sum(i["energy_J"] for i in infos) == pytest.approx(actuator_energy(res, P), rel=1e-12)
    expected = -((res.depth[1:] - 4.0) ** 2 + 0.1 * res.starts[:-1]) - 0.01 * np.array(
        [i["energy_J"] for i in infos])
    np.testing.assert_allclose(rewards, expected, rtol=1e-12)
    assert res.starts[:-1][1::3].sum() == 0  # a hold is no start


def test_in_a_moving_sea_the_env_runs_simulates_loop_too():
    sea = Sea([InternalWaves(amplitude=2.0, period=300.0), Turbulence(std=0.005, seed=4)], profile=None)
    env = DepthKeepingEnv(setpoint=6.0, sea=sea, x0=(6.0, 0.0, 0.0), duration=200)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    targets, states = [], []
    for k in range(200):
        _, _, _, _, info = env.step(env.action(env.state[2]) if k % 4 else rng.uniform(-0.05, 0.05, 1))
        targets.append(info["target"])
        states.append(info["state"])
    # the episode's sea: the same models, the turbulence on its stream of the episode's seed
    res = simulate(_Replay(targets), 6.0, 200, params=P, sea=env.episode_sea, x0=(6.0, 0.0, 0.0))
    np.testing.assert_array_equal(res.x[1:], states)
    assert np.ptp(res.water_velocity) > 0.01  # the water moved the drifter: not still water


def test_a_mission_sets_the_episode_its_setpoint_and_its_length():
    mission = MISSIONS["staircase"]
    env = DepthKeepingEnv(mission="staircase")
    assert env.steps == round(mission.duration) == 2400
    obs, _ = env.reset(seed=0)
    r = mission.setpoint(None, 0.0, P)
    for k in range(1, 400):
        obs, *_ = env.step(np.array([0.0]))
        assert obs[2] == r(float(k))  # 1 m, then 10 m from t = 300 s
    assert obs[2] == 10.0
    with pytest.raises(ValueError, match="not two of them"):
        DepthKeepingEnv(setpoint=3.0, mission="staircase")


def test_each_episode_draws_its_mission_from_the_list():
    env = DepthKeepingEnv(missions=["staircase", "yoyo"])
    drawn = []
    for seed in range(12):
        _, info = env.reset(seed=seed)
        drawn.append(info["mission"])
        assert env.steps == round(MISSIONS[info["mission"]].duration)
        obs, *_ = env.step(np.array([0.0]))
        assert obs[2] == MISSIONS[info["mission"]].setpoint(None, 0.0, P)(1.0)  # 1 m or 30 m
    assert set(drawn) == {"staircase", "yoyo"}
    assert env.reset(seed=3)[1]["mission"] == drawn[3]  # the draw is the seed's
    with pytest.raises(ValueError, match="at least one"):
        DepthKeepingEnv(missions=[])


def test_observation_is_the_readings_and_the_setpoint():
    env = DepthKeepingEnv(setpoint=[(0.0, 2.0), (30.0, 6.0)], duration=60)
    obs, info = env.reset(seed=0)
    for k in range(60):
        obs, *_, info = env.step(np.array([0.05]))
        d, u = info["state"][0], info["state"][2]
        assert abs(obs[0] - d) < 5 * 0.01 + 0.002  # 1 cm noise, 2 mm resolution
        assert abs(obs[1] - u) < 5 * 0.5
        assert obs[2] == (6.0 if k + 1 >= 30 else 2.0)
        assert obs in env.observation_space


def test_commands_pump_hold_valve_move_the_actuator_at_the_device_rates():
    env = PumpHoldValve(DepthKeepingEnv(setpoint=5.0, x0=(20.0, 0.0, 100.0), duration=10))
    env.reset(seed=0)
    _, _, _, _, info = env.step(PumpHoldValve.VALVE)
    assert info["state"][2] == pytest.approx(100.0 + P.valve_rate(20.0), rel=1e-3)
    _, _, _, _, info = env.step(PumpHoldValve.HOLD)
    assert info["starts"] == 0 and info["energy_J"] == 0.0
    u = info["state"][2]
    _, _, _, _, info = env.step(PumpHoldValve.PUMP)
    assert info["state"][2] == pytest.approx(u - P.k_p, rel=1e-12)
    assert info["starts"] == 1 and info["energy_J"] > 0.0
    with pytest.raises(ValueError, match="takes 0"):
        env.step(3)


def test_a_pilot_reads_the_observation_and_dives():
    """The on-board pilot (EKF + rate-mpc) is a policy of this env: readings in, target out."""
    env = DepthKeepingEnv(setpoint=3.0, duration=150)
    pilot = make_pilot("rate-mpc", P)
    obs, _ = env.reset(seed=2)
    pilot.reset()
    depths = []
    for k in range(150):
        obs, *_, info = env.step(env.action(pilot.step(k * env.dt, obs[0], obs[1], obs[2])))
        depths.append(info["state"][0])
    # into the 2 % band of the dive (the hold then wanders with the noise of the episode)
    assert np.min(np.abs(np.array(depths) - 3.0)) < 0.06


def test_reset_options_and_refusals():
    env = DepthKeepingEnv(duration=10)
    obs, info = env.reset(seed=1, options={"setpoint": 7.5, "x0": (3.0, 0.0, 0.0)})
    assert obs[2] == 7.5 and info["state"][0] == 3.0
    with pytest.raises(ValueError, match="dropouts"):
        DepthKeepingEnv(sensors=Sensors(PressureSensor(dropout=0.1)))
    with pytest.raises(ValueError, match="max_depth"):
        DepthKeepingEnv(setpoint=500.0)
    with pytest.raises(RuntimeError, match="reset"):
        DepthKeepingEnv().step(np.array([0.0]))
