import math

import numpy as np
import pytest

from drifter import metrics


def test_settling_first_entry_for_good():
    t = np.arange(10.0)
    y = np.array([0, 5, 9, 10.5, 9.9, 10.1, 10.0, 10.0, 10.05, 10.0])
    # 2 % of a 10 m step = 0.2 m: last outside at t=3 (10.5), so settled from t=4
    assert metrics.settling_time(t, y, 10.0) == 4.0
    # 5 % = 0.5 m: 10.5 is on the band's edge (inside), last outside is t=2 (9)
    assert metrics.settling_time(t, y, 10.0, band=0.05) == 3.0
    assert metrics.settling_time(t, y, 10.0, absolute=0.04) == 9.0


def test_settling_never_and_always():
    t = np.arange(5.0)
    assert metrics.settling_time(t, [0, 1, 2, 3, 4], 10.0) == math.inf
    assert metrics.settling_time(t, [10, 10, 10, 10, 10], 10.0, y0=0.0) == 0.0


def test_settling_zero_band_refused():
    with pytest.raises(ValueError, match="band"):
        metrics.settling_time([0, 1], [3, 3], 3.0)


def test_first_order_response_settling_known():
    # y = r (1 - exp(-t/tau)): 2 % settling at tau ln 50
    tau, r = 10.0, 5.0
    t = np.linspace(0, 200, 200001)
    y = r * (1 - np.exp(-t / tau))
    assert metrics.settling_time(t, y, r) == pytest.approx(tau * math.log(50), abs=1e-3)
    assert metrics.rise_time(t, y, r) == pytest.approx(tau * math.log(9), abs=1e-3)
    assert metrics.overshoot(y, r) == 0.0


def test_overshoot_both_directions():
    assert metrics.overshoot([0, 4, 11, 10], 10.0) == pytest.approx(10.0)
    # an ascent 10 -> 2 that goes to 1.2 m: 0.8 m beyond over an 8 m step
    assert metrics.overshoot([10, 5, 1.2, 2], 2.0) == pytest.approx(10.0)


def test_steady_rmse_and_p2p_sine():
    t = np.arange(0.0, 1000.0, 0.01)
    y = 3.0 + 0.02 * np.sin(2 * np.pi * t / 10.0)
    assert metrics.steady_rmse(t, y, 3.0, window=200.0) == pytest.approx(0.02 / math.sqrt(2), rel=1e-3)
    assert metrics.steady_peak_to_peak(t, y, window=200.0) == pytest.approx(0.04, rel=1e-3)


def test_window_excludes_transient():
    t = np.arange(0.0, 100.0)
    y = np.where(t < 50, 0.0, 3.0)
    assert metrics.steady_rmse(t, y, 3.0, window=40.0) == 0.0
    assert metrics.steady_rmse(t, y, 3.0, window=100.0) > 0.0


def test_bad_arrays():
    with pytest.raises(ValueError, match="finite"):
        metrics.settling_time([0, 1], [0, float("nan")], 1.0)
    with pytest.raises(ValueError, match="equal"):
        metrics.steady_rmse([0, 1, 2], [0, 1], 1.0)


def test_settling_needs_the_hold_time_in_the_band():
    t = np.arange(0.0, 301.0)
    y = np.where(t < 150, 0.0, 10.0)  # enters the band at t = 150 and stays
    assert metrics.settling_time(t, y, 10.0, y0=0.0, hold=150.0) == 150.0
    assert metrics.settling_time(t, y, 10.0, y0=0.0, hold=151.0) == math.inf
    assert metrics.settling_time(t, y, 10.0, y0=0.0) == 150.0  # hold 0: the raw last entry
    with pytest.raises(ValueError, match="hold"):
        metrics.settling_time(t, y, 10.0, y0=0.0, hold=-1.0)


def _pid_dive(r, duration):
    from drifter.controllers import make_controller
    from drifter.simulate import simulate

    return simulate(make_controller("pid"), r, duration)


