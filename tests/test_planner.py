"""The hold planner: safe moves, holds that repeat their command, few starts, a starts budget."""

from __future__ import annotations

import numpy as np
import pytest

from drifter import DrifterParams, simulate
from drifter.energy import starts_per_hour
from drifter.pilot import make_pilot
from drifter.planner import (
    CYCLE,
    MOVING_BAND,
    REPLAN_RANGE,
    REPLAN_SHARE,
    Forecast,
    HoldPlanner,
    PlannerOptions,
    default_band,
    default_replan,
    random_spread,
    safe_move,
)
from drifter.sensors import Sensors

# The pilot's documented minimum on-times; the plant's are 25 % longer.
DOCUMENTED = {"pump_min_on": 0.2, "valve_min_on": 0.05}
TRUE = {k: 1.25 * v for k, v in DOCUMENTED.items()}


def _hold(duration: float = 1800.0, **pilot_options):
    known = DrifterParams(**DOCUMENTED)
    truth = DrifterParams(neutral_offset=30.0, **TRUE)
    pilot = make_pilot("rate-mpc", known, **pilot_options)
    res = simulate(pilot, 10.0, duration, params=truth, x0=[0.0, 0.0, 30.0], sensors=Sensors.default(0))
    return res, pilot


@pytest.fixture(scope="module")
def real_hold():
    return _hold()


def _still(taus):
    return np.zeros(len(taus)), np.zeros(len(taus))


def test_safe_move_is_the_documented_pulse_times_the_factor():
    p = DrifterParams(**DOCUMENTED)
    assert safe_move(p, -1.0, 10.0, 1.5, 0.0) == pytest.approx(1.5 * p.k_p * 0.2)
    assert safe_move(p, 1.0, 10.0, 1.5, 0.0) == pytest.approx(1.5 * p.valve_rate(10.0) * 0.05)
    assert safe_move(p, 1.0, 50.0, 1.5, 0.0) > safe_move(p, 1.0, 10.0, 1.5, 0.0)  # the valve speeds up
    assert safe_move(DrifterParams(), -1.0, 10.0, 1.5, 0.05) == 0.05  # an ideal device: the floor


def test_every_move_of_a_hold_ends_on_its_target_with_longer_on_times(real_hold):
    res, _ = real_hold
    hold = res.t[:-1] >= 600.0
    still = (res.pump_time[:-1] == 0.0) & (res.valve_time[:-1] == 0.0) & hold
    # Where no device ran over an interval the actuator sits on the last target: no overshoot.
    previous = res.u_c[:-1][np.nonzero(still)[0] - 1]
    assert np.max(np.abs(res.actuator[:-1][still] - previous)) < 1e-9


def test_a_still_water_hold_with_real_actuators_costs_few_starts(real_hold):
    res, _ = real_hold
    window = res.t >= 600.0
    p95 = np.percentile(np.abs(res.depth[window] - 10.0), 95)
    # The goal with real actuators in still water: p95 <= 25 mm at <= 40 starts an hour.
    assert p95 <= 0.025
    assert starts_per_hour(res, 600.0) <= 40.0


def test_a_hold_repeats_its_command_between_moves(real_hold):
    res, _ = real_hold
    k = np.nonzero(res.t[:-1] >= 600.0)[0]
    moves = np.count_nonzero(np.diff(res.u_c[k]) != 0.0)
    # Each move is one start; between moves the command is the same to the bit.
    assert moves == pytest.approx(np.nansum(res.starts[k[1:]]), abs=2)
    assert moves < 0.02 * k.size


@pytest.mark.slow
def test_a_starts_budget_is_kept_by_widening_the_band():
    # The budget counts the starts from 300 s into the hold (PlannerOptions.settle) and the
    # band adapts a little at each sample: measured over the second half of a 90 min hold.
    res, pilot = _hold(5400.0, starts_per_hour=12.0)
    assert starts_per_hour(res, 2700.0) <= 12.0 * 1.5
    assert pilot.planner.band > default_band(pilot.params, pilot.dt)



def _budget_planner(budget: float, starts: list[float]) -> HoldPlanner:
    planner = HoldPlanner(DrifterParams(), 1.0, band=0.03, starts_per_hour=budget, settle=0.0)
    planner._since = 0.0
    for t in starts:
        planner._record(t)
    return planner


