"""The bank of EKFs: the model whose forecasts fit the readings leads, and leading changes nothing."""

from __future__ import annotations

import pytest

from drifter import DrifterParams, make_estimator, make_pilot, simulate
from drifter.estimators.bank import BankOptions
from drifter.pilot import PRESETS
from drifter.sensors import Sensors

WAVES_MEMBERS = PRESETS["waves"]["estimator_options"]["models"]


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
    assert bank.leader.startswith("waves")
    # By far: the still model foresees the depth of a drifter the waves move much worse
    # (measured 789 nats after 900 s, the margin 100).
    assert bank.weights[bank.leader] > bank.weights["none"] + 5 * bank.options.margin


def _waves_hold(models: tuple[str, ...], seed: int):
    """The waves pilot over ``models`` in the internal-waves scenario: its estimator, its hold
    metrics and the true waves' velocity amplitude [m/s]."""
    import dataclasses
    import math

    from drifter.experiments.scenarios import ScenarioRun, hold_mask, hold_metrics
    from drifter.missions.scenario import load_scenario
    from drifter.runs import execute

    scenario = load_scenario("internal-waves")
    options = {**PRESETS["waves"], "estimator_options": {"models": models}}
    pilot = make_pilot("rate-mpc", DrifterParams(), **options)
    spec = dataclasses.replace(ScenarioRun("internal-waves", seed=seed).run_spec(scenario), agent=pilot)
    res = execute(spec)
    (wave,) = scenario.sea.water.models
    return pilot.estimator, hold_metrics(res, hold_mask(res, scenario), scenario.truth()), \
        wave.amplitude * 2.0 * math.pi / wave.period


@pytest.mark.slow
def test_in_internal_waves_filters_started_at_three_phases_find_the_waves_one_started_at_rest_misses():
    # On this run the "waves" EKF, started with the water at rest (where the drag's push has
    # no gradient in the water's velocity), settles on the wrong explanation of the push:
    # smaller waves a quarter period off. The waves pilot's filters, started from waves at
    # three phases (and one from little buoyancy), find the true ones and hold the goal.
    import numpy as np

    _, missed, _ = _waves_hold(("waves",), seed=1)
    assert missed["p95_m"] > 0.05
    bank, held, true_amplitude = _waves_hold(WAVES_MEMBERS, seed=1)
    w, _ = bank.water_forecast(np.linspace(0.0, 600.0, 121))
    assert np.max(np.abs(w)) == pytest.approx(true_amplitude, rel=0.1)
    assert held["p95_m"] <= 0.05  # the scenario's goal


@pytest.mark.slow
def test_in_internal_waves_the_bank_holds_in_the_moving_band_with_fewer_starts():
    # The bank pilot's band is the default one (15 mm here) while the still filter leads and
    # 3 cm while a waves filter does: measured 34 mm at 62 starts an hour on the scenario's
    # own seed, against 19 mm at 118 in the still band throughout.
    from drifter.experiments.scenarios import ScenarioRun, run_scenario
    from drifter.planner import default_band

    moving = run_scenario(ScenarioRun("internal-waves", "rate-mpc", pilot=dict(PRESETS["bank"])))
    band = default_band(DrifterParams(), 1.0)
    still = run_scenario(ScenarioRun("internal-waves", "rate-mpc",
                                     pilot={**PRESETS["bank"], "hold": {"moving_band": band}}))
    assert moving["p95_m"] <= 0.05  # the scenario's goal
    assert moving["starts_per_h"] <= 80.0
    assert still["starts_per_h"] >= 1.5 * moving["starts_per_h"]


def _far_offset_hold(margin: float) -> tuple[float, float, set[str]]:
    """A 30 min hold at 10 m with real actuators (the plant's on-times 25 % longer than the
    pilot's) and a neutral offset of -80 units the pilot's prior puts at 0: the hold's p95 [m]
    over its last 20 min, its starts an hour, and the filters that led."""
    from drifter.experiments.sensing import REAL_ACTUATOR, StudyRun, _plant_of, simulate_spec
    from drifter.metrics import hold_metrics

    known = DrifterParams().replace(**REAL_ACTUATOR)
    spec = StudyRun("rate-mpc", 10.0, _plant_of(known, -80.0), known, estimator_options={"margin": margin})
    res = simulate_spec(spec)
    bank = make_estimator("ekf-bank", known, margin=margin)
    leaders = set()
    held = float(res.actuator_reading[0])
    for i in range(len(res.t) - 1):
        bank.update(res.t[i], res.depth_reading[i], res.actuator_reading[i], held)
        leaders.add(bank.leader)
        held = float(res.u_c[i])
    hold = hold_metrics(res, res.t >= res.t[-1] - 1200.0, spec.truth)
    return hold["p95_m"], hold["starts_per_h"], leaders


