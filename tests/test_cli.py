import argparse
import json
import re

import numpy as np
import pytest

from drifter import __version__
from drifter.cli import build_parser, main
from drifter.simulate import Result


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_simulate_writes_series_metrics_plot(tmp_path, capsys):
    assert main(["simulate", "--controller", "pid", "--setpoint", "3", "--duration", "200",
                 "--out", str(tmp_path)]) == 0
    result = Result.load(tmp_path / "pid_r3.csv")
    assert len(result.t) == 201 and result.t[-1] == 200.0
    assert np.all(result.depth >= 0)
    metrics = json.loads((tmp_path / "pid_r3.metrics.json").read_text())["metrics"]
    # the printed overshoot is the one computed from the saved series
    assert metrics["overshoot_pct"] == pytest.approx(max(0.0, result.depth.max() - 3) / 3 * 100)
    assert (tmp_path / "pid_r3.png").stat().st_size > 10_000
    assert "overshoot_pct" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--controller", "nope", "--setpoint", "3"], "unknown controller"),
        (["simulate", "--setpoint", "-3"], "setpoint"),
        (["simulate", "--setpoint", "3", "--dt", "0"], "dt"),
    ],
)
def test_bad_input_exits_with_message(tmp_path, capsys, argv, message):
    assert main([*argv, "--out", str(tmp_path)]) == 1
    assert message in capsys.readouterr().err


def test_unknown_params_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[drifter]\nk_q = 1.0\n")
    assert main(["simulate", "--setpoint", "3", "--params", str(bad), "--out", str(tmp_path)]) == 1
    assert "k_q" in capsys.readouterr().err


