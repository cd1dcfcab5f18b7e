"""Optuna tuning on a campaign objective: a known optimum, resuming from storage, the objective
expressions, the options file drifter simulate reads."""

import math
import re

import numpy as np
import pytest

from drifter.campaign.runner import run_in_memory
from drifter.campaign.spec import CampaignSpec
from drifter.cli import main
from drifter.io import read_toml
from drifter.result import Result
from drifter.tuning.study import Objective, Range, parse_range, tune

# PID on the true state: the RMSE falls with the gain while the actuator's travel grows with
# it, so their weighted sum has one minimum inside the range.
OBJECTIVE = Objective.parse("mean(rmse_m) + 0.01*mean(travel_unit)")
SPACE = {"kp": Range(0.5, 10.0, log=True)}


def small_spec():
    return CampaignSpec.from_mapping({"campaign": {
        "controllers": ["pid"], "setpoints": [3.0], "duration": 300.0, "window": 100.0, "estimator": "none"}})


def test_optuna_finds_the_optimum_of_a_small_problem():
    spec = small_spec()
    grid = np.geomspace(0.5, 10.0, 61)
    values = [OBJECTIVE(run_in_memory(spec.with_controller("pid", {"kp": kp}), workers=1), 300.0)
              for kp in grid]
    best = int(np.argmin(values))
    assert 0 < best < len(grid) - 1  # an interior optimum, not an end of the range
    outcome = tune(spec, "pid", OBJECTIVE, trials=25, space=SPACE, workers=1)
    assert outcome.best_value <= values[best] * 1.002
    assert grid[best - 1] <= outcome.best_options["kp"] <= grid[best + 1]
    assert outcome.trials[0]["kp"] == 2.3  # the defaults are tried first


def test_study_resumes_from_its_storage_and_refuses_another_objective(tmp_path):
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    first = tune(small_spec(), "pid", OBJECTIVE, trials=4, storage=storage, space=SPACE, workers=1)
    again = tune(small_spec(), "pid", OBJECTIVE, trials=6, storage=storage, space=SPACE, workers=1)
    assert len(first.trials) == 4 and len(again.trials) == 6
    assert again.trials[:4] == first.trials and again.best_value <= first.best_value
    with pytest.raises(ValueError, match="tunes another objective"):
        tune(small_spec(), "pid", Objective.parse("settling"), trials=6, storage=storage, space=SPACE)


def test_objective_statistics():
    rows = [{"status": "ok", "settling_2pct_s": 40.0, "overshoot_pct": 1.0},
            {"status": "ok", "settling_2pct_s": math.inf, "overshoot_pct": 3.0},
            {"status": "error", "settling_2pct_s": None, "overshoot_pct": None}]
    # a run that never settled counts as settling at the end of the run (200 s)
    assert Objective.parse("median(settling_2pct_s)")(rows, 200.0) == 120.0
    weighted = Objective.parse("2*max(overshoot_pct) + 100*mean(failed)")
    assert weighted(rows, 200.0) == pytest.approx(6 + 100 / 3)
    assert Objective.parse("p50(overshoot_pct)")(rows, 200.0) == 2.0
    assert Objective.parse("mean(overshoot_pct)")(rows[2:], 200.0) == math.inf


@pytest.mark.parametrize("text, message", [("median(settle)", "column 'settle'"),
                                           ("2*avg(rmse_m)", "is not [WEIGHT*]STAT(COLUMN)")])
def test_bad_objective_is_explained(text, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Objective.parse(text)


def test_parse_range():
    assert parse_range("Np=20:80:int") == ("Np", Range(20, 80, integer=True))
    assert parse_range("R=0.1:10:log") == ("R", Range(0.1, 10.0, log=True))
    with pytest.raises(ValueError, match="NAME=LOW:HIGH"):
        parse_range("R=0.1")


def test_cli_writes_options_that_simulate_takes(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('[campaign]\ncontrollers = ["pid"]\nsetpoints = [3.0]\nduration = 300.0\n'
                    'window = 100.0\nestimator = "none"\n')
    out = tmp_path / "tune"
    assert main(["tune", "--optuna", "pid", "--trials", "3", "--spec", str(spec), "--param", "kp=0.5:10:log",
                 "--objective", "mean(rmse_m) + 0.01*mean(travel_unit)", "--workers", "1",
                 "--out", str(out)]) == 0
    best = read_toml(out / "pid.toml")["pid"]
    assert set(best) == {"kp"} and "--options" in capsys.readouterr().out
    assert main(["simulate", "--controller", "pid", "--setpoint", "3", "--duration", "50",
                 "--options", str(out / "pid.toml"), "--out", str(tmp_path / "sim")]) == 0
    assert Result.load(tmp_path / "sim" / "pid_r3").meta["controller"]["kp"] == best["kp"]
    assert main(["simulate", "--controller", "pid", "--setpoint", "3", "--duration", "50", "--set", "kp=4",
                 "--options", str(out / "pid.toml"), "--out", str(tmp_path / "sim")]) == 0
    assert Result.load(tmp_path / "sim" / "pid_r3").meta["controller"]["kp"] == 4.0
    assert main(["simulate", "--controller", "mpc", "--setpoint", "3", "--options", str(out / "pid.toml"),
                 "--out", str(tmp_path / "sim")]) == 1
    assert "no [mpc] table" in capsys.readouterr().err
