"""The estimators: consistent on Monte Carlo runs (NEES within its chi-square bounds), the
neutral offset learned, gaps and spikes survived, no NaN passed on, bad input refused."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import chi2

from drifter import DrifterParams, estimator_names, make_estimator, make_pilot, simulate
from drifter.estimators.ekf import HEAVE
from drifter.plant import Plant
from drifter.sensors import FlowSensor, PressureSensor, Readings, Sensors

P = DrifterParams()
STATES = [0, 1, 3]  # depth, velocity, offset (the actuator is known exactly once a target is met)


def _nees(name: str, params: DrifterParams, runs: int, steps: int, moves: bool, **options) -> np.ndarray:
    """Mean NEES over ``runs`` at each step, the truth drawn from the estimator's prior."""
    rng = np.random.default_rng(0)
    out = np.zeros((runs, steps))
    for i in range(runs):
        b = rng.normal(0.0, options["offset_std"])
        plant = Plant(params.replace(neutral_offset=b))
        sensors = Sensors(PressureSensor(noise=0.01), FlowSensor(noise=0.5), seed=i)
        est = make_estimator(name, params, depth_quantum=0.0, **options)
        x, state, u_c = np.array([5.0, 0.0, b]), None, b
        for k in range(steps):
            reading = sensors.read(float(k), x)
            est.update(float(k), reading.depth, reading.actuator, u_c if k else reading.actuator)
            err = np.array([x[0], x[1], b]) - est.x[STATES]
            out[i, k] = err @ np.linalg.solve(est.P[np.ix_(STATES, STATES)], err)
            if moves and k % 25 == 0:
                u_c = b + float(rng.uniform(-3.0, 3.0))
            report = plant.advance(x, u_c, 1.0, state)
            x, state = report.x, report.actuator
    return out.mean(axis=0)


def _inside(mean_nees: np.ndarray, runs: int, skip: int = 10) -> float:
    lo = chi2.ppf(0.025, len(STATES) * runs) / runs
    hi = chi2.ppf(0.975, len(STATES) * runs) / runs
    return float(np.mean((mean_nees[skip:] >= lo) & (mean_nees[skip:] <= hi)))


def test_ekf_is_consistent_with_its_noise_model():
    # The plant is deterministic: the matched model has (almost) no process noise.
    options = dict(offset_std=5.0, accel_noise=3e-6, model_error=0.0, move_error=0.0, offset_drift=0.0,
                   offset_per_metre=0.0)
    nees = _nees("ekf", P, runs=40, steps=150, moves=True, **options)
    assert _inside(nees, 40) >= 0.85


def test_kf_is_consistent_on_a_plant_its_linear_model_describes():
    # Its model: no drag (damping 0) and an actuator at rest: so the plant here.
    linear = P.replace(k=1e-9)
    options = dict(offset_std=5.0, accel_noise=1e-6, model_error=0.0, move_error=0.0, offset_drift=0.0,
                   offset_per_metre=0.0, actuator_drift=1e-4, damping=0.0)
    nees = _nees("kf", linear, runs=40, steps=150, moves=False, **options)
    assert _inside(nees, 40) >= 0.85


def test_default_ekf_is_not_overconfident():
    nees = _nees("ekf", P, runs=20, steps=150, moves=True, offset_std=5.0)
    upper = chi2.ppf(0.975, len(STATES) * 20) / 20
    assert float(np.mean(nees[10:] <= upper)) >= 0.95


def test_an_unknown_offset_is_learned_within_a_minute_of_holding():
    # Neutral at 5 m with an offset of 30 units; the pilot's prior is 0.
    truth = P.replace(neutral_offset=30.0)
    pilot = make_pilot("rate-mpc", P)
    res = simulate(pilot, 5.0, 120.0, params=truth, x0=[5.0, 0.0, 30.0], sensors=Sensors.default(3))
    err = np.abs(res.est_neutral - 30.0)
    assert err[60:-1].max() < 0.5  # units, after 60 s
    assert np.abs(res.depth - 5.0).max() < 0.3


class _Scripted(Sensors):
    """Default sensors with a 10 s dropout of both sensors from t = 300 s and a +2 m spike at 400 s."""

    def read(self, t, x):
        r = super().read(t, x)
        if 300.0 <= t < 310.0:
            return Readings(math.nan, math.nan)
        if t == 400.0:
            return Readings(r.depth + 2.0, r.actuator)
        return r


