"""The registries: the helper itself, each registry of drifter through its public functions,
the command line's choices from them, a water model of one's own in a scenario and the EKF."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from drifter import DrifterParams, make_controller, make_estimator, make_pilot, simulate
from drifter.cli import build_parser
from drifter.controllers import REGISTRY as CONTROLLERS
from drifter.controllers import controller_names, register_controller
from drifter.controllers.pid import PID
from drifter.estimators import REGISTRY as ESTIMATORS
from drifter.estimators import estimator_names, register_estimator
from drifter.estimators.ekf import WATER_OPTIONS, EKFOptions, water_options_for
from drifter.missions.scenario import load_scenario
from drifter.pilot import PRESETS, pilot_preset_names, register_pilot_preset
from drifter.plant import REGISTRY as PLANTS
from drifter.plant import Plant, make_plant, plant_names, register_plant
from drifter.registry import Registry, UnknownName
from drifter.safety.faults import REGISTRY as FAULTS
from drifter.safety.faults import PumpFault, fault_names, make_fault, register_fault
from drifter.sea import Sea
from drifter.sea.water import WaterModel, WaterMotion, register_water_model, water_model_names
from drifter.sensors import Sensors

P = DrifterParams()


# -- the helper -------------------------------------------------------------------------------


def test_a_registry_registers_lists_gets_and_makes():
    things = Registry("thing")
    things.register("list", list)
    things.register("fraction", "fractions:Fraction")  # lazy: imported when first asked for
    assert things.names() == ["list", "fraction"] and list(things) == ["list", "fraction"]
    assert "fraction" in things and "set" not in things and len(things) == 2
    assert things.make("list", (1, 2)) == [1, 2]
    from fractions import Fraction

    assert things.get("fraction") is Fraction and things["fraction"] is Fraction
    assert things.make("fraction", 1, 3) == Fraction(1, 3)
    assert things.name_of(Fraction(1, 2)) == "fraction" and things.name_of(3.0) is None


def test_a_registry_names_the_known_ones_for_an_unknown_name():
    things = Registry("thing")
    things.register("alpha", int)
    things.register("beta", float)
    message = r"unknown thing 'alpah' \(did you mean 'alpha'\?\); known: alpha, beta"
    with pytest.raises(ValueError, match=message):
        things.get("alpah")
    with pytest.raises(KeyError):  # a lookup error too
        things["gamma"]
    assert isinstance(UnknownName("x"), ValueError) and str(UnknownName("x")) == "x"


def test_a_registry_refuses_a_second_name_unless_replacing():
    things = Registry("thing")
    things.register("a", int)
    with pytest.raises(ValueError, match="already registered"):
        things.register("a", float)
    things.register("a", float, replace=True)
    assert things.get("a") is float
    things.remove("a")
    assert things.names() == []
    with pytest.raises(ValueError, match="module:attr"):
        things.register("b", "no-colon")
    with pytest.raises(ValueError, match="non-empty"):
        things.register("", int)


def test_a_registry_decorates_and_says_what_a_lazy_entry_lacks():
    things = Registry("thing")

    @things.register("double")
    def double(x):
        return 2 * x

    assert things.make("double", 4) == 8
    things.register("missing", "fractions:NoSuchThing")
    with pytest.raises(ValueError, match="has no 'NoSuchThing'"):
        things.get("missing")
    things.register("preset", {"a": 1})
    with pytest.raises(TypeError, match="not a factory"):
        things.make("preset")


# -- drifter's registries ---------------------------------------------------------------------


def test_the_public_functions_are_the_registries():
    assert controller_names() == sorted(CONTROLLERS.names())
    assert estimator_names() == sorted(ESTIMATORS.names()) == ["ekf", "ekf-bank", "kf", "raw"]
    assert plant_names() == PLANTS.names() == ["exact", "sgn", "sigmoid"]
    assert fault_names() == FAULTS.names() and fault_names()[0] == "pump-dead"
    assert water_model_names() == ["internal_waves", "turbulence", "surface_waves", "upwelling"]
    assert pilot_preset_names() == ["default", "moving-water", "waves", "bank", "still"]
    from drifter.experiments.scenarios import PILOTS

    assert PILOTS is PRESETS
    lookups = {"controller": lambda: make_controller("pdi"), "estimator": lambda: make_estimator("ekg"),
               "plant": lambda: make_plant("exactly"), "fault": lambda: make_fault("pump-deda"),
               "pilot preset": lambda: PRESETS["still-water"]}
    for kind, lookup in lookups.items():
        with pytest.raises(ValueError, match=f"unknown {kind} .*; known: "):
            lookup()


def test_the_command_line_choices_are_the_registries_names():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.choices and "simulate" in a.choices).choices

    def choices(command, option):
        return next(a for a in sub[command]._actions if option in a.option_strings).choices

    assert choices("simulate", "--plant") == plant_names()
    assert choices("scenario", "--pilot") == pilot_preset_names()
    assert choices("scenario", "--estimator") == choices("run", "--estimator") == estimator_names()
    assert choices("sim-server", "--fault") == choices("fault-table", "--faults") == fault_names()


class _Gentle(PID):
    name = "gentle-pid"


def test_a_users_controller_estimator_plant_and_fault_are_made_by_name():
    # (tests/conftest.py takes every registration out again after each test)
    register_controller("gentle-pid")(_Gentle)
    register_estimator("kf-too", "drifter.estimators.kf:KF")
    register_plant("reference", Plant)
    register_fault("pump-third", PumpFault, "the pump at a third of its rate", factor=1 / 3)
    assert "gentle-pid" in controller_names() and "kf-too" in estimator_names()
    assert isinstance(make_controller("gentle-pid", P, kp=1.0), _Gentle)
    assert make_estimator("kf-too", P).name == "kf"
    assert make_fault("pump-third", onset=5.0).settings()["factor"] == pytest.approx(1 / 3)
    with pytest.raises(ValueError, match="already registered"):
        register_controller("pid")(_Gentle)
    ours = simulate(make_controller("pid", P), 3.0, 60.0, plant="reference")
    theirs = simulate(make_controller("pid", P), 3.0, 60.0, plant="exact")
    np.testing.assert_array_equal(ours.depth, theirs.depth)


def test_a_pilot_preset_of_ones_own_runs_through_make_pilot():
    register_pilot_preset("wide-deadband", {"deadband": 2.0, "hold": False})
    pilot = make_pilot("pid", P, **PRESETS["wide-deadband"])
    assert pilot.deadband == 2.0 and pilot.planner is None
    with pytest.raises(ValueError, match="not a preset's"):
        register_pilot_preset("bad", {"controller": "pid"})


# -- a water model of one's own ---------------------------------------------------------------


@dataclass(frozen=True)
class Seiche(WaterModel):
    """A basin's standing wave: the whole column heaves by ``amplitude`` [m] over ``period`` [s]."""

    amplitude: float = 0.5
    period: float = 1800.0

    def validate(self) -> None:
        self.check_positive("amplitude", "period")

    def heave(self, t: float, z: float) -> float:
        return self.amplitude * math.sin(2.0 * math.pi * t / self.period)

    def velocity(self, t: float, z: float) -> float:
        omega = 2.0 * math.pi / self.period
        return self.amplitude * omega * math.cos(omega * t)


