"""The safety supervisor: each rule at its threshold, its action, and the pass-through when all is well."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drifter import DrifterParams, make_pilot, simulate
from drifter.physics import actuator_move
from drifter.safety.faults import make_fault
from drifter.safety.supervisor import make_supervisor
from drifter.sensors import Sensors

P = DrifterParams(drop_weight=5.0)
QUIET = {"actuator_tolerance": 1e9}  # rules other than the actuator's, on made-up actuator readings


def _supervisor(params=P, **limits):
    return make_supervisor(make_pilot("pid", params, hold=False), params, **limits)


def _feed(sup, times, depth, actuator=0.0, r=10.0):
    """Step ``sup`` at ``times`` with ``depth(t)`` (a number or a function) readings; the commands."""
    value = depth if callable(depth) else (lambda t: depth)
    return [sup.step(float(t), value(t), actuator, r) for t in times]


def _events(sup, rule=None):
    return [(e.t, e.rule, e.action) for e in sup.events if rule is None or e.rule == rule]


def _noisy(seed=0):
    rng = np.random.default_rng(seed)
    return lambda t: 10.0 + 0.01 * rng.standard_normal()


@pytest.mark.slow
def test_with_nothing_wrong_the_supervisor_passes_the_pilot_through_bit_for_bit():
    pilot = make_pilot("rate-mpc", P)
    plain = simulate(pilot, 10.0, 400.0, params=P, sensors=Sensors.default(2))
    sup = make_supervisor(make_pilot("rate-mpc", P), P)
    supervised = simulate(sup, 10.0, 400.0, params=P, sensors=Sensors.default(2))
    np.testing.assert_array_equal(supervised.u_c, plain.u_c)
    np.testing.assert_array_equal(supervised.depth, plain.depth)
    assert supervised.meta["pilot"]["events"] == []
    assert supervised.meta["pilot"]["supervisor"]["depth_limit"] == 95.0


def test_an_outlier_is_rejected_and_a_lasting_jump_accepted():
    sup = _supervisor(data_loss=10.0, **QUIET)  # rejected readings are no data
    _feed(sup, range(10), 10.0)
    _feed(sup, [10], 13.0)  # 3 m in 1 s: beyond 1 m + 0.65 m/s x 1 s
    _feed(sup, [11], 10.0)
    assert _events(sup) == [(10.0, "outlier", "reject")]
    _feed(sup, range(12, 18), 20.0)
    rejected = [(t, "outlier", "reject") for t in range(12, 17)]
    assert _events(sup)[1:] == [*rejected, (17.0, "outlier", "accept")]
    assert sup.mode == "pilot"


def test_a_reading_within_reach_of_the_motion_is_no_outlier():
    sup = _supervisor(**QUIET)
    _feed(sup, range(10), 10.0)
    _feed(sup, [14], 12.5)  # 2.5 m in 4 s: within 1 m + 4 x 0.65 m
    assert _events(sup) == []


def test_a_stuck_reading_is_no_data_and_ends_the_mission():
    sup = _supervisor(**QUIET)
    _feed(sup, range(60), 10.0)
    assert _events(sup) == []
    _feed(sup, [60], 10.0)
    assert _events(sup) == [(60.0, "stuck-sensor", "reject"), (60.0, "data-loss", "ascend")]
    assert sup.step(61.0, 10.0, 0.0, 10.0) == P.u_min


def test_noisy_readings_are_never_stuck():
    sup = _supervisor(**QUIET)
    _feed(sup, range(300), _noisy())
    assert _events(sup) == []


def test_data_loss_holds_then_ascends():
    sup = _supervisor(**QUIET)
    _feed(sup, range(11), _noisy())
    held = _feed(sup, range(11, 40), math.nan)
    assert _events(sup) == [(15.0, "data-loss", "hold")]
    assert held[4:] == [held[4]] * 25  # one target kept from the hold on
    _feed(sup, [40], math.nan)
    assert _events(sup)[-1] == (40.0, "data-loss", "ascend")
    assert sup.step(41.0, 10.0, 0.0, 10.0) == P.u_min  # for good, even when data return


def test_a_hold_ends_when_the_data_return():
    sup = _supervisor(**QUIET)
    _feed(sup, range(11), _noisy())
    _feed(sup, range(11, 17), math.nan)
    _feed(sup, [17], 10.0)
    assert _events(sup) == [(15.0, "data-loss", "hold"), (17.0, "data-loss", "resume")]
    assert sup.mode == "pilot"


def test_watch_acts_between_samples():
    sup = _supervisor(**QUIET)
    _feed(sup, range(11), _noisy())
    assert sup.watch(14.9) == []
    assert [e.action for e in sup.watch(15.1)] == ["hold"]
    assert [e.action for e in sup.watch(40.1)] == ["ascend"]


def test_the_envelope_ascends_after_its_time_and_releases_past_the_rated_depth():
    sup = _supervisor(**QUIET)
    _feed(sup, range(10), lambda t: 94.0 + 0.1 * t, r=90.0)
    _feed(sup, range(10, 13), lambda t: 95.1 + 0.01 * t, r=90.0)  # beyond 95 m from t = 10
    assert _events(sup) == []
    _feed(sup, [13], 95.5, r=90.0)
    assert _events(sup) == [(13.0, "envelope", "ascend")]
    _feed(sup, range(14, 24), lambda t: 95.5 + 0.5 * (t - 13), r=90.0)
    assert _events(sup)[-1] == (23.0, "envelope", "release") and sup.release


def test_without_a_drop_weight_a_release_is_an_ascent():
    sup = _supervisor(params=P.replace(drop_weight=0.0), depth_limit=100.0, **QUIET)
    _feed(sup, range(10), lambda t: 99.5 + 0.001 * t, r=90.0)
    _feed(sup, [10], 100.5, r=90.0)
    assert _events(sup) == [(10.0, "envelope", "ascend")] and not sup.release
    assert "no drop weight" in sup.events[0].reason


def _follow(sup, times, depth, actuator0, rate=1.0, noise=0.0, r=10.0, seed=0):
    """Readings of an actuator that follows the targets sent at ``rate`` of the pump's speed."""
    rng = np.random.default_rng(seed)
    u, target = actuator0, None
    for t in times:
        if target is not None:
            u, _ = actuator_move(u, target, 1.0, P.valve_rate(depth), rate * P.k_p)
        target = sup.step(float(t), depth, u + noise * rng.standard_normal(), r)


