"""One QP boundary, one failure policy, found by fault injection.

Faulty QP backends are registered beside DAQP and chosen through the controllers'
``qp_solver`` option. Every kind of failure (an exception, infeasible, an iteration
limit, a "solved" answer with NaN) must make the step hold the actuator, warn once per
run with SolverFailureWarning, be counted in the Result, and leave the next steps sound.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from drifter import DrifterParams, make_controller, simulate
from drifter.controllers import SolverFailureWarning
from drifter.controllers.qp import QPResult, available_solvers, register_backend

P = DrifterParams()
QP_CONTROLLERS = ("mccmpc", "mpc", "mpc-conservative", "rate-mpc")


def _daqp(*args):
    from drifter.controllers.qp import _BACKENDS

    return _BACKENDS["daqp"](*args)


def _raises(*args):
    raise RuntimeError("solver crashed")


def _nan(*args):
    res = _daqp(*args)
    return QPResult(np.full_like(res.z, np.nan), True, "optimal", res.duals)


def _huge(*args):
    # "optimal", finite, and a billion units past every bound.
    res = _daqp(*args)
    return QPResult(np.where(np.arange(res.z.size) % 2, 1e9, -1e9), True, "optimal", res.duals)


def _short(*args):
    res = _daqp(*args)
    return QPResult(res.z[:-1], True, "optimal", res.duals)


def _long(*args):
    res = _daqp(*args)
    return QPResult(np.append(res.z, 0.0), True, "optimal", res.duals)


FAULTS = {
    "fault-raise": _raises,
    "fault-infeasible": lambda *a: QPResult(None, False, "infeasible"),
    "fault-iterations": lambda *a: QPResult(None, False, "iteration limit"),
    "fault-nan": _nan,
    "fault-huge": _huge,
    "fault-short": _short,
    "fault-long": _long,
}
for _name, _backend in FAULTS.items():
    register_backend(_name, _backend)


class _FailsOnce:
    """DAQP, but the ``k``-th solve answers NaN."""

    def __init__(self, k: int) -> None:
        self.k, self.calls = k, 0

    def __call__(self, *args):
        self.calls += 1
        return _nan(*args) if self.calls == self.k else _daqp(*args)


def test_faulty_backends_are_registered():
    assert set(FAULTS) <= set(available_solvers())


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("name", QP_CONTROLLERS)
def test_every_failure_holds_the_actuator_warns_once_and_is_counted(name, fault):
    ctrl = make_controller(name, P, qp_solver=fault)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(ctrl, 5.0, 20.0, x0=[2.0, 0.05, 30.0])
    failures = [w for w in caught if issubclass(w.category, SolverFailureWarning)]
    assert len(failures) == 1, [str(w.message) for w in caught]
    n = len(res.t) - 1
    np.testing.assert_array_equal(res.u_c[:n], res.actuator[:n])  # held every step
    assert res.meta["solver_failures"] == n == int(np.nansum(res.solver_failures))
    # a new run warns again: once per run
    with pytest.warns(SolverFailureWarning):
        simulate(ctrl, 5.0, 3.0, x0=[2.0, 0.0, 30.0])


def test_one_nan_answer_does_not_poison_rate_mpc():
    register_backend("fails-once", _FailsOnce(k=10))
    ctrl = make_controller("rate-mpc", P, qp_solver="fails-once")
    with pytest.warns(SolverFailureWarning, match="QP failed"):
        res = simulate(ctrl, 5.0, 300.0)
    assert res.meta["solver_failures"] == 1
    assert res.depth.max() < 5.0 * 1.02 and abs(res.depth[-1] - 5.0) < 0.02


@pytest.mark.parametrize("name", ["mccmpc", "mpc"])
def test_one_nan_answer_does_not_poison_the_incremental_mpcs(name):
    register_backend(f"fails-once-{name}", _FailsOnce(k=10))
    ctrl = make_controller(name, P, qp_solver=f"fails-once-{name}")
    with pytest.warns(SolverFailureWarning):
        res = simulate(ctrl, 5.0, 400.0)
    assert res.meta["solver_failures"] == 1
    assert abs(res.depth[-1] - 5.0) < 0.02 * 5.0


class _HugeSometimes:
    """DAQP, but a seeded ``share`` of the answers are "optimal" at +-1e9."""

    def __init__(self, share: float, seed: int = 0) -> None:
        self.share, self.rng = share, np.random.default_rng(seed)

    def __call__(self, *args):
        return _huge(*args) if self.rng.random() < self.share else _daqp(*args)


def test_rate_mpc_dives_through_a_third_of_its_answers_out_of_bounds():
    # Used as answers, 30 % of them at +-1e9 kept rate-mpc at the surface for a 15 m dive;
    # refused and held, the other 70 % take it down.
    register_backend("huge-30pct", _HugeSometimes(0.3))
    ctrl = make_controller("rate-mpc", P, qp_solver="huge-30pct")
    with pytest.warns(SolverFailureWarning, match="outside its bounds"):
        res = simulate(ctrl, 15.0, 800.0)
    n = len(res.t) - 1
    # a step fails when any of its solves (it may iterate) is refused
    assert 0.3 * n < res.meta["solver_failures"] < 0.6 * n
    late = res.depth[res.t >= 400.0]
    assert late.min() > 12.0 and abs(late.mean() - 15.0) < 1.0


def test_rate_nlp_never_applies_a_failed_ipopt_answer():
    ctrl = make_controller("rate-nlp", P, max_iter=1)
    x = np.array([2.0, 0.05, 30.0])
    with pytest.warns(SolverFailureWarning, match="Maximum_Iterations_Exceeded"):
        u_c = ctrl.step(0.0, x, 5.0)
    assert u_c == x[2] and ctrl.solver_failures == 1


@pytest.mark.parametrize("name", sorted(set(QP_CONTROLLERS) | {"pid", "dobc"}))
@pytest.mark.parametrize("reading", [P.u_min - 0.1, P.u_max + 0.1])
def test_an_actuator_reading_past_the_end_stop_is_a_measurement_not_a_failure(name, reading):
    ctrl = make_controller(name, P)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SolverFailureWarning)
        for k in range(5):
            u_c = ctrl.step(float(k), [3.0, 0.0, reading], 5.0)
            assert P.u_min <= u_c <= P.u_max
    assert ctrl.solver_failures == 0


@pytest.mark.parametrize("bad", [[np.nan, 0.0, 0.0], [1.0, np.inf, 0.0], [1.0, 0.0, np.nan]])
def test_a_nan_reading_is_an_error_not_a_silent_answer(bad):
    with pytest.raises(ValueError, match="finite"):
        make_controller("mccmpc", P).step(0.0, bad, 3.0)
