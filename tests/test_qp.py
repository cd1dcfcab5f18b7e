"""The QP boundary checks every answer against its problem before a controller sees it.

A backend's answer is used only when it has the problem's length, meets the bounds
within :data:`drifter.controllers.qp.FEASIBILITY_TOL` and is a KKT point within
:data:`drifter.controllers.qp.STATIONARITY_TOL`; otherwise the solve is a failure (``ok``
false, the warm start dropped), whatever status the backend gave.
"""

from __future__ import annotations

import numpy as np
import pytest

from drifter.controllers.qp import FEASIBILITY_TOL, DenseQP, QPResult, register_backend

# min (z0 - 2)^2 + (z1 + 2)^2  s.t.  -1 <= z <= 1, -0.5 <= z0 + z1 <= 0.5: optimum (1, -1),
# both upper/lower variable bounds active, the row inactive.
H = np.diag([2.0, 2.0])
F = np.array([-4.0, 4.0])
A = np.array([[1.0, 1.0]])
LOWER = np.array([-1.0, -1.0, -0.5])
UPPER = np.array([1.0, 1.0, 0.5])
OPTIMUM = np.array([1.0, -1.0])
DUALS = np.array([2.0, -2.0, 0.0])  # DAQP's convention: H z + f + [I; A]' lam = 0


def _answer(name: str, z, duals=None, ok: bool = True, status: str = "optimal") -> DenseQP:
    register_backend(name, lambda *args: QPResult(None if z is None else np.asarray(z, float), ok,
                                                  status, duals))
    return DenseQP(2, name)


def _solve(qp: DenseQP) -> QPResult:
    return qp.solve(H, F, LOWER, UPPER, A)


def test_daqp_answer_passes_the_checks():
    res = _solve(DenseQP(2))
    assert res.ok, res.status
    np.testing.assert_allclose(res.z, OPTIMUM, atol=1e-12)


@pytest.mark.parametrize("duals", [None, DUALS], ids=["without-duals", "with-duals"])
def test_a_right_answer_is_used_with_or_without_multipliers(duals):
    res = _solve(_answer("right", OPTIMUM, duals))
    assert res.ok, res.status


def test_a_bound_met_within_the_tolerance_is_met():
    res = _solve(_answer("near", OPTIMUM + 0.5 * FEASIBILITY_TOL))
    assert res.ok, res.status


@pytest.mark.parametrize(
    "z, duals, reason",
    [
        ([1.0], None, "length 1"),
        ([1.0, -1.0, 0.0], None, "length 3"),
        ([[1.0, -1.0]], None, "shape"),
        ([1e9, -1e9], None, "outside its bounds"),
        ([1.0 + 1e-3, -1.0], None, "outside its bounds"),
        ([0.0, 0.0], None, "not a minimum"),           # feasible, interior, gradient (-4, 4)
        ([0.5, -0.5], np.zeros(3), "not a minimum"),     # multipliers that do not balance it
        (OPTIMUM, -DUALS, "multiplier"),                 # balanced by the wrong sides' bounds
        (OPTIMUM, np.zeros(4), "multipliers"),           # duals of another problem
    ],
    ids=["short", "long", "2-d", "huge", "past-a-bound", "interior", "unbalanced", "wrong-sign",
         "dual-length"],
)
def test_a_wrong_optimal_answer_is_a_failure(z, duals, reason):
    qp = _answer("wrong", z, duals)
    qp.duals = DUALS  # a warm start from an earlier solve
    res = _solve(qp)
    assert not res.ok and res.z is None
    assert reason in res.status and "wrong" in res.status
    assert qp.duals is None  # the failed answer does not seed the next solve


def test_an_infeasible_problem_stays_a_failure_with_its_status():
    res = _solve(_answer("infeasible", None, ok=False, status="infeasible"))
    assert not res.ok and res.status == "infeasible"
