"""The paper's own tuning procedure (dives only, Np 20..30) picks the settings reproduce uses."""

from drifter.params import DrifterParams
from drifter.tuning.grid import PAPER_MPC_GRID, PAPER_PROCEDURE_PICKS, tune_mccmpc, tune_mpc


def test_paper_mccmpc_procedure_picks_what_reproduce_runs():
    best, rows, _ = tune_mccmpc(DrifterParams(), progress=False, paper=True)
    assert best == PAPER_PROCEDURE_PICKS["mccmpc"]
    assert all(20 <= row["Np"] <= 30 for row in rows)
    picked = [row for row in rows if row["step"].startswith("3") and
              all(row[k] == v for k, v in best.items())]
    assert picked[0]["overshoot_pct"] <= 2.0  # "acceptable", the procedure's criterion


def test_paper_mpc_sweep_picks_what_reproduce_runs():
    # a sub-grid of the paper's ranges around the pick; the full sweep is `drifter tune mpc --paper`
    grid = {"Np": (20, 25, 30), "Nc": (7, 10), "R": (0.2, 0.6)}
    assert all(set(v) <= set(PAPER_MPC_GRID[k]) for k, v in grid.items())
    best, rows = tune_mpc("mpc", DrifterParams(), progress=False, grid=grid, paper=True)
    assert best == PAPER_PROCEDURE_PICKS["mpc"]
    assert all("ts_10to5_s" not in row for row in rows)  # dives only, as the paper
