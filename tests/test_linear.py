"""python-control systems of the linearized branches against drifter.model, the PID and the plant."""

from __future__ import annotations

import control
import numpy as np
import pytest

from drifter import DrifterParams, make_controller, simulate
from drifter.controllers.pid import PIDOptions
from drifter.linear import BRANCHES, KS, pid_transfer_function, state_space
from drifter.model import discretize_chain, jacobian

P = DrifterParams()
POINTS = [(0.0, 0.0, 0.0), (5.0, 0.0, 0.0), (12.0, 0.08, 35.0), (40.0, -0.2, -120.0)]


@pytest.mark.parametrize("x", POINTS)
@pytest.mark.parametrize("branch", BRANCHES)
def test_state_space_is_the_model_jacobian_on_its_branch(branch, x):
    sys = state_space(branch, x, P)
    Ac, Bc = jacobian(np.array(x), x[2], x[2], P, KS, valve=branch == "valve", pump=branch == "pump")
    np.testing.assert_array_equal(sys.A, Ac)
    np.testing.assert_array_equal(sys.B[:, 0], Bc[:, 0] if branch == "valve" else Bc[:, 1])
    np.testing.assert_array_equal(sys.C, [[1.0, 0.0, 0.0]])
    assert sys.A[1, 2] == pytest.approx(P.k_uF / P.m, rel=1e-15)  # buoyancy per unit [m/s^2]
    # the sigmoid drag k v^2 S(v): slope 2 k |v| / m once |v| >> 2 / ks
    assert sys.A[1, 1] == pytest.approx(-2 * P.k * abs(x[1]) / P.m, rel=5e-3, abs=1e-12)
    rate = {"valve": P.valve_rate(x[0]), "pump": P.k_p, "hold": 0.0}[branch]
    assert sys.A[2, 2] == pytest.approx(-KS * rate / 2, rel=1e-12)  # a device at rest on its target
    assert sys.B[2, 0] == pytest.approx(KS * rate / 2, rel=1e-12)


def test_hold_branch_has_no_input_and_keeps_the_actuator():
    sys = state_space("hold", (5.0, 0.0, 0.0))
    assert not sys.B.any() and not sys.A[2].any()
    assert sys.input_labels == ["target"]


@pytest.mark.parametrize("branch", ["valve", "pump"])
@pytest.mark.parametrize("dt", [0.5, 1.0, 2.0])
def test_discrete_system_is_the_zero_order_hold(branch, dt):
    x = (8.0, 0.05, 10.0)
    disc = state_space(branch, x, P, dt=dt)
    ref = control.sample_system(state_space(branch, x, P), dt, "zoh")
    np.testing.assert_allclose(disc.A, ref.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(disc.B, ref.B, rtol=1e-10, atol=1e-12)
    Ac = state_space(branch, x, P).A  # the closed form the controllers use
    Ad, Bd = discretize_chain(Ac[1, 1], Ac[1, 2], -Ac[2, 2], dt)
    np.testing.assert_allclose(disc.A, Ad, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(disc.B[:, 0], Bd, rtol=1e-10, atol=1e-12)
    assert disc.dt == dt


def test_pid_transfer_function_is_drifters_pid():
    pid = make_controller("pid", P)
    rng = np.random.default_rng(3)
    depths = rng.uniform(0.0, 6.0, 40)
    r = 3.0
    u = [pid.step(k * 1.0, np.array([d, 0.0, 0.0]), r) for k, d in enumerate(depths)]
    o = PIDOptions()  # the controller's gains, as make_controller gave them
    resp = control.forced_response(pid_transfer_function(o.kp, o.ki, o.kd, o.dt), T=np.arange(40.0),
                                   U=r - depths)
    # The controller's derivative is zero on its first sample; the transfer function's is
    # kd e_0 / dt there (a zero past): they differ only at k = 0.
    np.testing.assert_allclose(resp.outputs[1:], u[1:], rtol=1e-12, atol=1e-12)


def _valve_loop(ki: float) -> control.TransferFunction:
    plant = state_space("valve", (3.0, 0.0, 0.0), P, dt=1.0)
    o = PIDOptions(ki=ki)
    return control.feedback(pid_transfer_function(o.kp, o.ki, o.kd, o.dt) * plant, 1)


def test_pid_at_rest_on_the_valve_branch_is_unstable_just_past_the_routh_bound():
    # Fast actuator, no drag slope at rest: s^3 + b kd s^2 + b kp s + b ki is stable iff
    # ki < kp kd b (b = k_uF / m). The paper's gains: kp kd b = 0.00966 < ki = 0.01.
    bound = 2.3 * 10.0 * P.k_uF / P.m
    assert bound == pytest.approx(0.00966)
    assert np.abs(control.poles(_valve_loop(0.01))).max() > 1.0
    assert np.abs(control.poles(_valve_loop(0.8 * bound))).max() < 1.0


def test_unstable_pair_predicts_the_period_of_the_pid_limit_cycle_on_the_exact_plant():
    poles = control.poles(_valve_loop(0.01))
    pair = poles[np.argmax(np.abs(poles))]
    period = 2 * np.pi / abs(np.angle(pair))  # [s] at dt = 1 s
    res = simulate(make_controller("pid", P), 3.0, 2500, params=P)
    late = res.t > 1200  # the drag bounds the growing oscillation: a limit cycle
    error = res.depth[late] - 3.0
    crossings = res.t[late][:-1][np.diff(np.sign(error)) != 0]
    assert 2 * np.mean(np.diff(crossings)) == pytest.approx(period, rel=0.02)
    assert 0.01 < np.abs(error).max() < 0.1  # bounded: metres would not be a limit cycle


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown branch"):
        state_space("both", (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="3 finite numbers"):
        state_space("valve", (1.0, 0.0))
    with pytest.raises(ValueError, match="dt must be > 0"):
        state_space("valve", (1.0, 0.0, 0.0), dt=0.0)