def test_a_ten_second_dropout_and_a_two_metre_spike_are_survived():
    truth = P.replace(neutral_offset=20.0)
    pilot = make_pilot("rate-mpc", P)
    seen = []
    step = pilot.controller.step
    pilot.controller.step = lambda t, x, r: seen.append(np.array(x)) or step(t, x, r)
    res = simulate(pilot, 5.0, 600.0, params=truth, x0=[0.0, 0.0, 20.0], sensors=_Scripted())
    assert np.isnan(res.depth_reading[300:310]).all() and res.depth_reading[400] > 6.5
    assert np.all(np.isfinite(np.array(seen)))  # no NaN reached the controller
    assert np.abs(res.depth[250:600] - 5.0).max() < 0.05
    assert np.abs(res.est_depth[400] - res.depth[400]) < 0.02  # the spike was rejected
    assert pilot.estimator.rejected >= 1


def _late_readings(latency: int, n: int = 120):
    """A dive's readings (depth, actuator, held target) on the default sensors, and its depth
    readings as a sensor ``latency`` samples late gives them (the first one until then)."""
    truth = P.replace(neutral_offset=20.0)
    res = simulate(make_pilot("rate-mpc", P), 5.0, float(n), params=truth, x0=[0.0, 0.0, 20.0],
                   sensors=Sensors.default(0))
    depth, actuator = res.depth_reading[:n], res.actuator_reading[:n]
    late = np.concatenate([np.full(latency, depth[0]), depth[:n - latency]])
    held = np.concatenate([[actuator[0]], res.u_c[:n - 1]])
    return res.t[:n], depth, late, actuator, held


@pytest.mark.parametrize("latency", [1, 3])
def test_a_late_depth_reading_is_fused_at_its_own_sample(latency):
    # With depth_latency = L the estimate at sample k is that of the filter on the timely
    # readings up to sample k - L, the later depth readings missing: to the bit.
    t, depth, late, actuator, held = _late_readings(latency)
    filt = make_estimator("ekf", P, depth_latency=latency)
    reference = make_estimator("ekf", P)
    for k in range(len(t)):
        got = filt.update(t[k], late[k], actuator[k], held[k])
        reference.reset()
        for j in range(k + 1):
            timely = depth[j] if j <= k - latency and j > 0 else (depth[0] if j == 0 else math.nan)
            want = reference.update(t[j], timely, actuator[j], held[j])
        np.testing.assert_array_equal(got, want)
    assert filt.rejected == reference.rejected


def _real_hold(sensors: Sensors, neutral_start: bool = False, **options) -> tuple[float, float]:
    """p95 [m] and starts per hour of the default pilot with ``options`` for its EKF, over the
    hold (from 600 s) of a dive to 10 m: real actuators, their on-times 25 % longer than
    documented, an offset of 30 units unknown to the pilot; from rest at the surface, the
    actuator at 0 or (``neutral_start``) at the neutral point."""
    from drifter.metrics import starts_per_hour

    known = P.replace(pump_min_on=0.2, valve_min_on=0.05)
    truth = known.replace(neutral_offset=30.0, pump_min_on=0.25, valve_min_on=0.0625)
    x0 = [0.0, 0.0, truth.neutral_point(0.0) if neutral_start else 0.0]
    res = simulate(make_pilot("rate-mpc", known, estimator_options=options), 10.0, 1800.0, params=truth,
                   x0=x0, sensors=sensors)
    held = res.t >= 600.0
    return np.percentile(np.abs(res.depth[held] - 10.0), 95), starts_per_hour(res, since=600.0)


def test_a_pilot_told_its_sensors_latency_holds_as_on_timely_readings():
    # A pressure reading two samples late: the pilot that takes it for the present swings about
    # the setpoint (measured 0.81 m p95 at 1260 starts an hour); told the latency, it holds
    # about as on timely readings (25 mm at 24, against 21 mm at 18 on them).
    sensors = Sensors.default(0)
    late = Sensors(pressure=dataclasses.replace(sensors.pressure, latency=2), flow=sensors.flow, seed=0)
    p95, starts = _real_hold(late, depth_latency=2)
    assert p95 <= 0.03 and starts <= 60.0
    p95, starts = _real_hold(late)
    assert p95 > 0.1 and starts > 300.0


def test_a_flow_sensor_off_its_scale_is_weighed_less():
    # A flow sensor reading 10 % low: at a setting of 30 units its reading is 3 units off the
    # filter's exact model of the moves. Weighed at its noise (0.5 unit) the filter fights it:
    # measured 63 mm p95 at 363 starts an hour; weighed at 2 units, 24 mm at 30.
    sensors = Sensors.default(0)
    low = Sensors(pressure=sensors.pressure, flow=dataclasses.replace(sensors.flow, scale=0.9), seed=0)
    p95, starts = _real_hold(low, neutral_start=True, actuator_noise=2.0)
    assert p95 <= 0.03 and starts <= 60.0
    p95, starts = _real_hold(low, neutral_start=True)
    assert p95 > 0.04 and starts > 150.0


