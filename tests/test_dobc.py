"""DOBC: observer convergence, saturation to the reachable set, dives."""

import math

import numpy as np
import pytest

from drifter.controllers import make_controller
from drifter.metrics import settling_time
from drifter.params import DrifterParams
from drifter.plant import Plant
from drifter.simulate import simulate

P = DrifterParams()


def test_observer_converges_to_a_constant_disturbance_at_its_bandwidth():
    ctrl = make_controller("dobc", P)
    b, delta = P.k_uF / P.m, -0.004  # a steady upward push [m/s^2]
    x = np.array([5.0, 0.0, 10.0])
    errors = []
    for k in range(30):
        ctrl.step(float(k), x, 5.0)
        errors.append(abs(ctrl.delta_hat - delta))
        # the measured state of a drifter obeying v' = b u + delta with u held at 10
        x = np.array([x[0] + x[1], x[1] + b * 10.0 + delta, 10.0])
    decay = math.exp(-ctrl.options.omega_o * ctrl.dt)
    assert errors[1] == pytest.approx(abs(delta) * decay, rel=1e-9)
    assert errors[-1] <= abs(delta) * decay**29 * (1 + 1e-6)


def test_command_is_saturated_to_what_the_actuator_reaches_in_one_sample():
    ctrl = make_controller("dobc", P)
    for x in ([0.0, 0.0, 0.0], [2.0, 0.3, 100.0], [9.0, -0.2, -50.0]):
        x = np.array(x)
        u_c = ctrl.step(0.0, x, 10.0 if x[0] < 5 else 0.0)
        assert x[2] - P.k_p - 1e-12 <= u_c <= x[2] + P.valve_rate(x[0]) + 1e-12


@pytest.mark.parametrize("r,duration", [(3.0, 300.0), (10.0, 400.0)])
def test_dive_settles_inside_bounds(r, duration):
    res = simulate(make_controller("dobc", P), r, duration, plant=Plant(P))
    assert np.all(np.isfinite(res.x))
    assert res.depth.min() >= 0.0 and res.depth.max() <= 1.25 * r
    assert math.isfinite(settling_time(res.t, res.depth, r, band=0.02))


def test_bad_gains_are_refused():
    with pytest.raises(ValueError, match="omega_o"):
        make_controller("dobc", P, omega_o=-1.0)