def test_a_pump_that_moves_nothing_drops_the_weight():
    sup = _supervisor()
    _follow(sup, range(10), 10.0, 100.0, rate=0.0, r=0.0)  # told to rise: the pump does nothing
    assert _events(sup) == [(2.0, "actuator", "release")]  # 2 x 8.23 units missing > 10
    assert "heavier than commanded" in sup.events[0].reason


def test_a_valve_that_does_not_open_ends_the_mission_with_an_ascent():
    sup = _supervisor()
    for t in range(8):
        sup.step(float(t), 2.0, -100.0, 50.0)  # told to sink: the reading stays
    assert _events(sup) == [(7.0, "actuator", "ascend")]  # 10 units at the valve's 1.5 units/s at 2 m
    assert "lighter than commanded" in sup.events[0].reason


def test_an_actuator_that_follows_the_law_with_noise_is_no_fault():
    sup = _supervisor()
    _follow(sup, range(300), 10.0, 0.0, noise=0.5, r=10.0)
    assert _events(sup, "actuator") == []


def test_a_half_rate_pump_is_within_the_actuator_check():
    sup = _supervisor()
    _follow(sup, range(60), 10.0, 300.0, rate=0.5, r=0.0)  # 50 % of the flow: degraded, not failed
    assert _events(sup, "actuator") == []


def test_the_mission_time_ends_the_mission():
    sup = _supervisor(mission_time=30.0, **QUIET)
    _feed(sup, range(31), _noisy())
    assert _events(sup) == [(30.0, "mission", "ascend")]


