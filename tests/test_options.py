"""Every options object is an OptionSet (validated, frozen, an unknown key named)."""

from __future__ import annotations

import dataclasses

import pytest

from drifter import DrifterParams, make_pilot
from drifter.energy import EnergyModel, sample_energy
from drifter.envs import DepthKeepingEnv, Reward
from drifter.estimators.ekf import EKFOptions
from drifter.options import OptionSet
from drifter.pilot import DEADBAND_RANGE, Pilot, PilotOptions
from drifter.runtime import RuntimeOptions, ServerOptions
from drifter.safety.supervisor import SupervisorLimits

P = DrifterParams()

OPTION_SETS = [SupervisorLimits, PilotOptions, RuntimeOptions, ServerOptions, EnergyModel, Reward]


@pytest.mark.parametrize("cls", OPTION_SETS, ids=lambda c: c.__name__)
def test_each_options_object_refuses_an_unknown_key_by_name(cls):
    assert issubclass(cls, OptionSet) and dataclasses.is_dataclass(cls)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['bogus_key'\].*known: "):
        cls.from_mapping("it", {"bogus_key": 1.0})
    with pytest.raises(ValueError, match="bogus_key"):
        cls.of({"bogus_key": 1.0})
    with pytest.raises(TypeError, match="bogus_key"):
        cls(bogus_key=1.0)
    options = cls()
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.bogus_key = 1.0  # frozen
    assert cls.from_mapping("it", options.to_dict()) == options  # every effective value, rebuilt
    assert cls.of(options) is options and cls.of(None) == options


def test_the_options_objects_keep_their_keywords_and_checks():
    power = EnergyModel(pump_power=2).pump_power
    assert power == 2.0 and isinstance(power, float)
    with pytest.raises(ValueError, match="pump_efficiency"):
        EnergyModel(pump_efficiency=1.5)
    with pytest.raises(ValueError, match="valve_start"):
        EnergyModel(valve_start=-1.0)
    with pytest.raises(ValueError, match="reward weight 'starts'"):
        Reward(starts=-0.1)
    with pytest.raises(ValueError, match="runtime option 'grace'"):
        RuntimeOptions(grace=0.0)
    assert RuntimeOptions(link_timeout=None, grace=15).grace == 15.0
    with pytest.raises(ValueError, match="port"):
        ServerOptions(port=70000)
    assert ServerOptions(port=8.0).port == 8  # an integral float is an int
    with pytest.raises(ValueError, match="option 'fast' must be bool"):
        ServerOptions(fast="yes")
    with pytest.raises(ValueError, match="follow"):
        PilotOptions(follow=0.0)
    with pytest.raises(ValueError, match="deadband"):
        PilotOptions(deadband=-1.0)
    assert PilotOptions().deadband_range == DEADBAND_RANGE
    assert sample_energy(10.0, 1.0, 0.0, 1, P, {"pump_start": 0.0}) < sample_energy(10.0, 1.0, 0.0, 1, P)


def test_the_env_takes_its_reward_and_energy_as_mappings():
    env = DepthKeepingEnv(reward={"starts": 0.5}, energy={"pump_power": 3.0})
    assert env.reward_weights == Reward(starts=0.5) and env.energy_model == EnergyModel(pump_power=3.0)
    with pytest.raises(ValueError, match="strats"):
        DepthKeepingEnv(reward={"strats": 0.5})


def test_the_pilot_gathers_its_options():
    pilot = make_pilot("pid", P, hold=False, follow=2.0, deadband=0.5)  # the keywords as before
    assert pilot.options == PilotOptions(follow=2.0, deadband=0.5)
    assert (pilot.follow, pilot.deadband, pilot.pulse_factor) == (2.0, 0.5, 0.9)
    assert pilot.settings()["deadband_range"] == DEADBAND_RANGE and pilot.settings()["follow"] == 2.0
    wide = make_pilot("pid", P, hold=False, pilot_options={"deadband_range": 2.0, "deadband": 1.0},
                      deadband=1.5)  # a keyword over the options
    assert wide.options == PilotOptions(deadband=1.5, deadband_range=2.0)
    with pytest.raises(ValueError, match="dead_band"):
        make_pilot("pid", P, pilot_options={"dead_band": 1.0})
    same = Pilot(pilot.controller, pilot.estimator, P, 2.0, 0.5)  # positional, as before
    assert same.options == pilot.options


def test_make_pilot_takes_the_estimators_options_object():
    pilot = make_pilot("pid", P, hold=False, estimator_options=EKFOptions(water="ou", water_std=0.05))
    settings = pilot.estimator.settings()
    assert settings["water"] == "ou" and settings["water_std"] == 0.05
    with pytest.raises(ValueError, match="dt"):
        make_pilot("pid", P, estimator_options=EKFOptions(dt=2.0))
