"""The loop contract: what simulate needs from a controller, checked before the run; options
validated per controller; every run rebuildable from its sidecar TOML alone."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from drifter import ControllerLike, DrifterParams, Result, controller_names, make_controller, simulate
from drifter.controllers.base import Controller, ControllerOptions
from drifter.io import read_toml

P = DrifterParams()
# The controllers whose runs are cheap enough to rebuild in every test session.
FAST = [name for name in controller_names() if name != "rate-nlp"]


def test_a_controller_for_another_sample_time_is_refused_before_the_run():
    ctrl = make_controller("rate-mpc", P, dt=1.0)
    calls = []
    ctrl.step = lambda *a: calls.append(a) or 0.0
    with pytest.raises(ValueError, match="designed for dt = 1 s but the loop runs at dt = 5 s"):
        simulate(ctrl, 5.0, 100.0, dt=5.0)
    assert not calls


def test_the_same_controller_built_for_the_loop_sample_time_runs():
    res = simulate(make_controller("rate-mpc", P, dt=5.0), 5.0, 300.0, dt=5.0)
    assert res.meta["controller"]["dt"] == 5.0 and np.all(np.isfinite(res.depth))


class _NoDt:
    name = "nodt"
    params = P

    def reset(self) -> None:
        pass

    def step(self, t: float, x: object, r: float) -> float:
        raise AssertionError("must not be called")


def test_the_protocol_is_checked_before_the_first_step():
    assert not isinstance(_NoDt(), ControllerLike)
    with pytest.raises(TypeError, match=r"lacks \['dt'\]"):
        simulate(_NoDt(), 1.0, 10.0)


class _Hold:
    """A controller of one's own: not a Controller subclass, only the protocol."""

    name = "hold"
    params = P
    dt = 1.0

    def reset(self) -> None:
        pass

    def step(self, t: float, x: np.ndarray, r: float) -> float:
        return float(x[2])


def test_any_object_speaking_the_protocol_runs():
    assert isinstance(_Hold(), ControllerLike)
    res = simulate(_Hold(), 1.0, 10.0, x0=[2.0, 0.0, 0.0])
    np.testing.assert_allclose(res.depth, 2.0)
    assert res.meta["controller"] == {"name": "hold", "params": P.to_dict(), "dt": 1.0}


@pytest.mark.parametrize("name", controller_names())
def test_an_unknown_option_names_the_known_ones(name):
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['foo'\] for controller") as info:
        make_controller(name, P, foo=1)
    assert "dt" in str(info.value)


@pytest.mark.parametrize(("name", "option", "value"), [
    ("pid", "kp", "big"), ("mccmpc", "Np", 2.5), ("mccmpc", "literal", 1.0), ("rate-mpc", "adapt", "yes"),
])
def test_a_value_of_the_wrong_kind_names_the_option(name, option, value):
    with pytest.raises(ValueError, match=f"option '{option}' must be"):
        make_controller(name, P, **{option: value})


def test_options_belong_to_each_controller():
    a, b = make_controller("pid", P, kp=1.0), make_controller("pid", P)
    assert a.settings()["kp"] == 1.0 and b.settings()["kp"] == 2.3
    assert a.options is not b.options
    with pytest.raises(AttributeError):
        a.options.kp = 5.0  # frozen


@pytest.mark.parametrize("name", controller_names())
def test_settings_hold_every_option_with_its_effective_value(name):
    ctrl = make_controller(name, P)
    settings = ctrl.settings()
    assert set(settings) == set(ctrl.Options.known())
    assert None not in settings.values()  # resolved defaults (a TOML cannot hold None)
    again = make_controller(name, P, **settings)
    assert again.settings() == settings


@pytest.mark.parametrize("name", FAST)
def test_a_run_is_rebuilt_from_its_sidecar_alone(name, tmp_path):
    options = {"pid": {"kp": 3.0}, "mccmpc": {"Np": 30, "R": 0.5}}.get(name, {})
    truth = P.replace(k=33.0)
    first = simulate(make_controller(name, P, **options), 4.0, 150.0, params=truth, x0=[1.0, 0.0, 5.0])
    csv_path, toml_path = first.save(tmp_path / "run")
    sidecar = read_toml(toml_path)
    ctrl = make_controller(**sidecar["controller"])
    plant = DrifterParams.from_dict(sidecar["plant"]["params"])
    again = simulate(ctrl, 4.0, sidecar["duration"], params=plant, x0=sidecar["x0"], dt=sidecar["dt"])
    np.testing.assert_array_equal(again.x, first.x)
    np.testing.assert_array_equal(Result.load(csv_path).depth, first.depth)


def test_a_subclass_of_its_own_keeps_the_older_constructor():
    class Constant(Controller):
        name = "constant"

        def _step(self, t, x, r):
            return 10.0

    ctrl = Constant(P, 2.0)
    assert ctrl.dt == 2.0 and ctrl.settings() == {"dt": 2.0}
    assert isinstance(ctrl.options, ControllerOptions)


def test_table_command_refuses_an_unknown_option_cleanly():
    out = subprocess.run([sys.executable, "-m", "drifter.cli", "table", "--controllers", "mccmpc",
                          "--setpoints", "3", "--set", "mccmpc.foo=1"], capture_output=True, text=True)
    assert out.returncode == 1
    assert "Traceback" not in out.stderr
    assert "unknown option(s) ['foo'] for controller 'mccmpc'" in out.stderr and "Np" in out.stderr


def test_table_footer_names_the_settings_used(capsys):
    from drifter.cli import main

    assert main(["table", "--controllers", "pid", "--setpoints", "2", "--duration", "60",
                 "--window", "20", "--set", "pid.kp=3"]) == 0
    out = capsys.readouterr().out
    assert "library defaults, with --set" in out and "kp=3.0" in out and "ki=0.01" in out
    assert main(["table", "--controllers", "mccmpc", "--setpoints", "2", "--duration", "60",
                 "--window", "20", "--paper"]) == 0
    assert "the paper's tuning procedure" in capsys.readouterr().out


def test_import_drifter_loads_neither_casadi_nor_scipy():
    code = ("import sys, drifter; "
            "print(sorted(m for m in ('casadi', 'scipy', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("name", FAST)
def test_a_reset_controller_repeats_its_run_to_the_bit(name):
    # reset forgets everything, a solver's warm start too: the same states give the same
    # targets however the controller was used before (a warm start from the last run's final
    # solve moved mccmpc's and mpc's first targets by about 1e-12).
    controller = make_controller(name, DrifterParams())
    states = [np.array([0.1 * k, 0.05, 30.0 - 0.2 * k]) for k in range(40)]

    def run() -> np.ndarray:
        controller.reset()
        return np.array([controller.step(float(k), x, 10.0) for k, x in enumerate(states)])

    assert np.array_equal(run(), run())