def test_an_ascent_that_does_not_rise_drops_the_weight():
    sup = _supervisor(mission_time=10.0, **QUIET)
    _feed(sup, range(10), _noisy())
    _feed(sup, range(10, 191), _noisy(1))  # ascending, yet staying at 10 m for 180 s
    assert _events(sup) == [(10.0, "mission", "ascend"), (190.0, "ascent", "release")]


def test_a_rising_ascent_keeps_its_weight():
    sup = _supervisor(mission_time=10.0, **QUIET)
    _feed(sup, range(10), 30.0)
    _feed(sup, range(10, 400), lambda t: max(30.0 - 0.1 * (t - 10), 0.0) + 0.001 * (t % 3))
    assert _events(sup) == [(10.0, "mission", "ascend")]


def test_an_ascent_with_no_depth_reading_drops_the_weight():
    sup = _supervisor(**QUIET)
    _feed(sup, range(10), _noisy())
    _feed(sup, range(10, 220), math.nan)
    assert _events(sup) == [(14.0, "data-loss", "hold"), (39.0, "data-loss", "ascend"),
                            (219.0, "ascent", "release")]


def test_limits_are_checked():
    pilot = make_pilot("pid", P)
    with pytest.raises(ValueError, match="unknown option"):
        make_supervisor(pilot, P, depth_limt=50.0)
    with pytest.raises(ValueError, match="not a limit"):
        make_supervisor(pilot, P, dt=2.0)
    with pytest.raises(ValueError, match="rated depth"):
        make_supervisor(pilot, P, depth_limit=120.0)
    with pytest.raises(ValueError, match="hold comes first"):
        make_supervisor(pilot, P, data_loss=40.0)
    with pytest.raises(TypeError, match="not a pilot"):
        make_supervisor(object(), P)


@pytest.mark.parametrize("fault", ["pump-dead", "valve-stuck-open", "pressure-silent", "flow-dead"])
def test_faults_end_at_the_surface(fault):
    sup = make_supervisor(make_pilot("pid", P), P, mission_time=500.0)
    res = simulate(sup, 10.0, 900.0, params=P, sensors=Sensors.default(1),
                   faults=[make_fault(fault, onset=150.0)])
    assert res.depth[-1] == 0.0 and res.depth.max() < 15.0
    events = res.meta["pilot"]["events"]
    assert events and all(set(e) == {"t", "rule", "action", "reason"} for e in events)


class _Failing:
    """The pid pilot, until it raises from ``t_fail`` on (as an estimator poisoned by a reading would)."""

    def __init__(self, t_fail, params=P):
        self.pilot = make_pilot("pid", params, hold=False)
        self.name, self.dt, self.estimator, self.t_fail = "failing", 1.0, self.pilot.estimator, t_fail

    def reset(self):
        self.pilot.reset()

    def step(self, t, depth, actuator, r):
        if t >= self.t_fail:
            raise np.linalg.LinAlgError("singular matrix")
        return self.pilot.step(t, depth, actuator, r)


def test_a_pilot_that_raises_is_an_ascent_that_needs_no_pilot():
    sup = make_supervisor(_Failing(3.0), P, **QUIET)
    commands = _feed(sup, range(10), _noisy())
    assert commands[3:] == [P.u_min] * 7
    assert _events(sup) == [(3.0, "pilot", "ascend")] and "LinAlgError" in sup.events[0].reason


def test_an_ascent_goes_on_when_its_pilot_raises():
    sup = make_supervisor(_Failing(13.0), P, mission_time=10.0, **QUIET)
    assert _feed(sup, range(20), _noisy())[10:] == [P.u_min] * 10
    assert _events(sup) == [(10.0, "mission", "ascend")]  # no step down, nothing more to decide