def test_a_hold_at_the_budgets_pace_keeps_its_band_and_a_quiet_one_narrows_it():
    budget, interval = 40.0, 90.0  # [1/h], [s]: starts at the budget's pace
    planner = _budget_planner(budget, [interval * k for k in range(8)])
    # Half an interval after the last start the measured rate, 3600 (n - 1/2) / (t - first),
    # is the budget: the band stays.
    planner._adapt(7.5 * interval, 0.03)
    assert planner.band == pytest.approx(0.03, rel=1e-12)
    # No start for another 10 intervals: the rate falls as time passes, and the band narrows
    # at each sample; over one interval by adapt_gain / n of the log of rate over budget.
    band, t = planner.band, 17.5 * interval
    rate = 3600.0 * 7.5 / t
    planner._adapt(t, 0.03)
    gain = planner.options.adapt_gain
    assert np.log(planner.band / band) == pytest.approx(gain * np.log(rate / budget) / 8 / interval, rel=1e-9)
    for step in range(1, 600):
        planner._adapt(t + step, 0.03)
    assert planner.band < band * 0.98


def test_a_burst_widens_the_band_until_its_rate_falls_under_the_budget_and_the_window_forgets_it():
    planner = _budget_planner(40.0, [10.0 * k for k in range(10)])  # 360 an hour against 40
    bands = []
    for t in range(95, 3000):
        planner._adapt(float(t), 0.03)
        bands.append(planner.band)
    # The rate 3600 * 9.5 / t falls to the budget at t = 855 s: the band's widest.
    assert 95 + int(np.argmax(bands)) == pytest.approx(855, abs=1)
    assert max(bands) > 1.5 * 0.03
    # Past the window (1800 s) no start is left to measure: the band stays.
    assert len(planner._starts) == 0
    assert bands[-1] == bands[1900 - 95]


def test_a_budget_scales_the_band_of_every_water_alike():
    # A budget adapts a factor on the water's own band: widened in still water, internal
    # waves' 3 cm band is as many times wider, within band_max.
    planner = _budget_planner(40.0, [10.0 * k for k in range(10)])  # 360 an hour against 40
    for t in range(95, 400):
        planner._adapt(float(t), 0.015)
    planner._set_band(0.015)
    factor = planner.band / 0.015
    assert factor > 1.5
    planner._set_band(MOVING_BAND)
    assert planner.band == pytest.approx(min(factor * MOVING_BAND, planner.options.band_max), rel=1e-12)


def test_the_forecast_of_a_held_actuator_is_the_fall_against_quadratic_drag():
    p = DrifterParams()
    planner = HoldPlanner(p, 1.0)
    net = 2.0  # [unit] heavy, from rest
    state = Forecast(10.0, 0.0, 30.0 + net, 30.0, 0.0, 0.0, _still, lambda taus: np.zeros(len(taus)))
    command = np.array([30.0 + net])
    errors = np.array([e[0] for e in planner._errors(state, command, command, 10.0, 200, np.zeros(1))])
    # m v' = k_uF net - k v^2 from rest: d(t) = (m / k) ln cosh(t sqrt(k_uF net k) / m).
    t = np.arange(1, 201.0)
    exact = p.m / p.k * np.log(np.cosh(t * np.sqrt(p.k_uF * net * p.k) / p.m))
    # The forecast steps drag explicitly at the sample time: first order, within 1 % here.
    assert errors == pytest.approx(exact, rel=1e-2)


def test_planner_options_are_checked():
    with pytest.raises(ValueError, match="unknown option"):
        PlannerOptions.from_mapping("hold", {"bandwidth": 0.1})
    with pytest.raises(ValueError, match="band_min <= band <= band_max"):
        PlannerOptions(band=0.5)
    with pytest.raises(ValueError, match="starts_per_hour"):
        PlannerOptions(starts_per_hour=0.0)


def _at_rest(planner: HoldPlanner, net: float, error: float = 0.0) -> Forecast:
    """A drifter at rest ``error`` m from 10 m, ``net`` units heavy, in still water, known exactly."""
    return Forecast(10.0 + error, 0.0, 30.0 + net, 30.0, 0.0, 0.0, _still, lambda taus: np.zeros(len(taus)))


