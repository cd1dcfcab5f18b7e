"""MCCMPC: prediction matrices, the three QPs (constraints, two solvers), complementarity,
dives on the exact plant, the literal reading, and the documented fallback."""

import math
import warnings

import numpy as np
import pytest

from drifter.controllers import make_controller
from drifter.controllers.incremental import (
    CondensedCost,
    augment,
    cumulative_matrix,
    prediction_matrices,
)
from drifter.controllers.mccmpc import MCCMPC
from drifter.controllers.qp import available_solvers, solve_qp
from drifter.metrics import settling_time
from drifter.params import DrifterParams
from drifter.plant import Plant
from drifter.simulate import simulate

P = DrifterParams()


def test_prediction_matrices_reproduce_the_augmented_model():
    rng = np.random.default_rng(3)
    Ad = np.eye(3) + 0.1 * rng.standard_normal((3, 3))
    Bd = rng.standard_normal((3, 2))
    A, B = augment(Ad, Bd)
    Np, Nc = 12, 4
    F, Phi = prediction_matrices(A, B, Np, Nc)
    xi = rng.standard_normal(4)
    dU = rng.standard_normal((Nc, 2))
    y, s = [], xi.copy()
    for k in range(Np):
        s = A @ s + B @ (dU[k] if k < Nc else np.zeros(2))
        y.append(s[3])
    np.testing.assert_allclose(F @ xi + Phi @ dU.ravel(), y, rtol=1e-12, atol=1e-12)
    # the output row of the augmented model accumulates depth increments: y(k+1) = y + dd(k+1)
    x_prev, x = rng.standard_normal(3), rng.standard_normal(3)
    u_prev, u = rng.standard_normal(2), rng.standard_normal(2)
    nxt = A @ np.append(x - x_prev, x[0]) + B @ (u - u_prev)
    assert nxt[3] == pytest.approx(x[0] + (Ad @ (x - x_prev) + Bd @ (u - u_prev))[0])


def _states_of_a_dive(r=10.0, n=80):
    """States met by MCCMPC in a dive, with the controller memory at each."""
    ctrl = MCCMPC(P)
    plant = Plant(P)
    x = np.zeros(3)
    out = []
    for _ in range(n):
        prob = ctrl.problem(x, r)
        out.append((x.copy(), prob))
        sol = ctrl.solve(prob)
        ctrl.commit(x, sol)
        x = plant.step(x, sol.u_c, 1.0)
    return ctrl, out


def _case_qp(prob, case):
    Phi = prob.Phi_p if case == "a" else prob.Phi_v
    u_prev = prob.u_prev_p if case == "a" else prob.u_prev_v
    lo, hi = (prob.u_min, prob.x3) if case == "a" else (prob.x3, prob.u_max)
    n = prob.Nc
    cost = CondensedCost.build(Phi, prob.e0, prob.R)
    A = np.vstack([np.eye(n), cumulative_matrix(n)])
    lb = np.concatenate([np.full(n, -prob.rate_down), np.full(n, lo - u_prev)])
    ub = np.concatenate([np.full(n, prob.rate_up), np.full(n, hi - u_prev)])
    return cost, A, lb, ub


def test_qp_solutions_satisfy_constraints_and_solvers_agree():
    ctrl, states = _states_of_a_dive()
    assert "quadprog" in available_solvers(), "quadprog is the cross-check (test extra)"
    for _, prob in states[::4]:
        sol = ctrl.solve(prob)
        for case in ("a", "b"):
            cost, A, lb, ub = _case_qp(prob, case)
            ref = solve_qp(cost.H, cost.f, A, lb, ub, solver="daqp")
            assert ref.ok
            Az = A @ ref.z
            assert np.all(Az >= lb - 1e-9) and np.all(Az <= ub + 1e-9)
            alt = solve_qp(cost.H, cost.f, A, lb, ub, solver="quadprog")
            assert alt.ok
            np.testing.assert_allclose(alt.z, ref.z, atol=1e-6)
            # the controller's own (direct DAQP) answer is the same optimum
            assert sol.costs[case] == pytest.approx(cost.cost(ref.z), rel=1e-9, abs=1e-9)
        assert sol.costs[sol.case] == min(sol.costs.values())


def test_case_c_is_never_better_than_a_or_b():
    """c is the intersection of a's and b's feasible sets: its cost bounds theirs."""
    ctrl, states = _states_of_a_dive(3.0, 60)
    for _, prob in states:
        costs = ctrl.solve(prob).costs
        assert costs["a"] <= costs["c"] + 1e-9 and costs["b"] <= costs["c"] + 1e-9


@pytest.mark.parametrize("r,duration", [(3.0, 300.0), (10.0, 400.0)])
def test_dive_settles_inside_bounds_with_one_direction_per_step(r, duration):
    ctrl = make_controller("mccmpc", P)
    issued = []
    original = ctrl.solve

    def recording(prob):
        sol = original(prob)
        issued.append((prob.x3, sol))
        return sol

    ctrl.solve = recording
    res = simulate(ctrl, r, duration, plant=Plant(P))
    assert np.all(np.isfinite(res.x))
    assert res.depth.min() >= 0.0 and res.depth.max() <= 1.25 * r
    assert math.isfinite(settling_time(res.t, res.depth, r, band=0.02))
    assert abs(res.depth[-1] - r) < 0.02 * r
    for x3, sol in issued:
        assert (sol.u_v - x3) * (sol.u_p - x3) == 0.0  # eq. (11) holds exactly
        assert sol.u_v >= x3 >= sol.u_p
        if sol.case == "a":
            assert sol.u_c <= x3
        elif sol.case == "b":
            assert sol.u_c >= x3
        else:
            assert sol.u_c == x3
    # never both devices in one sample, and every target is reached within its sample
    n = len(res.u_c) - 1
    assert np.all(res.pump_time[:n] * res.valve_time[:n] == 0.0)
    np.testing.assert_allclose(res.actuator[1:], res.u_c[:n], atol=1e-9)


