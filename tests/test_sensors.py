"""Each sensor model against its definition: noise statistics, quantization, bias and drift,
latency, dropouts, spikes, the flow sensor's scale; seeded and reproducible."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drifter.sensors import FlowSensor, PressureSensor, Sensors

N = 20_000


def _read(sensors: Sensors, depth=5.0, actuator=100.0, n=N):
    out = [sensors.read(float(k), [depth, 0.0, actuator]) for k in range(n)]
    return np.array([r.depth for r in out]), np.array([r.actuator for r in out])


def test_pressure_noise_has_its_std_and_no_bias():
    d, _ = _read(Sensors(PressureSensor(noise=0.01)))
    err = d - 5.0
    assert abs(err.std() / 0.01 - 1.0) < 0.03  # std of a std estimate over 20000: 0.5 %
    assert abs(err.mean()) < 4 * 0.01 / math.sqrt(N)


def test_quantization_rounds_to_multiples_of_the_quantum():
    d, _ = _read(Sensors(PressureSensor(noise=0.01, quantum=0.002)), depth=5.0003)
    steps = d / 0.002
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert abs((d - 5.0003).mean()) < 4 * 0.0101 / math.sqrt(N)  # dithered by the noise: unbiased


def test_bias_and_drift():
    sensors = Sensors(PressureSensor(bias=0.3, drift=0.36))  # 0.36 m/h = 0.1 mm/s
    d, _ = _read(sensors, n=3601)
    assert d[0] == pytest.approx(5.3) and d[-1] == pytest.approx(5.3 + 0.36)


def test_latency_delays_the_reading_by_whole_samples():
    sensors = Sensors(PressureSensor(latency=3))
    depths = [sensors.read(float(k), [float(k), 0.0, 0.0]).depth for k in range(10)]
    assert depths == [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


def test_dropouts_are_missing_readings_at_their_rate():
    d, u = _read(Sensors(PressureSensor(dropout=0.1), FlowSensor(dropout=0.05)))
    for values, rate in ((d, 0.1), (u, 0.05)):
        missing = np.isnan(values).mean()
        assert abs(missing - rate) < 4 * math.sqrt(rate * (1 - rate) / N)


def test_spikes_have_their_rate_and_size():
    d, _ = _read(Sensors(PressureSensor(noise=0.01, spike_rate=0.01, spike_size=2.0)))
    spiked = np.abs(d - 5.0) > 1.0
    assert abs(spiked.mean() - 0.01) < 4 * math.sqrt(0.01 * 0.99 / N)
    np.testing.assert_allclose(np.abs(d[spiked] - 5.0), 2.0, atol=0.06)


def test_flow_sensor_scale_and_noise():
    _, u = _read(Sensors(flow=FlowSensor(noise=0.5, scale=1.03)))
    assert abs(u.mean() - 103.0) < 4 * 0.5 / math.sqrt(N)
    assert abs(u.std() / 0.5 - 1.0) < 0.03


def test_default_sensors_and_reproducibility():
    a = Sensors.default(seed=7)
    first = _read(a, n=50)
    a.reset()
    again = _read(a, n=50)
    other = _read(Sensors.default(seed=8), n=50)
    np.testing.assert_array_equal(first[0], again[0])
    assert not np.array_equal(first[0], other[0])
    assert a.pressure.noise == 0.01 and a.pressure.quantum == 0.002 and a.flow.noise == 0.5
    ideal = _read(Sensors.ideal(), n=5)
    np.testing.assert_array_equal(ideal[0], 5.0)


@pytest.mark.parametrize(("kind", "option", "value"), [
    (PressureSensor, "noise", -0.01), (PressureSensor, "dropout", 1.5), (PressureSensor, "latency", 1.5),
    (FlowSensor, "scale", 0.0), (PressureSensor, "bias", math.nan),
])
def test_bad_sensor_options_are_refused(kind, option, value):
    with pytest.raises(ValueError, match=option):
        kind(**{option: value})
