import numpy as np
import pytest

from drifter.controllers import controller_names, make_controller
from drifter.params import DrifterParams


def test_registry_and_unknown_name():
    assert "pid" in controller_names()
    with pytest.raises(ValueError, match="unknown controller 'pdi'"):
        make_controller("pdi")


def test_paper_gains_by_hand():
    pid = make_controller("pid", DrifterParams())
    # e0 = 3: P = 6.9, I = 0.01*3, D = 0 on the first sample
    assert pid.step(0.0, [0.0, 0.0, 0.0], 3.0) == pytest.approx(2.3 * 3 + 0.01 * 3)
    # e1 = 2.5: P = 5.75, I = 0.01*(5.5), D = 10*(2.5-3)/1
    assert pid.step(1.0, [0.5, 0.0, 0.0], 3.0) == pytest.approx(5.75 + 0.055 - 5.0)
    pid.reset()
    assert pid.step(0.0, [0.0, 0.0, 0.0], 3.0) == pytest.approx(6.93)


def test_positive_error_sinks_and_output_clamped():
    pid = make_controller("pid", DrifterParams(), kp=1000.0)
    assert pid.step(0.0, [0.0, 0.0, 0.0], 3.0) == 460.0
    assert pid.step(1.0, [6.0, 0.0, 0.0], 3.0) == -460.0


def test_derivative_on_measurement_no_kick():
    pid = make_controller("pid", DrifterParams(), ki=0.0, derivative_on_measurement=True)
    pid.step(0.0, [1.0, 0.0, 0.0], 1.0)
    # setpoint jump with depth unchanged: the derivative term stays 0
    assert pid.step(1.0, [1.0, 0.0, 0.0], 3.0) == pytest.approx(2.3 * 2)


def test_anti_windup_freezes_integral():
    p = DrifterParams()
    plain = make_controller("pid", p, kp=0.0, kd=0.0, ki=1000.0)
    guarded = make_controller("pid", p, kp=0.0, kd=0.0, ki=1000.0, anti_windup=True)
    for k in range(5):
        plain.step(float(k), [0.0, 0.0, 0.0], 3.0)
        guarded.step(float(k), [0.0, 0.0, 0.0], 3.0)
    # after overshooting to 4 m, the guarded controller reverses at once
    assert guarded.step(5.0, [4.0, 0.0, 0.0], 3.0) < 0 < plain.step(5.0, [4.0, 0.0, 0.0], 3.0)


@pytest.mark.parametrize(
    "x, r, match",
    [
        ([np.nan, 0, 0], 3.0, "finite"),
        ([0, np.inf, 0], 3.0, "finite"),
        ([0, 0], 3.0, "shape"),
        ([0, 0, 0], -1.0, "setpoint"),
        ([0, 0, 0], float("nan"), "setpoint"),
    ],
)
def test_bad_measurement_or_setpoint(x, r, match):
    with pytest.raises(ValueError, match=match):
        make_controller("pid").step(0.0, x, r)


def test_bad_sample_time():
    with pytest.raises(ValueError, match="dt"):
        make_controller("pid", dt=0.0)
