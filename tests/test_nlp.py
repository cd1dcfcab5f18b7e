"""The generic-NLP MCCMPC step: feasible, never better than the three-QP optimum."""

import numpy as np
import pytest

from drifter.controllers.mccmpc import MCCMPC
from drifter.controllers.nlp import ComplementarityNLP
from drifter.experiments.compute_time import compute_time_comparison
from drifter.params import DrifterParams
from drifter.plant import Plant

P = DrifterParams()


def _problems(r=10.0, n=60, every=5):
    ctrl = MCCMPC(P)
    plant = Plant(P)
    x = np.zeros(3)
    out = []
    for k in range(n):
        prob = ctrl.problem(x, r)
        sol = ctrl.solve(prob)
        if k % every == 0:
            out.append((prob, sol))
        ctrl.commit(x, sol)
        x = plant.step(x, sol.u_c, 1.0)
    return ctrl, out


@pytest.mark.parametrize("method", ["ipopt", "slsqp"])
def test_nlp_is_feasible_and_never_beats_the_three_qps(method):
    ctrl, probs = _problems()
    nlp = ComplementarityNLP(ctrl.Nc, method)
    solved = 0
    for prob, sol in probs:
        best = min(sol.costs.values())
        res = nlp.solve(prob)
        if not res.ok:
            continue
        solved += 1
        # feasible for the same constraints (checked in solve), complementarity included
        s_v = np.sum(prob.u_prev_v + np.cumsum(res.dU_v) - prob.x3)
        s_p = np.sum(prob.x3 - prob.u_prev_p - np.cumsum(res.dU_p))
        assert s_v >= -1e-6 and s_p >= -1e-6 and abs(s_v * s_p) <= 1e-6 * max(1, s_v + s_p)
        assert res.cost >= best - 1e-6 * max(1.0, best)
    assert solved >= len(probs) // 2


def test_time_comparison_reports_both_solvers_on_the_same_states():
    out = compute_time_comparison(setpoint=3.0, duration=8.0)
    assert out["mccmpc_s"].shape == out["nlp_s"].shape == (8,)
    assert np.all(out["mccmpc_s"] > 0) and np.all(out["nlp_s"] > 0)
    ok = out["nlp_ok"]
    assert np.all(out["cost_nlp"][ok] >= out["cost_qp"][ok] - 1e-6 * np.maximum(1, out["cost_qp"][ok]))
    assert out["ratio_median"] == pytest.approx(out["nlp_median_s"] / out["mccmpc_median_s"])


def test_wrong_horizon_is_refused():
    ctrl, probs = _problems(n=1)
    with pytest.raises(ValueError, match="Nc"):
        ComplementarityNLP(ctrl.Nc + 1).solve(probs[0][0])


def test_restored_memory_rebuilds_the_same_problem():
    ctrl, _ = _problems(n=5)
    x = np.array([1.0, 0.05, 6.0])
    snapshot = ctrl.memory()
    first = ctrl.problem(x, 4.0)
    ctrl.commit(x, ctrl.solve(first))
    ctrl.restore(snapshot)
    again = ctrl.problem(x, 4.0)
    np.testing.assert_array_equal(first.e0, again.e0)
    np.testing.assert_array_equal(first.Phi_v, again.Phi_v)