@pytest.mark.parametrize("latency", [-1, 1.5, True])
def test_depth_latency_is_a_whole_number_of_samples(latency):
    with pytest.raises(ValueError, match="depth_latency"):
        make_estimator("ekf", P, depth_latency=latency)


@pytest.mark.parametrize("name", estimator_names())
def test_every_estimator_speaks_the_interface(name):
    est = make_estimator(name, P)
    x = est.update(0.0, 2.0, 10.0, 10.0)
    assert x.shape == (3,) and np.all(np.isfinite(x))
    x = est.update(1.0, math.nan, math.nan, 10.0)  # predict only
    assert np.all(np.isfinite(x))
    assert np.isfinite(est.offset)
    with pytest.raises(ValueError, match="increase"):
        est.update(1.0, 2.0, 10.0, 10.0)
    with pytest.raises(ValueError, match="finite"):
        est.update(2.0, 2.0, 10.0, math.nan)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['foo'\]"):
        make_estimator(name, P, foo=1)


@pytest.mark.parametrize("name", ["ekf", "kf"])
def test_a_move_widens_the_net_actuator_not_the_neutral_point(name):
    # A move's error (the device's rate, its minimum run) is the actuator's alone: it widens
    # the net actuator's uncertainty, not the neutral point's.
    est = make_estimator(name, P)
    for k in range(60):
        est.update(float(k), 5.0, 0.0, 0.0)
    net, neutral = est.net_std(), est.neutral_std()
    assert 0.0 < neutral <= net
    est.update(60.0, 5.0, math.nan, -20.0)  # a pump move (8 units in the second), its reading missing
    assert est.net_std() > net + 0.5
    assert est.neutral_std() == pytest.approx(neutral, rel=0.05)
    P_ = est.covariance
    assert est.neutral_std() == pytest.approx(math.sqrt(P_[3, 3]))


@pytest.mark.parametrize(("move", "pump_min_on", "known"),
                         [(-3.0, 0.0, True), (-7.9, 0.0, False), (-25.0, 0.0, False), (-3.0, 0.5, False)])
def test_a_move_that_reaches_its_target_within_the_sample_leaves_the_actuator_known(move, pump_min_on, known):
    # A device stops on its target: a pump move of 3 units (0.36 s of the 1 s sample at 8.23
    # unit/s) ends exactly there. One of 7.9 (0.96 s) may not, its rate 10 % slow
    # (move_error), nor one of 25 units, which runs on, nor a 3-unit one under a 0.5 s
    # minimum run (4.1 units), which overshoots: their error is the actuator's.
    est = make_estimator("ekf", P.replace(pump_min_on=pump_min_on), finished_moves=True)
    for k in range(60):
        est.update(float(k), 5.0, 0.0, 0.0)
    net = est.net_std()
    est.update(60.0, 5.0, math.nan, move)
    if known:
        assert est.net_std() < net + 0.005
    else:
        assert est.net_std() > net + 0.2


def test_unknown_estimator_names_the_known_ones():
    with pytest.raises(ValueError, match="ekf, ekf-bank, kf, raw"):
        make_estimator("ukf")


def test_a_diverged_filter_restarts_from_its_prior_and_says_so():
    from drifter.estimators.base import EstimatorWarning

    est = make_estimator("ekf", P)
    est.update(0.0, 5.0, 0.0, 0.0)
    est.P[1, 1] = np.inf  # what an overflow leaves behind
    with pytest.warns(EstimatorWarning, match="restarted"):
        x_hat = est.update(1.0, 5.01, 0.0, 0.0)
    assert est.restarts == 1 and np.all(np.isfinite(x_hat)) and np.all(np.isfinite(est.P))
    assert x_hat[0] == pytest.approx(5.01)


@pytest.mark.parametrize("options", [{}, {"water": "waves", "heave": True}, {"water": "ou"},
                                     {"water": "push"},
                                     {"water": "waves", "estimate_air": True, "estimate_mechanics": True}])
