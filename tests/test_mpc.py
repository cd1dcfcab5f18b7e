"""Conventional MPC (direction-switched and conservative): dives, bounds, fallback."""

import math

import numpy as np
import pytest

from drifter.controllers import make_controller
from drifter.metrics import settling_time
from drifter.params import DrifterParams
from drifter.plant import Plant
from drifter.simulate import simulate

P = DrifterParams()


@pytest.mark.parametrize("name", ["mpc", "mpc-conservative"])
@pytest.mark.parametrize("r,duration", [(3.0, 300.0), (10.0, 400.0)])
def test_dive_settles_inside_bounds(name, r, duration):
    res = simulate(make_controller(name, P), r, duration, plant=Plant(P))
    assert np.all(np.isfinite(res.x))
    assert res.depth.min() >= 0.0 and res.depth.max() <= 1.25 * r
    assert math.isfinite(settling_time(res.t, res.depth, r, band=0.02))
    u_c = res.u_c[:-1]
    assert np.all((u_c >= P.u_min) & (u_c <= P.u_max))


def test_conservative_submodel_moves_no_faster_than_the_valve():
    """The fixed valve submodel bounds every move by the valve's rate, in both directions."""
    ctrl = make_controller("mpc-conservative", P)
    res = simulate(ctrl, 10.0, 150.0)
    moves = np.abs(np.diff(np.concatenate([[0.0], res.u_c[:-1]])))
    rates = np.array([P.valve_rate(d) for d in res.depth[:-1]])
    assert np.all(moves <= rates + 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mpc", "mpc-conservative"])
def test_defaults_are_what_the_sweep_picks(name):
    """``drifter tune mpc`` / ``mpc-conservative`` must give the defaults (on a sub-grid)."""
    from drifter.controllers import make_controller
    from drifter.tuning.grid import MPC_GRID, tune_mpc

    # The full grid (100 settings x 4 runs, ~25 s per variant) is ``drifter tune``'s;
    # here the sub-grid around the picks, still with the paper's largest Np (30), which
    # must fail the ascents, so the pick is made by the ascent criterion.
    grid = {"Np": (30, 60, 90), "Nc": (7, 10), "R": (0.2, 0.6, 1.0)}
    assert all(set(v) <= set(MPC_GRID[k]) for k, v in grid.items())
    best, rows = tune_mpc(name, P, progress=False, grid=grid)
    defaults = make_controller(name, P).settings()
    assert best == {k: defaults[k] for k in ("Np", "Nc", "R")}
    assert not any(r["ascents_ok"] for r in rows if r["Np"] == 30)
    assert all(r["admissible"] == (r["ascents_ok"] and r["max_overshoot_pct"] <= 25.0)
               for r in rows)