@pytest.mark.parametrize("module", __import__("drifter.commands", fromlist=["COMMANDS"]).COMMANDS)
def test_every_subcommand_help_shows_defaults(module, capsys):
    name = module.replace("_", "-")
    with pytest.raises(SystemExit) as exit_info:
        main([name, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert f"usage: drifter {name}" in text
    assert "%%" not in text
    # every option but --help shows its default; one without a value says what happens then
    sub = next(a for a in build_parser()._actions if a.choices and name in a.choices).choices[name]
    options = [a for a in sub._actions if a.option_strings and a.help and a.default is not argparse.SUPPRESS]
    valued = [a for a in options if a.default is not None]
    assert options and text.count("(default:") >= len(valued)
    for action in options:
        if action.default is None and not action.required:
            assert "default" in action.help or "none given" in action.help, action.option_strings
    assert "(default: None)" not in text


@pytest.mark.parametrize("argv", [["--help"], ["-h"], []])
def test_top_level_help_lists_every_command(argv, capsys):
    # A '%' in a subcommand's summary ("95 % intervals") must print as itself, not be read as a
    # format code by argparse.
    if argv:
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 0
    else:
        assert main(argv) == 2
    text = capsys.readouterr().out
    assert "usage: drifter" in text and "95 % intervals" in text and "%%" not in text
    for module in __import__("drifter.commands", fromlist=["COMMANDS"]).COMMANDS:
        assert module.replace("_", "-") in text


@pytest.mark.parametrize("module", ["sensing", "scenarios", "fault_table"])
def test_a_study_introduction_prints_as_whole_plain_sentences(module):
    # what drifter sensing-study, scenarios and fault-table print first: no Sphinx markup,
    # and a paragraph that announces a list ends with the list, not with its colon
    from drifter.report import introduction

    doc = __import__(f"drifter.experiments.{module}", fromlist=["__doc__"]).__doc__
    text = introduction(doc)
    for markup in (":func:", ":meth:", ":mod:", ":class:", ":data:", "``", "**", "`"):
        assert markup not in text, (markup, text)
    assert text.rstrip().endswith((".", ")")), text[-80:]


def test_a_title_alone_has_no_introduction():
    from drifter.report import introduction

    assert introduction("``drifter x``: one line.\n") == ""


@pytest.mark.parametrize("rst, plain", [
    (":func:`drifter.make_pilot`", "drifter.make_pilot"),
    (":class:`~drifter.estimators.ekf.EKFOptions` ``water = \"ou\"``", 'EKFOptions water = "ou"'),
    (":mod:`the sea <drifter.sea>`", "the sea"),
    ("the **detection** and ``x0 = [0, 0, 1]``", "the detection and x0 = [0, 0, 1]"),
    ("2 * 3 and *not* markup", "2 * 3 and not markup"),
])
def test_plain_text_strips_sphinx_markup(rst, plain):
    from drifter.report import plain_text

    assert plain_text(rst) == plain


def test_a_progress_bar_without_a_count_shows_its_time_and_an_empty_task_none(capsys):
    from drifter.commands.reporter import BarReporter

    bars = BarReporter()
    bars("figures", 0, None)
    bars.close()
    bars("nothing to do", 0, 0)
    bars.close()
    err = capsys.readouterr().err
    assert "figures" in err and "0it" not in err and "nothing to do" not in err


def test_the_campaign_summary_line_is_a_whole_sentence(tmp_path, capsys):
    from drifter.io import write_toml

    spec = tmp_path / "spec.toml"
    write_toml(spec, {"campaign": {"controllers": ["pid"], "setpoints": [3.0], "duration": 60.0,
                                   "window": 20.0, "estimator": "none"}})
    assert main(["campaign", str(spec), "--out", str(tmp_path / "c"), "--workers", "1", "--quiet"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.endswith("1 of 1 runs of the campaign done"), first


def _commands_without_params():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(name for name, p in sub.choices.items()
                  if not any("--params" in a.option_strings for a in p._actions))


def test_the_readme_names_every_command_that_takes_no_params():
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    sentence = next(p for p in readme.split("\n\n") if "--params my.toml" in p and "`--help`" in p)
    named = sorted(set(re.findall(r"`(?:drifter )?([a-z-]+)` takes? no `--params`", sentence)))
    assert named == _commands_without_params() == ["campaign-report", "sensing-study"], sentence


def test_campaign_params_is_the_drifter_of_a_spec_without_one(tmp_path, capsys):
    from drifter.io import read_toml, write_toml

    mine = tmp_path / "mine.toml"
    write_toml(mine, {"drifter": {"k": 20.0}})
    table = {"controllers": ["pid"], "setpoints": [3.0], "duration": 60.0, "window": 20.0,
             "estimator": "none"}
    write_toml(tmp_path / "spec.toml", {"campaign": table})
    argv = ["campaign", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "c"), "--workers", "1",
            "--quiet", "--params", str(mine)]
    assert main(argv) == 0
    assert read_toml(tmp_path / "c" / "spec.toml")["campaign"]["drifter"]["k"] == 20.0
    write_toml(tmp_path / "spec.toml", {"campaign": {**table, "drifter": {"k": 30.0}}})
    assert main([*argv, "--new"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[campaign.drifter]" in err and "--params" in err


def test_the_readme_first_command_output_is_ignored_by_git():
    from pathlib import Path

    root = Path(__file__).parents[1]
    ignored = (root / ".gitignore").read_text().split()
    assert "report/" in ignored and "drifter reproduce" in (root / "README.md").read_text()


def test_the_tradeoff_figure_is_written_whole(tmp_path):
    from drifter.report import save_tradeoff

    path = save_tradeoff({"still": ([30.0, 120.0, 20.0], [0.02, 0.01, 0.03]),
                          "waves": ([60.0, 300.0], [0.05, 0.02])}, tmp_path / "t.png", "trade-off")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and not list(tmp_path.glob("*.tmp*"))


def test_python_dash_m_drifter_is_the_command():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "drifter", "--help"], capture_output=True, text=True,
                          check=False)
    assert done.returncode == 0 and done.stdout.startswith("usage: drifter")


def test_the_sensing_studys_goals_judge_the_worst_run_and_count_the_runs_that_meet_them(capsys):
    from drifter.experiments.sensing import summary

    runs = [{"actuator": "real", "controller": "rate-mpc", "p95_mm": p95, "starts_per_h": starts}
            for p95, starts in ((20.0, 30.0), (27.0, 36.0), (22.0, 57.0))]
    goals = {row["goal"]: row for row in summary(runs)}
    p95, starts = goals["real: p95 |error| [mm] <= 25"], goals["real: starts per hour <= 40"]
    assert (p95["worst"], p95["median"], p95["runs_met"], p95["met"]) == (27.0, 22.0, "2/3", False)
    assert (starts["worst"], starts["runs_met"], starts["met"]) == (57.0, "2/3", False)
    with pytest.raises(SystemExit) as refused:
        main(["sensing-study", "--quick", "--seeds", "0"])
    assert refused.value.code == 2 and "--seeds: must be at least 1" in capsys.readouterr().err