def test_a_hold_that_the_forecast_keeps_inside_moves_nothing():
    planner = HoldPlanner(DrifterParams(), 1.0, band=0.02)
    planner.engage(0.0, 0.0, 0.0, 0.0, 10.0)
    planner._fresh = False
    # Neutral at the setpoint: the actuator left as it is holds the band for the whole horizon.
    assert planner.step(1.0, 10.0, _at_rest(planner, 0.0), 30.0) is None


def test_a_drifter_leaving_the_band_is_moved_and_the_move_holds_longer_than_staying():
    planner = HoldPlanner(DrifterParams(), 1.0, band=0.02)
    planner.engage(0.0, 0.0, 0.0, 0.0, 10.0)
    planner._fresh = False
    state = _at_rest(planner, 2.0, error=0.015)  # heavy, near the lower edge
    steps = int(planner.options.horizon)
    stay = planner._forecast(state, np.array([32.0]), np.array([32.0]), 10.0, steps, np.zeros(1))[0]
    assert stay < planner.replan
    target = planner.step(1.0, 10.0, state, 32.0)
    assert target is not None and target < 32.0  # lighter: toward the band
    held = planner._forecast(state, np.array([target]), np.array([target]), 10.0, steps, np.zeros(1))[0]
    assert held > stay + planner.options.gain


def test_a_forecast_holds_until_its_first_loss():
    planner = HoldPlanner(DrifterParams(), 1.0, band=0.02, excursion=1.0)
    # 2 units heavy from rest at the setpoint: it sinks out of the band and never returns, so
    # its hold is the time to the band's edge, d(t) = 0.02 m (quadratic drag, from rest).
    p = planner.params
    held = np.array([32.0])
    hold = planner._forecast(_at_rest(planner, 2.0), held, held, 10.0, 600, np.zeros(1))[0]
    t = np.arange(1, 601.0)
    depth = p.m / p.k * np.log(np.cosh(t * np.sqrt(p.k_uF * 2.0 * p.k) / p.m))
    assert hold == pytest.approx(np.count_nonzero(depth <= 0.02), abs=1.0)


def test_new_planner_options_are_checked():
    with pytest.raises(ValueError, match="excursion"):
        PlannerOptions(excursion=0.5)
    with pytest.raises(ValueError, match="replan"):
        PlannerOptions(replan=0.0)


def test_the_look_ahead_follows_the_device():
    real = HoldPlanner(DrifterParams(**DOCUMENTED), 1.0)
    # The default band is CYCLE kicks of the smallest pulse: its look-ahead is CYCLE / REPLAN_SHARE.
    assert real.replan == pytest.approx(CYCLE / REPLAN_SHARE)
    # An ideal device's kicks are tiny (or none): it plans as far ahead as the range allows.
    assert HoldPlanner(DrifterParams(), 1.0).replan == REPLAN_RANGE[1]
    assert HoldPlanner(DrifterParams(), 1.0, smallest_move=0.0).replan == REPLAN_RANGE[1]
    # A narrow band for a strong kick: the range's floor; a given look-ahead is kept.
    assert default_replan(DrifterParams(**DOCUMENTED), 1.0, 0.004) == REPLAN_RANGE[0]
    assert HoldPlanner(DrifterParams(**DOCUMENTED), 1.0, replan=7.0).replan == 7.0


def _kicked(planner: HoldPlanner, net_std: float, return_std: float) -> Forecast:
    """Just after a pump kick near the band's lower edge, the kick's end still uncertain in the estimate."""
    return Forecast(10.0 + 1.5 * planner.band, -0.0010, 30.0 - 2.47, 30.0, 0.0, net_std, _still,
                    lambda taus: np.zeros(len(taus)), return_std)