def test_the_ekf_transition_is_the_float_steps_differences(options):
    # The step is written once: on floats, and as the CasADi function of its pieces (those the
    # C port is generated from) that every filter evaluates.
    from drifter.estimators.ekf import _STEPS

    params = P.replace(pump_min_on=0.2, valve_min_on=0.05, air_volume=5.0)
    est = make_estimator("ekf", params, **options)
    est.update(0.0, 10.0, 30.0, 30.0)
    moved = {0, 1, 2, 7, 8, 10, 11, 12}  # depth, velocity, actuator, the water's states
    rng = np.random.default_rng(0)
    for _ in range(50):
        x = est.x.copy()
        x[:4] = rng.uniform(0.5, 20.0), rng.normal(0.0, 0.1), rng.uniform(0.0, 60.0), rng.uniform(0.0, 60.0)
        full = est._full(x)
        u_c, new = float(rng.choice([x[2], x[2] + rng.normal(0.0, 3.0)])), bool(rng.integers(2))
        mean, F = est._transition(full, u_c, 1.0, new)
        nxt = est._step(full, u_c, 1.0, new)
        differences = np.eye(est.n)
        for j, state in enumerate(est._states):
            bumped = list(full)
            bumped[state] += _STEPS[state]
            after = est._step(bumped, u_c, 1.0, new)
            for i, row in enumerate(est._states):
                if row in moved:
                    differences[i, j] = (after[row] - nxt[row]) / _STEPS[state]
        assert mean == pytest.approx([nxt[state] for state in est._states], rel=1e-14, abs=1e-14)
        assert F == pytest.approx(differences, rel=1e-8, abs=1e-8)


def test_a_copied_filter_goes_on_as_the_original():
    import copy
    import pickle

    pilot = make_pilot("rate-mpc", P, estimator="ekf-bank")
    for t in range(20):
        pilot.step(float(t), 0.01 * t, 30.0, 5.0)
    copies = [copy.deepcopy(pilot), pickle.loads(pickle.dumps(pilot))]
    for t in range(20, 25):
        target = pilot.step(float(t), 0.01 * t, 30.0, 5.0)
        assert [c.step(float(t), 0.01 * t, 30.0, 5.0) for c in copies] == [target, target]


def test_the_ekf_jacobian_does_not_difference_across_the_surface():
    # A rising drifter whose predicted step ends a hair above the surface: a bumped state
    # lands on the floor. Differencing across it once put thousands of m/s of velocity
    # uncertainty into the covariance.
    est = make_estimator("ekf", P, water="ou")
    est.update(0.0, 1.0, 0.0, 0.0)

    def lands(d0: float) -> float:
        return est._step(est._full(np.array([d0, -0.27, 0.0, 0.0, 0.0])), 0.0, 1.0, False)[0]

    lo, hi = 0.1, 0.5  # lands on the floor from lo, above it from hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lands(mid) == 0.0 else (lo, mid)
    est.x, est._held = np.array([hi + 1e-9, -0.27, 0.0, 0.0, 0.0]), 0.0
    est._predict(1.0, 0.0)
    assert np.sqrt(est.P[1, 1]) < 0.5  # m/s


def test_the_waves_filter_can_start_from_waves_at_a_phase():
    est = make_estimator("ekf", P, water="waves", heave=True, water_start=0.03, water_phase=math.pi / 2)
    est.update(0.0, 10.0, 0.0, 0.0)
    w, _ = est.water_forecast(np.array([0.0, 150.0]))  # a quarter of the prior's 600 s period on
    assert w == pytest.approx([0.0, 0.03], abs=1e-12)  # m/s: q = 0.03 at the start
    # A horizon's forecast is the model's step formula at each time ahead (to NumPy's and the C
    # library's rounding of cos and sin).
    est.x[est._states.index(HEAVE)] = -0.3
    taus = np.linspace(0.0, 600.0, 61)
    full = est._full(est.x)
    push = [est._push(full, float(tau)) for tau in taus]
    rate = [est._water(full, float(tau))[1] for tau in taus]
    assert est.push_forecast(taus) == pytest.approx(push, rel=1e-12, abs=1e-15)
    assert est.water_forecast(taus)[1] == pytest.approx(rate, rel=1e-12, abs=1e-18)
    with pytest.raises(ValueError, match="water_start"):
        make_estimator("ekf", P, water="ou", water_start=0.03)


def test_the_heaves_push_keeps_a_stable_stratifications_sign():
    # Isopycnals heaved down bring lighter water from above: the drifter grows heavier, so
    # the push per metre of heave is <= 0 whatever the readings ask.
    est = make_estimator("ekf", P, water="waves", heave=True, water_start=0.03)
    est.update(0.0, 10.0, 0.0, 0.0)
    index = est._states.index(HEAVE)
    est.x[index] = 0.5
    est._predict(1.0, 0.0)
    assert est.x[index] == 0.0
    est.x[index] = -0.5
    est._predict(1.0, 0.0)
    assert est.x[index] == -0.5


