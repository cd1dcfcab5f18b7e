"""The bank of EKFs: the model whose forecasts fit the readings leads, and leading changes nothing."""

from __future__ import annotations

import pytest

from drifter import DrifterParams, make_estimator, make_pilot, simulate
from drifter.estimators.bank import BankOptions
from drifter.sensors import Sensors


def _readings(sea: object = None, duration: float = 900.0, truth: DrifterParams | None = None, sensors=None):
    truth = truth if truth is not None else DrifterParams(neutral_offset=30.0)
    pilot = make_pilot("rate-mpc", DrifterParams(), hold=False)
    res = simulate(pilot, 10.0, duration, params=truth, x0=[0.0, 0.0, truth.neutral_point(0.0)],
                   sensors=sensors or Sensors.default(0), sea=sea)
    return res


def _replay(estimator, res) -> list[tuple[float, float, float, float]]:
    """The estimator's estimates on a run's readings and its held targets."""
    out, held = [], float(res.actuator_reading[0])
    for i in range(len(res.t) - 1):
        estimator.update(res.t[i], res.depth_reading[i], res.actuator_reading[i], held)
        out.append(estimator.estimate())
        held = float(res.u_c[i])
    return out


def test_in_still_water_the_still_model_leads_and_the_bank_is_that_filter():
    res = _readings()
    bank = make_estimator("ekf-bank", DrifterParams())
    plain = make_estimator("ekf", DrifterParams())
    assert _replay(bank, res) == _replay(plain, res)  # to the bit
    assert bank.leader == "none"


@pytest.mark.slow
def test_in_internal_waves_the_waves_model_takes_the_lead():
    from drifter.missions.scenario import load_scenario

    scenario = load_scenario("internal-waves")
    res = _readings(scenario.sea, 900.0, scenario.truth(), scenario.sensors)
    bank = make_estimator("ekf-bank", DrifterParams())
    _replay(bank, res)
    assert bank.leader in ("waves", "waves-drag")
    # By far: the still model foresees the depth of a drifter the waves move much worse.
    assert bank.weights[bank.leader] > bank.weights["none"] + 10 * bank.options.margin


@pytest.mark.slow
def test_in_internal_waves_the_bank_finds_the_waves_one_filter_misses():
    # On this run the "waves" EKF alone settles on waves of a third of the true amplitude a
    # quarter period off, their push taken for strong stratification: p95 0.08 m at over 500
    # starts an hour. The bank's second explanation of the waves, from little buoyancy,
    # finds the true ones and leads.
    import dataclasses
    import math

    import numpy as np

    from drifter.experiments.scenarios import ScenarioRun, hold_mask, hold_metrics
    from drifter.missions.scenario import load_scenario
    from drifter.pilot import PRESETS
    from drifter.runs import execute

    scenario = load_scenario("internal-waves")
    pilot = make_pilot("rate-mpc", DrifterParams(), **PRESETS["bank"])
    spec = dataclasses.replace(ScenarioRun("internal-waves", seed=3).run_spec(scenario), agent=pilot)
    res = execute(spec)
    metrics = hold_metrics(res, hold_mask(res, scenario), scenario.truth())
    (wave,) = scenario.sea.water.models
    true_amplitude = wave.amplitude * 2.0 * math.pi / wave.period  # m/s
    w, _ = pilot.estimator.water_forecast(np.linspace(0.0, wave.period, 121))
    assert pilot.estimator.leader == "waves-drag"
    assert np.max(np.abs(w)) == pytest.approx(true_amplitude, rel=0.1)
    assert metrics["p95_m"] <= 0.05  # the scenario's goal


def test_bank_options_are_checked():
    assert BankOptions(models=["none", "ou"]).models == ("none", "ou")
    assert BankOptions().models == ("none", "waves", "waves-drag")
    with pytest.raises(ValueError, match="models"):
        BankOptions(models=("none", "tides"))
    with pytest.raises(ValueError, match="models"):
        BankOptions(models=("none", "none"))
    with pytest.raises(ValueError, match="leave 'water'"):
        BankOptions(water="ou")
    with pytest.raises(ValueError, match="unknown option"):
        make_estimator("ekf-bank", DrifterParams(), memroy=10.0)