@pytest.mark.parametrize("pending", [0.0, 1.0])
def test_a_pulse_return_is_forecast_at_the_neutral_points_own_uncertainty(pending):
    def target(net_std: float, return_std: float) -> float | None:
        planner = HoldPlanner(DrifterParams(**DOCUMENTED), 1.0)
        planner.engage(0.0, 0.0, 0.0, 0.0, 10.0)
        planner._fresh, planner._pending = False, pending
        return planner.step(1.0, 10.0, _kicked(planner, net_std, return_std), 30.0 - 2.47)

    # A return ends on its target: its worst case is the neutral point's; other plans keep the net's.
    if pending:
        assert target(0.22, 0.001) == target(0.001, 0.001) != target(0.22, 0.22)
    else:
        assert target(0.22, 0.001) == target(0.22, 0.22)


def test_a_hold_swinging_faster_than_the_release_speed_ends():
    planner = HoldPlanner(DrifterParams(**DOCUMENTED), 1.0)
    assert planner.engage(0.0, 0.0, 0.0, 0.0, 10.0)
    speed = planner.release_speed
    # Inside the band, but moving: a slow drifter is held, a fast one is handed to the controller.
    assert planner.engage(1.0, 0.5 * planner.band, 0.9 * speed, 0.0, 10.0)
    assert not planner.engage(2.0, 0.5 * planner.band, -1.1 * speed, 0.0, 10.0)


def test_the_capture_and_release_speeds_follow_a_device_whose_smallest_kick_is_fast():
    # The paper's devices: kicks of about 1 mm/s (real) or less (ideal), the speeds 5 mm/s and
    # 1 cm/s. A pump whose minimum on-time is 1 s moves at least 1.5 x 8.23 units, a kick of
    # 5.2 mm/s held a sample: its own hold swings faster than 1 cm/s, and its speeds follow it.
    for params in (DrifterParams(), DrifterParams(**DOCUMENTED)):
        planner = HoldPlanner(params, 1.0)
        assert (planner.capture_speed, planner.release_speed) == (0.005, 0.01)
    slow = DrifterParams(pump_min_on=1.0, valve_min_on=0.25)
    planner = HoldPlanner(slow, 1.0)
    kick = slow.k_uF / slow.m * 1.5 * slow.k_p * slow.pump_min_on
    assert planner.release_speed == pytest.approx(4.0 * kick)
    assert planner.capture_speed == pytest.approx(2.0 * kick)
    assert HoldPlanner(slow, 1.0, release_speed=0.01).release_speed == 0.01  # an option given is kept
    with pytest.raises(ValueError, match="release_speed"):
        HoldPlanner(slow, 1.0, release_speed=-1.0)


def test_a_slow_pumps_hold_stays_with_the_planner_and_its_dive_settles():
    # Minimum on-times five times the goal runs' (the pump runs 1 s at least; the plant's 25 %
    # longer): the hold's kicks are 5 mm/s. With a fixed release speed of 1 cm/s its own
    # cycle handed it back to the controller at a swing: 196 mm p95 at 384 starts an hour, the
    # dive at 3 m settling after 1159 s. With the speeds the kick's: 79 mm at 162.
    known = DrifterParams(pump_min_on=1.0, valve_min_on=0.25)
    truth = known.replace(neutral_offset=30.0, pump_min_on=1.25, valve_min_on=0.3125)
    res = simulate(make_pilot("rate-mpc", known), 3.0, 1800.0, params=truth,
                   x0=[0.0, 0.0, truth.neutral_point(0.0)], sensors=Sensors.default(0))
    hold = res.t >= 600.0
    assert np.percentile(np.abs(res.depth[hold] - 3.0), 95) <= 0.1
    assert starts_per_hour(res, since=600.0) <= 200.0
    assert np.all(np.abs(res.depth[(res.t >= 120.0) & (res.t < 600.0)] - 3.0) <= 0.15)  # settled


def test_in_moving_water_a_move_balances_the_waters_drag_finer_than_the_grid():
    # Water sinking steadily at w drags a drifter held at rest down by k w^2: the setting
    # that holds it is k w^2 / k_uF units light of the neutral point (0.357 units at 1 cm/s),
    # between two of the grid's settings (0.30 and 0.45 from it); the finer search finds it.
    p = DrifterParams()
    w = 0.01  # m/s, positive down

    def sinking(taus):
        return np.full(len(taus), w), np.zeros(len(taus))

    planner = HoldPlanner(p, 1.0, band=0.02)
    planner.engage(0.0, 0.0, 0.0, 0.01, 10.0)
    state = Forecast(10.0, 0.0, 30.0, 30.0, 0.0, 0.01, sinking, lambda taus: np.zeros(len(taus)))
    target = planner.step(1.0, 10.0, state, 30.0)
    balance = 30.0 - p.k * w**2 / p.k_uF
    assert target == pytest.approx(balance, abs=0.02)