@pytest.mark.slow
def test_the_push_model_lets_a_controller_hold_in_internal_waves():
    # Internal waves push a drifter held at 10 m by a few units at the waves' period; the
    # EKF's "push" oscillator carries that push, so rate-mpc meets it (no hold planner).
    from drifter.missions.scenario import load_scenario

    scenario = load_scenario("internal-waves")
    truth = scenario.truth()
    p95 = {}
    for water in ("none", "push"):
        pilot = make_pilot("rate-mpc", DrifterParams(), hold=False, estimator_options={"water": water})
        res = simulate(pilot, 10.0, 1500.0, params=truth, x0=[0.0, 0.0, truth.neutral_point(0.0)],
                       sensors=scenario.sensors, sea=scenario.sea)
        p95[water] = np.percentile(np.abs(res.depth[900:] - 10.0), 95)
    assert p95["push"] <= 0.03
    assert p95["push"] < 0.5 * p95["none"]


@pytest.mark.slow
def test_the_waves_heave_of_the_isopycnals_keeps_the_water_velocity_in_phase():
    # In stratified internal waves the drifter's buoyancy changes with the heave (the
    # isopycnals move past it): the "waves" EKF that carries that push per metre of heave
    # tracks the water's true velocity; without it the filter takes the push for velocity
    # and lags. Truth: the sea's velocity at the drifter. The heave's filters are the waves
    # pilot's bank: one filter may settle on the push's other explanation, smaller waves and
    # buoyancy, depending on its start and its dive (drifter.estimators.bank); the bank lets
    # the one that fits lead.
    from drifter.missions.scenario import load_scenario
    from drifter.pilot import PRESETS

    scenario = load_scenario("internal-waves")
    truth = scenario.truth()
    error = {}
    for heave in (False, True):
        estimator, options = (("ekf-bank", PRESETS["waves"]["estimator_options"]) if heave
                              else ("ekf", {"water": "waves", "heave": False}))
        pilot = make_pilot("rate-mpc", DrifterParams(), hold=False, deadband=2.0, estimator=estimator,
                           estimator_options=options)
        seen: list[float] = []
        step = pilot.step

        def record(t, depth, actuator, r, step=step, seen=seen, pilot=pilot):  # noqa: ANN001, ANN202
            out = step(t, depth, actuator, r)
            seen.append(float(pilot.estimator.water_forecast(np.zeros(1))[0][0]))
            return out

        pilot.step = record
        res = simulate(pilot, 10.0, 1500.0, params=truth, x0=[0.0, 0.0, truth.neutral_point(0.0)],
                       sensors=scenario.sensors, sea=scenario.sea)
        w = np.array([scenario.sea.velocity(t, d) for t, d in zip(res.t[:-1], res.depth[:-1], strict=True)])
        error[heave] = np.sqrt(np.mean((np.array(seen) - w)[900:] ** 2))
    assert error[True] <= 0.005  # m/s, of waves of 31 mm/s
    assert error[True] < 0.5 * error[False]


def test_the_ou_filter_follows_turbulence_as_the_water_carries_the_drifter():
    # The drag acts on the velocity relative to the water, which the water's acceleration does not
    # change: the drifter takes the water's random increments with it, and the filter's noise on
    # its velocity is the water's (EKF._carried). Measured in the turbulence scenario (2 cm/s,
    # 120 s) through the moving-water pilot: the water's velocity to 6.3 mm/s RMS; with the
    # noise on the water alone, to 19 mm/s (correlation 0.62 with the truth).
    from drifter.experiments.scenarios import ScenarioRun
    from drifter.missions.scenario import load_scenario
    from drifter.pilot import PRESETS
    from drifter.runs import execute

    pilot = make_pilot("rate-mpc", **PRESETS["moving-water"])
    estimated, update = [], pilot.estimator.update

    def recording(*args):
        out = update(*args)
        estimated.append(float(pilot.estimator.water_forecast(np.zeros(1))[0][0]))
        return out

    pilot.estimator.update = recording
    run = ScenarioRun("turbulence")
    spec = dataclasses.replace(run.run_spec(load_scenario("turbulence")), agent=pilot, duration=1800.0)
    series = execute(spec).series
    t, truth = np.asarray(series["t"]), np.asarray(series["water_velocity"])
    hold = t[: len(estimated)] >= 600.0
    error = np.asarray(estimated)[hold] - truth[: len(estimated)][hold]
    assert np.sqrt(np.mean(error**2)) <= 0.01
    assert np.corrcoef(np.asarray(estimated)[hold], truth[: len(estimated)][hold])[0, 1] >= 0.9
