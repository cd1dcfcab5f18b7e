"""What drifter refuses when it reads an input (docs/refusals.md): at once, with the key and
the limit named, never a traceback, a hang or a silent wrong answer."""

from __future__ import annotations

import os
import re
import stat
import time

import pytest

from drifter import DrifterParams, make_controller
from drifter.campaign.spec import MAX_RUNS, CampaignSpec
from drifter.cli import main
from drifter.controllers.incremental import MAX_HORIZON
from drifter.controllers.qp import MAX_QP_VARIABLES
from drifter.io import write_toml
from drifter.missions.mission import MAX_MISSION_SEGMENTS, Mission
from drifter.options import MAX_DT, MIN_TIME_STEP
from drifter.sea import Turbulence
from drifter.simulate import MAX_SERIES_BYTES


def _campaign(**table):
    return CampaignSpec.from_mapping({"campaign": {"controllers": ["pid"], "setpoints": [3.0],
                                                   "estimator": "none", **table}})


def _refused_fast(build, *words):
    start = time.perf_counter()
    with pytest.raises(ValueError) as error:
        build()
    assert time.perf_counter() - start < 5.0, "refused only after the work was tried"
    for word in words:
        assert word in str(error.value), str(error.value)
    return str(error.value)


# -- 12: sizes -----------------------------------------------------------------------------


def test_a_billion_seeds_are_refused_when_the_spec_is_read():
    _refused_fast(lambda: _campaign(seeds=1_000_000_000), "campaign.seeds", "MAX_RUNS", f"{MAX_RUNS:,}")