def _still(taus):
    return np.zeros(len(taus)), np.zeros(len(taus))


@pytest.mark.parametrize(("options", "still", "moving"), [
    ({}, None, MOVING_BAND),                           # the default: still water's band, then 3 cm
    ({"band": 0.015}, 0.015, 0.015),                   # a band given is the band in all water
    ({"band": 0.015, "moving_band": 0.04}, 0.015, 0.04),
    ({"moving_band": 0.02}, None, 0.02),
    ({"starts_per_hour": 60.0}, None, MOVING_BAND),    # a budget scales each water's band
])
def test_the_band_widens_while_the_forecast_carries_moving_water(options, still, moving):
    p = DrifterParams()
    planner = HoldPlanner(p, 1.0, **options)
    still = planner.band if still is None else still
    moving = still if moving is None else moving
    planner.engage(0.0, 0.0, 0.0, 0.01, 10.0)
    push = Forecast(10.0, 0.0, 30.0, 30.0, 0.0, 0.01, _still, lambda taus: np.full(len(taus), 0.5))
    calm = Forecast(10.0, 0.0, 30.0, 30.0, 0.0, 0.01, _still, lambda taus: np.zeros(len(taus)))
    for t, state, band in ((1.0, calm, still), (2.0, push, moving), (3.0, calm, still)):
        planner.step(t, 10.0, state, 30.0)
        assert planner.band == pytest.approx(band)
    with pytest.raises(ValueError, match="moving_band"):
        HoldPlanner(p, 1.0, moving_band=1.0)  # beyond band_max


@pytest.mark.parametrize(("known", "floor_binds"), [({}, True), (DOCUMENTED, False)])
def test_a_pulses_kick_carries_the_drifter_across_the_band_within_the_horizon(known, floor_binds):
    # A kick's velocity change held a sample, k_uF / m kick dt, must cross the band (2 band)
    # within the horizon; an ideal device's smallest kicks would not, a real one's all do.
    params = DrifterParams(**known)
    planner = HoldPlanner(params, 1.0)
    first, _, starts = planner._candidates(_at_rest(planner, 0.0))
    kicks = np.abs(first[starts > 1] - 30.0)
    horizon = planner.options.horizon
    crossing = params.k_uF / params.m * kicks * horizon >= 2.0 * planner.band * (1 - 1e-12)
    assert kicks.size and np.all(crossing)
    assert (kicks.min() > safe_move(params, -1.0, 10.0, 1.5, 0.05) * (1 + 1e-9)) == floor_binds


@pytest.mark.parametrize(("known", "ceiling"), [
    ({}, "across"),  # an ideal device: its kicks go on past _KICK_SPAN smallest moves
    ({"m": 200.0}, "cap"),  # a drifter hardly moved by a unit: to 20 units
    (DOCUMENTED, "span"),  # a real device: _KICK_SPAN smallest moves, and at most 20 units
])
def test_a_pulses_largest_kick_crosses_the_band_no_faster_than_the_shortest_hold(known, ceiling):
    # The kicks' grid (ratio 40^(1/9)) goes past _KICK_SPAN smallest moves while a kick's
    # velocity change, k_uF / m kick dt, carries the drifter across the band (2 band) in
    # min_hold s or more, and never past 20 units.
    params = DrifterParams(**known)
    planner = HoldPlanner(params, 1.0)
    first, _, starts = planner._candidates(_at_rest(planner, 0.0))
    largest = float(np.max(np.abs(first[starts > 1] - 30.0)))
    smallest = max(planner._smallest(0.0))
    across = 2.0 * planner.band / (planner.options.min_hold * params.k_uF / params.m)
    limit = {"across": across, "cap": 20.0, "span": min(40.0 * smallest, 20.0)}[ceiling]
    assert largest <= limit * (1 + 1e-12) < largest * 40.0 ** (1 / 9)
    assert (across > 40.0 * smallest) == (ceiling != "span")