def test_literal_reading_runs_without_errors_or_nan():
    ctrl = make_controller("mccmpc", P, literal=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = simulate(ctrl, 3.0, 120.0)
    assert ctrl.name == "mccmpc" and ctrl.settings()["literal"] is True
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u_c[:-1]))


@pytest.mark.slow
def test_defaults_are_what_the_tuning_procedure_picks():
    """``drifter tune mccmpc`` (Sec. IV-B procedure) must reproduce the module's defaults."""
    from drifter.controllers.mccmpc import MCCMPCOptions
    from drifter.tuning.grid import NC_RANGE, NP_RANGE, R_GRID, tune_mccmpc

    defaults = MCCMPCOptions()
    best, rows, _ = tune_mccmpc(P, progress=False)
    assert best == {"Np": defaults.Np, "Nc": defaults.Nc, "R": defaults.R}
    DEFAULT_NC = defaults.Nc
    assert len(rows) == len(R_GRID) + len(NP_RANGE) + len(NC_RANGE)
    # The pick is acceptable on the dive and on both ascents (none surfaces).
    pick = [row for row in rows if row["step"].startswith("3 ") and row["Nc"] == DEFAULT_NC]
    assert pick[0]["ok"] and pick[0]["os_10to2_pct"] < 25.0 and pick[0]["os_10to5_pct"] < 100.0


def test_table_command_runs_with_controller_options(capsys):
    from drifter.cli import main
    from drifter.commands.common import parse_options

    assert parse_options(["mccmpc.literal=true", "mccmpc.R=0.5", "mpc.Nc=4"]) == {
        "mccmpc": {"literal": True, "R": 0.5}, "mpc": {"Nc": 4}}
    with pytest.raises(ValueError, match="NAME.KEY=VALUE"):
        parse_options(["literal=true"])
    with pytest.raises(ValueError, match="number or true/false"):
        parse_options(["mccmpc.R=big"])
    assert main(["table", "--controllers", "mccmpc", "--setpoints", "2", "--duration", "150",
                 "--window", "50"]) == 0
    out = capsys.readouterr().out
    assert "| mccmpc | 2 |" in out and "settling_time:" in out


def test_a_descents_horizon_follows_the_pumps_braking_and_an_ascent_keeps_np():
    p = DrifterParams()
    c = make_controller("mccmpc", p, descent_factor=1.75)
    # 1.75 Np f(r) / k_p: 25.9 -> 26 samples to 3 m, 39.7 -> 40 to 10 m (a pump 4.7x, 3.1x the valve).
    assert c.horizon(np.array([0.0, 0.0, 0.0]), 3.0) == 26
    assert c.horizon(np.array([2.0, 0.0, 0.0]), 10.0) == 40
    assert c.problem(np.array([2.0, 0.0, 0.0]), 10.0).e0.size == 40
    assert c.horizon(np.array([10.0, 0.0, 0.0]), 2.0) == c.Np == 70  # an ascent
    slow_pump = make_controller("mccmpc", p.replace(k_p=2.0), descent_factor=1.75)
    assert slow_pump.horizon(np.zeros(3), 3.0) == 70  # braked as slowly as an ascent: Np
    assert make_controller("mccmpc", p, descent_factor=0.1).horizon(np.zeros(3), 3.0) == 10  # >= Nc
    assert make_controller("mccmpc", p).horizon(np.zeros(3), 5.0) == 70  # the default: Np


def test_the_pilots_mccmpc_lands_a_dive_on_noisy_readings_near_the_time_optimal():
    # Through the pilot (its descent_factor = 1.75), an unknown offset of 30 units, 1 cm noise: the 5 %
    # settling within the time-optimal one + 15 s and no more than 2 % overshoot; the paper's
    # 70-sample horizon took 22-27 s past it. A drifter whose pump is as slow as its valve keeps
    # the 70 samples going down (a fixed 30 overshot its dives by 11-37 %).
    from drifter import make_pilot
    from drifter.limits import minimum_time
    from drifter.metrics import overshoot
    from drifter.sensors import Sensors

    known, truth = DrifterParams(), DrifterParams(neutral_offset=30.0)
    for r in (3.0, 10.0):
        res = simulate(make_pilot("mccmpc", known), r, 300.0, params=truth, x0=[0.0, 0.0, 30.0],
                       sensors=Sensors.default(0))
        limit = minimum_time(r, 0.05, known).T
        assert settling_time(res.t, res.depth, r, 0.05, 0.0) <= limit + 15.0
        assert overshoot(res.depth, r, 0.0) <= 2.0
    slow = DrifterParams(k_p=2.0)
    res = simulate(make_pilot("mccmpc", slow), 10.0, 400.0, params=slow.replace(neutral_offset=30.0),
                   x0=[0.0, 0.0, 30.0], sensors=Sensors.default(0))
    assert overshoot(res.depth, 10.0, 0.0) <= 2.0