@pytest.fixture
def seiche():
    register_water_model("seiche", Seiche)
    return Seiche


def test_a_users_water_model_is_named_in_a_sea_and_simulated(seiche):
    sea = Sea.from_mapping({"water": [{"model": "seiche", "amplitude": 1.0, "period": 600.0}]})
    assert isinstance(sea.water.models[0], Seiche) and sea.water.models[0].amplitude == 1.0
    assert sea.to_dict()["water"] == [{"model": "seiche", "amplitude": 1.0, "period": 600.0}]
    res = simulate(make_controller("pid", P), 5.0, 300.0, sea=sea)
    at = list(zip(res.t, res.depth, strict=True))
    np.testing.assert_array_equal(res.water_velocity, [sea.velocity(t, d) for t, d in at])
    deep = res.depth > 2.0  # below the surface layer, where the water is still, the model's own
    assert deep.sum() > 200
    np.testing.assert_allclose(res.water_velocity[deep], [Seiche(1.0, 600.0).velocity(t, d)
                                                          for (t, d), ok in zip(at, deep, strict=True) if ok],
                               rtol=1e-3)
    assert res.meta["sea"]["water"][0]["model"] == "seiche"
    assert np.all(res.depth >= 0) and abs(res.depth[-1] - 5.0) < 1.0  # the controller holds in it
    with pytest.raises(ValueError, match="unknown option"):
        WaterMotion.from_mapping([{"model": "seiche", "amplitude": 1.0, "height": 2.0}])
    with pytest.raises(ValueError, match="must be finite and > 0"):
        WaterMotion.from_mapping([{"model": "seiche", "period": -1.0}])


def test_a_users_water_model_is_named_in_a_scenario_file(seiche, tmp_path):
    path = tmp_path / "basin.toml"
    path.write_text('[scenario]\nname = "basin"\ndescription = "a seiche"\nmission = "hold-10m-1h"\n'
                    '[scenario.sea]\nwater = [{ model = "seiche", amplitude = 0.8, period = 900.0 }]\n')
    scenario = load_scenario(path)
    assert scenario.sea.water.models == (Seiche(0.8, 900.0),)
    res = simulate(make_pilot("pid", P, hold=False), 10.0, 120.0, sensors=Sensors.ideal(), sea=scenario.sea)
    assert np.all(np.isfinite(res.depth))


def test_a_water_model_is_a_water_model_dataclass():
    with pytest.raises(TypeError, match="not a WaterModel"):
        register_water_model("bare", object)

    class Incomplete(WaterModel):  # no velocity: abstract
        pass

    with pytest.raises(TypeError, match="abstract"):
        Incomplete()


def test_the_ekf_says_which_water_models_it_carries(seiche):
    assert WATER_OPTIONS["ou"] == ("turbulence",) and WATER_OPTIONS["waves"] == ("internal_waves",)
    assert water_options_for("internal_waves") == ["waves", "push"]
    assert water_options_for("seiche") == [] and water_options_for("upwelling") == []
    with pytest.raises(ValueError, match="unknown water model"):
        water_options_for("tsunami")
    with pytest.raises(ValueError, match="'seiche' is a sea's water model the EKF does not carry"):
        EKFOptions(water="seiche")
    with pytest.raises(ValueError, match="that carry it: 'ou', 'push'"):
        make_estimator("ekf", P, water="turbulence")
    with pytest.raises(ValueError, match="must be one of"):
        EKFOptions(water="fog")


def test_registrations_do_not_outlive_their_test():
    assert "gentle-pid" not in controller_names() and "reference" not in plant_names()
    assert "seiche" not in water_model_names() and "wide-deadband" not in pilot_preset_names()