@pytest.mark.parametrize("heavier", [{"m": 40.0}, {"k_uF": 0.0042}])
def test_a_weakly_actuated_ideal_drifter_holds_still_water_with_few_starts(heavier):
    # With an actuator unit that moves the drifter half as much, an ideal device's kicks of
    # _KICK_SPAN smallest moves only turned a swing back, a start at each: 78-84 an hour.
    params = DrifterParams(**heavier)
    pilot = make_pilot("rate-mpc", params)
    res = simulate(pilot, 10.0, 1800.0, params=params.replace(neutral_offset=30.0), x0=[0.0, 0.0, 30.0],
                   sensors=Sensors.default(0))
    hold = np.asarray(res.t) >= 600.0
    assert starts_per_hour(res, 600.0) <= 40.0
    assert np.percentile(np.abs(np.asarray(res.depth)[hold] - 10.0), 95) <= 0.02


def test_the_random_waters_spread_grows_as_its_integral_known_at_both_ends():
    # The depth an Ornstein-Uhlenbeck velocity (std s, correlation c) moves a drifter by beyond
    # its forecast: s sqrt(2 tau^3 / (3 c)) while tau << c, the diffusion sqrt(2 s^2 c tau) for
    # tau >> c; and a Monte Carlo of the process itself between.
    std, corr = 0.02, 120.0
    assert random_spread(std, corr, np.array([1.0]))[0] == pytest.approx(std * np.sqrt(2.0 / (3.0 * corr)),
                                                                         rel=1e-2)
    far = 1e6
    assert random_spread(std, corr, np.array([far]))[0] == pytest.approx(np.sqrt(2.0 * std**2 * corr * far),
                                                                         rel=1e-3)
    rng = np.random.default_rng(0)
    dt, n, runs = 0.5, 120, 4000
    phi = np.exp(-dt / corr)
    w = np.zeros(runs)  # the velocity's departure from its forecast, 0 now
    x = np.zeros(runs)
    for _ in range(n):
        w_next = phi * w + std * np.sqrt(1.0 - phi**2) * rng.standard_normal(runs)
        x += 0.5 * (w + w_next) * dt
        w = w_next
    assert np.std(x) == pytest.approx(random_spread(std, corr, np.array([n * dt]))[0], rel=0.05)
    assert np.all(random_spread(0.0, corr, np.array([1.0, 100.0])) == 0.0)


def _random_state(velocity: float = 0.0) -> Forecast:
    """A drifter at rest at 10 m on its neutral point in random water of 3 cm/s, 120 s."""
    def still(taus):
        return np.zeros(len(taus)), np.zeros(len(taus))

    return Forecast(10.0, velocity, 30.0, 30.0, 0.0, 0.2, still, lambda taus: np.zeros(len(taus)),
                    random_std=0.03, random_correlation=120.0)


def test_in_random_water_the_band_is_the_random_band_and_no_forecast_holds_past_its_spread():
    p = DrifterParams()
    planner = HoldPlanner(p, 1.0)
    assert planner.engage(0.0, 0.0, 0.0, 0.2, 10.0, random_std=0.03)
    assert planner.band == planner.options.random_band
    planner.step(1.0, 10.0, _random_state(), 30.0)
    # The forecast of the actuator left as it is, at rest on the neutral point, stays at the
    # setpoint: it is inside only until the spread alone fills the band.
    state = _random_state()
    stay = np.array([30.0])
    held = planner._forecast(state, stay, stay, 10.0, 600, np.zeros(1))[0]
    filled = np.argmax(random_spread(0.03, 120.0, np.arange(1.0, 601.0)) > planner.band)
    assert held == pytest.approx(filled, abs=1.0)
    # The capture waits for a drifter slower than the water carries it, and a wider net std.
    other = HoldPlanner(p, 1.0)
    assert not other.engage(0.0, 0.0, 0.04, 0.2, 10.0)
    assert other.engage(0.0, 0.0, 0.02 + other.capture_speed, 0.6, 10.0, random_std=0.03)