def test_a_campaign_of_more_runs_than_the_limit_is_refused():
    setpoints = [float(r) for r in range(1, 11)]
    _refused_fast(lambda: _campaign(setpoints=setpoints, seeds=MAX_RUNS // 10 + 1), "runs", "MAX_RUNS")


def test_a_billion_repeats_of_a_mission_are_refused_at_once():
    _refused_fast(lambda: Mission.from_mapping({"segments": [{"depth": 5.0, "duration": 60.0}],
                                                "repeat": 1_000_000_000}),
                  "'repeat'", "MAX_MISSION_SEGMENTS", f"{MAX_MISSION_SEGMENTS:,}")


@pytest.mark.parametrize("name, options, key, limit", [
    ("mpc", {"Np": 100_000_000}, "Np", "MAX_HORIZON"),
    ("mccmpc", {"Np": MAX_HORIZON + 1, "Nc": 10}, "Np", "MAX_HORIZON"),
    ("mpc", {"Np": MAX_HORIZON, "Nc": MAX_QP_VARIABLES + 1}, "Nc", "MAX_QP_VARIABLES"),
    ("rate-mpc", {"horizon": 100_000_000}, "horizon", "MAX_QP_VARIABLES"),
    ("rate-nlp", {"horizon": MAX_QP_VARIABLES, "coarse": 15}, "horizon", "MAX_QP_VARIABLES"),
])
def test_a_horizon_past_the_limit_is_refused_when_the_controller_is_made(name, options, key, limit):
    _refused_fast(lambda: make_controller(name, DrifterParams(), **options), key, limit)


def test_the_largest_horizons_allowed_still_build():
    make_controller("mpc", DrifterParams(), Np=MAX_HORIZON, Nc=10)
    make_controller("rate-mpc", DrifterParams(), horizon=MAX_QP_VARIABLES - 16, coarse=15)


@pytest.mark.parametrize("dt", [MAX_DT * 1.01, 1e6, MIN_TIME_STEP / 2, 1e-9])
def test_a_sample_time_out_of_range_is_refused_by_every_option_set(dt):
    for build in (lambda: make_controller("pid", DrifterParams(), dt=dt),
                  lambda: _campaign(dt=dt, duration=max(800.0, 4 * dt), window=max(200.0, dt))):
        _refused_fast(build, "'dt'", "MAX_DT" if dt > 1 else "MIN_TIME_STEP")


def test_a_turbulence_knot_step_below_the_shortest_time_step_is_refused():
    _refused_fast(lambda: Turbulence(step=1e-9), "'step'", "MIN_TIME_STEP")


def test_a_campaign_run_longer_than_the_series_limit_is_refused_when_read():
    _refused_fast(lambda: _campaign(duration=1e12), "campaign", "MAX_SERIES_BYTES")
    n = MAX_SERIES_BYTES // (8 * 30)  # fits: under the limit by the widest run's columns
    _campaign(duration=float(n // 2))


def test_a_campaign_whose_every_run_failed_exits_1(tmp_path, capsys):
    # end stops drawn below the neutral offset: no such drifter can be built (each run raises)
    table = {"controllers": ["pid"], "setpoints": [3.0], "duration": 60.0, "window": 20.0,
             "estimator": "none", "drifter": {"neutral_offset": 300.0}, "perturb": {"u_max": 0.5}}
    spec = CampaignSpec.from_mapping({"campaign": {**table, "seeds": 40}})
    doomed = [s for s in spec.seeds if spec.draws(s)["u_max"] <= 300.0][:3]
    write_toml(tmp_path / "spec.toml", {"campaign": {**table, "seeds": doomed}})
    argv = ["campaign", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "c"), "--workers", "1",
            "--quiet"]
    assert len(doomed) == 3 and main(argv) == 1
    err = capsys.readouterr().err
    assert "every run failed" in err and "3" in err


def test_simulate_refuses_a_dt_past_the_limit_on_the_command_line(tmp_path, capsys):
    assert main(["simulate", "--setpoint", "3", "--dt", "1e6", "--duration", "2e6",
                 "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "MAX_DT" in err



# -- 13: names that become file names ------------------------------------------------------


def _scenario_file(folder, name):
    path = folder / "mine.toml"
    write_toml(path, {"scenario": {"name": name, "settle": 0.0,
                                   "mission": {"segments": [{"depth": 2.0, "duration": 30.0}]}}})
    return path


@pytest.mark.parametrize("name", ["../../escaped/pwn", "/tmp/drifter-escaped-pwn", "a/b", "..", ".hidden",
                                  "x" * 65, "tab\there", ""])
def test_a_scenario_name_that_is_no_file_name_is_refused(tmp_path, capsys, name):
    path = _scenario_file(tmp_path, name)
    out = tmp_path / "deep" / "out"
    assert main(["scenario", str(path), "--controller", "pid", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'name'" in err
    written = [p for p in tmp_path.rglob("*") if p.is_file() and p != path]
    assert written == [] and not (tmp_path / "escaped").exists()


@pytest.mark.parametrize("name", ["my-sea", "Sea_2.v1", "coastal sea"])
def test_a_plain_scenario_name_writes_under_out(tmp_path, name):
    out = tmp_path / "out"
    path = _scenario_file(tmp_path, name)
    assert main(["scenario", str(path), "--controller", "pid", "--out", str(out)]) == 0
    files = sorted(p for p in tmp_path.rglob("*") if p.is_file() and p.name != "mine.toml")
    assert files and all(out in p.parents for p in files)
    assert any(p.name.startswith(f"{name}_pid_") for p in files)


@pytest.mark.parametrize("budget", ["0", "-5", "nan", "inf", "many"])
def test_a_starts_budget_that_is_no_rate_is_refused(tmp_path, capsys, budget):
    path = _scenario_file(tmp_path, "budget")
    with pytest.raises(SystemExit) as stop:
        main(["scenario", str(path), "--starts-per-hour", budget, "--out", str(tmp_path / "out")])
    assert stop.value.code == 2 and "--starts-per-hour" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_scenario_run_under_a_starts_budget_records_it_and_is_judged_by_it(tmp_path, capsys):
    out = tmp_path / "out"
    path = _scenario_file(tmp_path, "budget")
    assert main(["scenario", str(path), "--starts-per-hour", "30", "--out", str(out)]) == 0
    (meta,) = out.rglob("budget_rate-mpc_default.toml")
    assert "starts_per_hour = 30.0" in meta.read_text()
    (line,) = [row for row in capsys.readouterr().out.splitlines() if row.startswith("starts_per_h")]
    assert line.endswith("(budget 30: goal <= 33)")


def test_a_campaign_refuses_a_scenario_whose_name_is_a_path(tmp_path):
    path = _scenario_file(tmp_path, "../x")
    _refused_fast(lambda: _campaign(scenarios=[str(path)], estimator="ekf"), "campaign.scenarios", "'name'")


@pytest.mark.parametrize("name", ["../up", "/abs", "a/b", "..", ""])
def test_an_output_name_from_an_input_stays_in_its_folder(tmp_path, name):
    from drifter.commands.common import output_in

    _refused_fast(lambda: output_in(tmp_path, name), "not a plain file name")
    assert output_in(tmp_path, "pid_r3") == tmp_path / "pid_r3"


# -- 14: outputs follow the umask -----------------------------------------------------------


@pytest.fixture(params=[0o022, 0o027, 0o077])
def umask(request):
    previous = os.umask(request.param)
    yield request.param
    os.umask(previous)


def test_written_files_and_report_folders_follow_the_umask(tmp_path, umask):
    from drifter.experiments.reproduce.folder import staged_folder
    from drifter.io import atomic_path, write_json

    assert stat.S_IMODE(write_json(tmp_path / "a.json", {"x": 1}).stat().st_mode) == 0o666 & ~umask
    with atomic_path(tmp_path / "b.png") as tmp:
        tmp.write_bytes(b"png")
    assert stat.S_IMODE((tmp_path / "b.png").stat().st_mode) == 0o666 & ~umask
    with staged_folder(tmp_path / "report") as folder:
        write_json(folder / "report.md", "done")
    assert stat.S_IMODE((tmp_path / "report").stat().st_mode) == 0o777 & ~umask
    assert stat.S_IMODE((tmp_path / "report" / "report.md").stat().st_mode) == 0o666 & ~umask


def test_a_simulate_output_can_be_shared(tmp_path, umask):
    assert main(["simulate", "--setpoint", "3", "--duration", "20", "--out", str(tmp_path / "out")]) == 0
    for path in (tmp_path / "out").iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path


# -- 17: messages that name what was wrong ----------------------------------------------------


def _one_line_error(capsys, argv, *words, code=1):
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    for word in words:
        assert word in err, err
    return err


def test_table_refuses_a_setpoint_that_is_no_dive_before_running(capsys):
    err = _one_line_error(capsys, ["table", "--controllers", "pid", "--setpoints", "0"], "--setpoints",
                          "max_depth")
    assert "np.float64" not in err


@pytest.mark.parametrize("command", [["scenario", "still"], ["scenarios"], ["experiment", "--out", "x"],
                                     ["sim-server", "--port", "0"]])
def test_a_negative_seed_names_the_option(capsys, command):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--seed", "-1"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--seed" in err and ">= 0" in err


def _log(path, t, depth, actuator):
    path.write_text("t,depth,actuator\n" + "".join(f"{a!r},{d!r},{u!r}\n" for a, d, u in
                                                    zip(t, depth, actuator, strict=True)))
    return path


def test_identify_refuses_a_log_that_never_moves_in_words(tmp_path, capsys):
    t = [float(k) for k in range(300)]
    log = _log(tmp_path / "still.csv", t, [5.0] * 300, [10.0] * 300)
    _one_line_error(capsys, ["identify", str(log), "-o", str(tmp_path / "p.toml"), "--no-plot"],
                    "depth is the same at every sample", "never moves")


def test_identify_refuses_a_log_whose_samples_are_closer_than_the_limit(tmp_path, capsys):
    from drifter.logs import MIN_SPACING

    t = [k * 1e-300 for k in range(300)]
    log = _log(tmp_path / "tiny.csv", t, [5.0 + 0.01 * k for k in range(300)],
               [10.0 + k for k in range(300)])
    _one_line_error(capsys, ["identify", str(log), "-o", str(tmp_path / "p.toml"), "--no-plot"],
                    "'t'", "MIN_SPACING", f"{MIN_SPACING:g}")


def test_a_scenario_goal_that_is_no_number_names_the_key(tmp_path):
    from drifter.missions.scenario import load_scenario

    path = tmp_path / "goal.toml"
    write_toml(path, {"scenario": {"mission": "hold-10m-1h", "goal": {"p95_m": "x"}}})
    _refused_fast(lambda: load_scenario(path), "goal", "p95_m", "'x'")


def test_a_toml_nested_past_the_limit_is_a_clear_error(tmp_path, capsys):
    from drifter.io import MAX_TOML_DEPTH

    deep = tmp_path / "deep.toml"
    deep.write_text("[drifter]\nk = " + "[" * 500 + "]" * 500 + "\n")
    _one_line_error(capsys, ["simulate", "--setpoint", "3", "--params", str(deep), "--out", str(tmp_path)],
                    str(deep), "MAX_TOML_DEPTH")
    nested = tmp_path / "nested.toml"
    nested.write_text("[drifter]\nk = " + "[" * (MAX_TOML_DEPTH + 1) + "]" * (MAX_TOML_DEPTH + 1) + "\n")
    _one_line_error(capsys, ["simulate", "--setpoint", "3", "--params", str(nested), "--out",
                             str(tmp_path)], "MAX_TOML_DEPTH")


def test_simulate_says_not_settled_in_words_as_table_does(tmp_path, capsys):
    assert main(["simulate", "--setpoint", "30", "--duration", "20", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "not settled within 20 s" in out
    assert not any(line.split()[-1] == "inf" for line in out.splitlines() if line.strip())


# -- the page ---------------------------------------------------------------------------------


def _page_limits():
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "refusals.md").read_text()
    return re.findall(r"^\| `(drifter\.[\w.]+)\.([A-Z_]+)` \| `?([^|`]+?)`? \|", page, re.M)


def test_the_refusals_page_states_every_limit_as_its_constant():
    import importlib

    rows = _page_limits()
    assert len(rows) >= 13
    for module, name, shown in rows:
        value = getattr(importlib.import_module(module), name)
        if isinstance(value, re.Pattern):
            assert shown == value.pattern, name
        else:
            assert float(shown) == value, (name, shown, value)


def test_every_limit_constant_is_on_the_refusals_page():
    import importlib

    listed = {(module, name) for module, name, _ in _page_limits()}
    not_limits = {"MIN_MOVE"}  # a controller option's default, not a refusal
    for module in ("drifter.options", "drifter.simulate", "drifter.controllers.incremental",
                   "drifter.controllers.qp", "drifter.campaign.spec", "drifter.missions.mission",
                   "drifter.io", "drifter.logs"):
        names = [n for n in dir(importlib.import_module(module)) if n.startswith(("MAX_", "MIN_"))
                 or n.endswith("_TOL")]
        for name in names:
            if name in getattr(importlib.import_module(module), "__all__", []) and name not in not_limits:
                assert (module, name) in listed, f"{module}.{name} is not on docs/refusals.md"