@pytest.mark.parametrize("absurd", [1e308, 5000.0, -50.0])
def test_a_reading_outside_the_physical_range_is_rejected_before_the_estimator(absurd):
    sup = _supervisor(**QUIET)
    _feed(sup, [0], absurd)
    _feed(sup, range(1, 10), _noisy())
    assert _events(sup) == [(0.0, "range", "reject")] and sup.mode == "pilot" and not sup.release
    assert abs(sup.estimator.estimate()[0] - 10.0) < 0.5  # the estimator never saw it
    _feed(sup, [10, 11], absurd)
    assert _events(sup)[1:] == [(10.0, "range", "reject")]  # noted once a run of them


@pytest.mark.parametrize("absurd", [1e5, 900.0, -1e5])
def test_an_actuator_reading_no_bladder_can_have_is_rejected(absurd):
    sup = make_supervisor(make_pilot("rate-mpc", P), P)
    u, target, commands = 0.0, None, []
    for t in range(30):  # an actuator that follows the law, but for one reading
        if target is not None:
            u, _ = actuator_move(u, target, 1.0, P.valve_rate(5.0), P.k_p)
        target = sup.step(float(t), 5.0 + 0.01 * t, absurd if t == 5 else u, 10.0)
        commands.append(target)
    assert _events(sup) == [(5.0, "range", "reject")] and sup.mode == "pilot" and not sup.release
    assert min(commands) > P.u_min  # no ascent


def test_the_physical_range_is_checked_against_the_rating():
    with pytest.raises(ValueError, match="shallower than the rated depth"):
        _supervisor(max_reading=50.0)
    with pytest.raises(ValueError, match="above the surface"):
        _supervisor(min_reading=0.0)
    assert _supervisor().settings()["supervisor"]["max_reading"] == 200.0


def test_a_hold_sends_the_estimated_neutral_point_not_the_last_target():
    sup = _supervisor(**QUIET)
    sinking = _feed(sup, range(11), lambda t: 2.0 + 0.01 * t, r=20.0)  # far above the setpoint: heavy
    lost = _feed(sup, range(11, 16), math.nan, r=20.0)
    assert _events(sup) == [(15.0, "data-loss", "hold")]
    neutral = sup.estimator.estimate()[3]  # when the hold began
    held = lost[-1:] + _feed(sup, range(16, 20), math.nan, r=20.0)
    assert sinking[-1] > neutral + 40.0 and held == [neutral] * 5


class _Unknowing(_Failing):
    """A pilot that never fails but estimates nothing (NaN), as a drifter's firmware may."""

    def __init__(self, params):
        super().__init__(math.inf, params)
        self.estimator = self

    def estimate(self):
        return (math.nan,) * 4


def test_a_hold_without_an_estimate_sends_the_known_neutral_point():
    params = P.replace(neutral_offset=30.0, air_volume=50.0)  # the neutral point moves with depth
    sup = make_supervisor(_Unknowing(params), params, **QUIET)
    _feed(sup, range(11), lambda t: 10.0 + 0.01 * t, r=20.0)
    held = _feed(sup, range(11, 20), math.nan, r=20.0)
    assert held[4:] == [params.neutral_point(10.1)] * 5 and params.neutral_point(10.1) != 30.0


def test_sensor_loss_while_sinking_holds_the_drifter_near_where_it_was():
    reference = simulate(make_supervisor(make_pilot("rate-mpc", P), P), 20.0, 200.0, params=P,
                         sensors=Sensors.default(1))
    onset = float(reference.t[np.argmax(reference.depth > 16.8)])  # sinking at 0.2 m/s
    lost = simulate(make_supervisor(make_pilot("rate-mpc", P), P), 20.0, onset + 40.0, params=P,
                    sensors=Sensors.default(1), faults=[make_fault("pressure-silent", onset=onset)])
    hold, ascend = lost.meta["pilot"]["events"][:2]
    assert (hold["action"], ascend["action"]) == ("hold", "ascend")
    held = (lost.t >= hold["t"]) & (lost.t < ascend["t"])
    np.testing.assert_array_equal(lost.u_c[held], lost.est_neutral[np.argmax(held)])
    # Not on past the setpoint's 5 % band (measured 20.64 m: the hold at the neutral point
    # lets the dive's speed coast on).
    assert lost.depth[lost.t <= ascend["t"]].max() < 21.0