@pytest.mark.parametrize("r", [1.0, 3.0])
def test_settling_of_one_response_does_not_depend_on_the_run_length(r):
    """PID's slow limit cycle passes through the band and leaves it again (in-band stretches
    of up to ~150 s): a short record must say "not settled", never a number that a longer
    record of the same response contradicts."""
    long = _pid_dive(r, 2500.0)
    answers = {}
    for duration in (1000.0, 1200.0, 1500.0, 2000.0, 2500.0):
        k = long.t <= duration
        cut = type(long)({name: values[k] for name, values in long.series.items()}, long.meta)
        m = metrics.summarize(cut, r, window=200.0)
        answers[duration] = (m["settling_2pct_s"], m["settling_5pct_s"])
    for band in (0, 1):
        finite = {a[band] for a in answers.values() if math.isfinite(a[band])}
        assert len(finite) <= 1, answers
    # 1 m: the raw last entry into the 5 % band is 964 s in a 1000 s run and 1155 s in a
    # 1200 s run (the response just touches the band at the end); both are "not settled".
    if r == 1.0:
        assert answers[1000.0][1] == answers[1200.0][1] == math.inf
        assert math.isfinite(answers[2000.0][1])


def test_summarize_hold_defaults_to_the_steady_window():
    res = _pid_dive(10.0, 1000.0)  # enters the 2 % band for good at 823 s
    assert math.isinf(metrics.summarize(res, 10.0, window=200.0)["settling_2pct_s"])
    assert metrics.summarize(res, 10.0, window=100.0)["settling_2pct_s"] == pytest.approx(823.0)
    assert metrics.summarize(res, 10.0, window=200.0, hold=0.0)["settling_2pct_s"] == pytest.approx(823.0)


def test_surfaced_is_one_definition_for_a_dive_and_a_mission():
    dive = np.array([0.0, 0.5, 2.0, 3.0, 1.0, 0.0])
    assert metrics.surfaced(dive, 3.0)  # deeper than 0.3 m, then back at 0 while asked for 3 m
    assert not metrics.surfaced(dive[:5], 3.0)
    assert not metrics.surfaced(np.zeros(5), 3.0)  # never left: it did not come back
    assert not metrics.surfaced(np.array([0.0, 0.2, 0.0]), 3.0)  # never deeper than 10 % of r
    # A 20 m dive counts from 1 m: 10 % of the setpoint, at most 1 m.
    assert metrics.surfaced(np.array([0.0, 1.5, 0.0]), 20.0)
    # A mission's own surface segment (setpoint <= 0.5 m) is no surfacing; the same depths
    # under a deep setpoint are.
    depths = np.array([0.0, 5.0, 10.0, 5.0, 0.0, 0.0])
    assert not metrics.surfaced(depths, np.array([10.0, 10.0, 10.0, 0.0, 0.0, 0.0]))
    assert metrics.surfaced(depths, np.full(6, 10.0))
    # summarize and the hold metrics use it
    from drifter.params import DrifterParams
    from drifter.result import Result

    result = Result({"t": np.arange(6.0), "depth": depths, "setpoint": np.full(6, 10.0),
                     "starts": np.zeros(6), "u_c": np.zeros(6), "actuator": np.zeros(6),
                     "pump_time": np.zeros(6), "valve_time": np.zeros(6)}, {})
    assert metrics.hold_metrics(result, np.ones(6, bool), DrifterParams())["surfaced"]


def test_timing_statistics_of_known_samples():
    stats = metrics.timing_statistics(np.arange(1.0, 101.0))
    assert stats["median_s"] == 50.5 and stats["p99_s"] == pytest.approx(99.01)
    with pytest.raises(ValueError, match="no compute time"):
        metrics.timing_statistics([])


def test_the_endurance_of_a_hold_is_the_battery_over_its_energy_per_hour():
    from drifter.energy import EnergyModel, endurance_hours

    assert endurance_hours(3600.0) == EnergyModel().battery_wh  # 1 W of actuator: battery_wh hours
    assert endurance_hours(7200.0, {"battery_wh": 50.0}) == 25.0
    assert endurance_hours(0.0) == math.inf
    with pytest.raises(ValueError, match="battery_wh"):
        EnergyModel(battery_wh=0.0)