@pytest.mark.slow
def test_a_drifter_far_from_its_prior_is_held_by_the_still_filter():
    # The arrival's learning of a far offset lets a waves filter explain the readings better for
    # a while, by up to about 100 nats: with a margin of 20 it took the lead, and its wandering
    # forecasts cost the hold (measured 45 mm at 228 starts an hour); the default margin keeps
    # the still filter leading (19 mm at 24).
    p95, starts, leaders = _far_offset_hold(BankOptions().margin)
    assert leaders == {"none"} and p95 <= 0.025 and starts <= 40.0
    p95, starts, leaders = _far_offset_hold(20.0)
    assert leaders != {"none"} and starts > 100.0


def test_bank_options_are_checked():
    assert BankOptions(models=["none", "ou"]).models == ("none", "ou")
    assert BankOptions().models == ("none", "ou", "waves-drag", "waves-0", "waves-120", "waves-240")
    with pytest.raises(ValueError, match="models"):
        BankOptions(models=("none", "tides"))
    with pytest.raises(ValueError, match="models"):
        BankOptions(models=("none", "none"))
    with pytest.raises(ValueError, match="leave 'water'"):
        BankOptions(water="ou")
    with pytest.raises(ValueError, match="unknown option"):
        make_estimator("ekf-bank", DrifterParams(), memroy=10.0)


@pytest.mark.parametrize(("max_rejections", "followed"), [(None, True), (5, False)])
def test_a_bank_member_trusts_the_depth_again_after_two_rejections(max_rejections, followed):
    # At rest at 10 m, then the readings step by 0.3 m (30 sigma: rejected at the gate). A
    # bank's members trust the depth again after two rejections in a row (the EKF after
    # five): by the third reading of the new depth the estimate has moved most of the way.
    options = {} if max_rejections is None else {"max_rejections": max_rejections}
    bank = make_estimator("ekf-bank", DrifterParams(), dt=1.0, **options)
    for k in range(60):
        bank.update(float(k), 10.0, 0.0, 0.0)
    for k in range(60, 63):
        bank.update(float(k), 10.3, 0.0, 0.0)
    assert (abs(bank.estimate()[0] - 10.3) < 0.1) == followed
    assert all(member.rejected == 2 if followed else member.rejected == 3 for member in bank.members.values())


def _leaders(scenario: str, seed: int | None, **options) -> tuple[dict[str, float], set[str]]:
    """The default pilot's hold metrics in ``scenario`` and the filters that led after its first 10 min."""
    import dataclasses

    from drifter.experiments.scenarios import ScenarioRun, run_scenario
    from drifter.missions.scenario import load_scenario
    from drifter.runs import execute

    run = ScenarioRun(scenario, "rate-mpc", seed=seed, pilot={"estimator_options": options})
    row = run_scenario(run)
    pilot = make_pilot("rate-mpc", estimator_options=options)
    bank, leaders, update = pilot.estimator, set(), pilot.estimator.update

    def recording(t, *args):
        out = update(t, *args)
        if t >= 600.0:
            leaders.add(bank.leader)
        return out

    bank.update = recording
    execute(dataclasses.replace(run.run_spec(load_scenario(scenario)), agent=pilot))
    return row, leaders


@pytest.mark.slow
def test_in_turbulence_the_random_water_leads_and_the_hold_keeps_its_goal_of_error():
    # 2 cm/s turbulence of 120 s: the "ou" filter explains it by hundreds of nats more than the
    # waves filters, and the planner holds in the random water's band. Measured 0.176 m at 229
    # starts an hour on the scenario's seed (0.16-0.18 m at 210-233 over seeds 1-7), against
    # 0.238 m at 2320 with the bank of still water and the waves alone.
    row, leaders = _leaders("turbulence", None)
    assert leaders == {"ou"}
    assert row["p95_m"] <= 0.20 and row["starts_per_h"] <= 300.0


@pytest.mark.slow
def test_in_internal_waves_the_random_water_gives_way_to_the_waves_by_its_prior():
    # The "ou" filter explains these internal waves about as well as the waves filters, and takes
    # the lead where its prior is 0 (seed 9: 129 mm at 164 starts an hour; seeds 3 and 7 alike);
    # with the default prior a waves filter leads (53 mm at 98).
    row, leaders = _leaders("internal-waves", 9)
    assert "ou" not in leaders and row["p95_m"] <= 0.06
    row, leaders = _leaders("internal-waves", 9, random_prior=0.0)
    assert "ou" in leaders and row["p95_m"] > 0.1
