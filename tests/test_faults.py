"""Every fault model against its definition, the drop weight, and faults in simulate."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from drifter import DrifterParams, make_controller, make_pilot, simulate
from drifter.plant import Plant, make_plant
from drifter.safety.faults import FaultySensors, Hardware, attach, fault_names, make_fault
from drifter.sensors import Sensors

P = DrifterParams(drop_weight=5.0)
DT = 1.0


def _hardware(*faults, agent=None, params=P):
    return Hardware(Plant(params), faults, agent)


def _step(hw, x, u_c, t=None):
    """One sample of ``hw`` at its clock (or set to ``t``)."""
    if t is not None:
        hw.t = t
    return hw.advance(np.asarray(x, dtype=float), u_c, DT)


def test_every_preset_is_made_and_describes_itself():
    for name in fault_names():
        fault = make_fault(name, onset=12.0)
        assert fault.onset == 12.0 and fault.settings()["onset"] == 12.0
    with pytest.raises(ValueError, match="unknown fault"):
        make_fault("gremlins")
    with pytest.raises(ValueError, match="bad option"):
        make_fault("pump-weak", volume=3)
    with pytest.raises(ValueError, match="factor"):
        make_fault("pump-weak", factor=1.5)


def test_a_dead_pump_moves_nothing_and_the_valve_still_works():
    hw = _hardware(make_fault("pump-dead", onset=5.0))
    before = _step(hw, [10.0, 0.0, 50.0], 0.0, t=0.0)
    assert before.x[2] == pytest.approx(50.0 - P.k_p * DT)  # before the onset: the healthy pump
    dead = _step(hw, [10.0, 0.0, 50.0], 0.0, t=5.0)
    assert dead.x[2] == 50.0 and dead.pump_time == 0.0
    valve = _step(hw, [10.0, 0.0, 50.0], 52.0, t=6.0)
    assert valve.x[2] == 52.0 and valve.valve_time > 0.0


@pytest.mark.parametrize("name, factor", [("pump-weak", 0.5), ("battery", 0.5)])
def test_a_weak_pump_and_a_half_run_down_battery_pump_at_half_rate(name, factor):
    fault = make_fault(name, onset=100.0)
    t = 100.0 if name == "pump-weak" else 100.0 + 0.5 * fault.life
    report = _step(_hardware(fault), [10.0, 0.0, 50.0], 0.0, t=t)
    assert report.x[2] == pytest.approx(50.0 - factor * P.k_p * DT, abs=1e-12)
    assert report.pump_time == pytest.approx(DT)


def test_a_run_down_battery_stops_the_pump():
    fault = make_fault("battery", onset=0.0)
    report = _step(_hardware(fault), [10.0, 0.0, 50.0], 0.0, t=fault.life)
    assert report.x[2] == 50.0


def test_a_valve_stuck_closed_never_opens():
    hw = _hardware(make_fault("valve-stuck-closed"))
    assert _step(hw, [10.0, 0.0, 50.0], 80.0).x[2] == 50.0
    assert _step(hw, [10.0, 0.0, 50.0], 40.0).x[2] == pytest.approx(50.0 - P.k_p * DT)  # pump works


def test_a_valve_stuck_open_drains_into_the_bladder_and_slows_the_pump():
    hw = _hardware(make_fault("valve-stuck-open"))
    f = P.valve_rate(10.0)
    held = _step(hw, [10.0, 0.0, 50.0], 50.0)  # the target held: the valve lets oil back in
    assert held.x[2] - 50.0 == pytest.approx(f * DT, rel=1e-3)  # f(d) over the sample's few mm
    pumped = _step(hw, [10.0, 0.0, 50.0], 0.0)
    assert 50.0 - pumped.x[2] == pytest.approx((P.k_p - f) * DT, rel=1e-12)


def test_an_oil_leak_is_a_neutral_point_drifting_at_its_rate():
    leak = make_fault("oil-leak", onset=100.0, rate=36.0)  # 0.01 N/s
    hw = _hardware(leak)
    assert hw.actuation(400.0).load == pytest.approx(3.0)
    x = [10.0, 0.01, 20.0]
    shifted = Plant(P.replace(neutral_offset=P.neutral_offset - 3.0 / P.k_uF))
    np.testing.assert_array_equal(_step(hw, x, 20.0, t=400.0).x, shifted.advance(x, 20.0, DT).x)


def test_the_drop_weight_is_a_step_of_its_pull_in_buoyancy():
    agent = SimpleNamespace(release=False)
    p = P.replace(drop_weight=2.0)  # 238 units: the released neutral point within the stops
    hw = _hardware(agent=agent, params=p)
    x = [10.0, 0.0, 0.0]
    np.testing.assert_array_equal(_step(hw, x, 0.0).x, Plant(p).advance(x, 0.0, DT).x)
    agent.release = True
    light = Plant(p.replace(neutral_offset=p.drop_weight / p.k_uF))
    np.testing.assert_array_equal(_step(hw, x, 0.0).x, light.advance(x, 0.0, DT).x)
    assert hw.released_at == 1.0
    agent.release = False  # a weight once dropped stays dropped
    np.testing.assert_array_equal(_step(hw, x, 0.0).x, light.advance(x, 0.0, DT).x)


def test_the_released_neutral_point_may_lie_past_the_end_stops():
    heavy_weight = P.replace(drop_weight=10.0)  # 1190 units: floats whatever the bladder does
    hw = Hardware(Plant(heavy_weight), (), SimpleNamespace(release=True))
    x = np.array([20.0, 0.0, heavy_weight.u_max])
    for _ in range(20):
        x = hw.advance(x, heavy_weight.u_max, DT).x
    assert x[0] < 20.0 and x[1] < 0.0


def _readings(fault, truth=(10.0, 0.0, 30.0), n=50, sensors=None):
    sensors = FaultySensors(sensors or Sensors.ideal(), [fault])
    sensors.reset()
    x = np.array(truth)
    out = []
    for k in range(n):
        x[0] = truth[0] + 0.01 * k  # the drifter moves: a stuck reading must not
        x[2] = truth[2] + 0.5 * k
        out.append(sensors.read(float(k), x))
    return out


def test_a_stuck_pressure_sensor_holds_its_reading_from_the_onset():
    out = _readings(make_fault("pressure-stuck", onset=10.0))
    assert [r.depth for r in out[:10]] == [10.0 + 0.01 * k for k in range(10)]
    assert {r.depth for r in out[10:]} == {10.0 + 0.01 * 10}


def test_a_drifting_pressure_sensor_reads_deeper_at_its_rate():
    out = _readings(make_fault("pressure-drift", onset=10.0, rate=36.0))  # 1 cm/s
    errors = [r.depth - (10.0 + 0.01 * k) for k, r in enumerate(out)]
    np.testing.assert_allclose(errors[10:], [0.01 * (k - 10) for k in range(10, 50)], atol=1e-12)
    assert errors[:10] == [0.0] * 10


def test_pressure_spikes_have_their_size_rate_and_seed():
    out = _readings(make_fault("pressure-spikes", rate=0.05, size=2.0, seed=4), n=20000)
    errors = np.array([r.depth - (10.0 + 0.01 * k) for k, r in enumerate(out)])
    spikes = np.abs(errors) > 1e-9
    np.testing.assert_allclose(np.abs(errors[spikes]), 2.0, atol=1e-9)
    assert spikes.mean() == pytest.approx(0.05, abs=0.005)  # 3.3 sigma of the binomial
    assert 0.4 < np.mean(errors[spikes] > 0) < 0.6
    again = _readings(make_fault("pressure-spikes", rate=0.05, size=2.0, seed=4), n=200)
    assert [r.depth for r in again] == [r.depth for r in out[:200]]


def test_a_silent_pressure_sensor_and_a_dead_flow_sensor():
    silent = _readings(make_fault("pressure-silent", onset=5.0))
    assert all(math.isnan(r.depth) for r in silent[5:]) and not math.isnan(silent[4].depth)
    dead = _readings(make_fault("flow-dead", onset=5.0))
    assert {r.actuator for r in dead[5:]} == {30.0 + 0.5 * 5}
    assert dead[4].actuator == 30.0 + 0.5 * 4


def test_a_fault_after_the_run_changes_nothing_bit_for_bit():
    pilot = make_pilot("pid", P)
    plain = simulate(pilot, 5.0, 60.0, params=P, sensors=Sensors.default(3))
    for name in fault_names():
        late = simulate(pilot, 5.0, 60.0, params=P, sensors=Sensors.default(3),
                        faults=[make_fault(name, onset=1e6)])
        np.testing.assert_array_equal(late.depth, plain.depth, err_msg=name)
        np.testing.assert_array_equal(late.depth_reading, plain.depth_reading, err_msg=name)
        assert late.meta["faults"][0]["name"] == make_fault(name).name


def test_a_fault_in_simulate_acts_from_its_onset():
    res = simulate(make_controller("pid", P), 8.0, 200.0, params=P,
                   faults=[make_fault("valve-stuck-closed", onset=0.0)])
    assert np.all(res.actuator <= 0.0)  # never more sinking than it started
    assert res.depth.max() == 0.0  # neutral at 0 and the valve shut: it never leaves the surface


def test_attach_needs_the_exact_plant_for_plant_faults_and_wraps_only_what_is_needed():
    with pytest.raises(ValueError, match="exact plant"):
        attach(make_plant("sgn", P), None, [make_fault("pump-dead")], None)
    plant = Plant(P)
    assert attach(plant, None, None, make_controller("pid", P)) == (plant, None)
    _, sensors = attach(plant, None, [make_fault("pressure-silent")], None)
    assert isinstance(sensors, FaultySensors)
    with pytest.raises(TypeError, match="not a fault"):
        attach(plant, None, ["pump-dead"], None)
