"""The report folder: every table and figure, CSV numbers equal report.md's, deterministic."""

import csv
import json
import re

import pytest

from drifter.experiments.dives import DiveProtocol
from drifter.experiments.reproduce import ReproduceConfig, reproduce
from drifter.report import format_value

CONFIG = ReproduceConfig(setpoints=(3.0,), figure_setpoints=(3.0,), protocol=DiveProtocol(duration=300.0))


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    a = reproduce(tmp_path_factory.mktemp("a"), CONFIG, progress=False)
    b = reproduce(tmp_path_factory.mktemp("b"), CONFIG, progress=False)
    return a, b


def test_folder_holds_every_table_and_figure(two_runs):
    report, _ = two_runs
    out = report.parent
    for name in ("table1.csv", "table1.json", "limits.csv", "compute_time.json", "verdicts.json",
                 "versions.json", "options.toml"):
        assert (out / name).stat().st_size > 0, name
    figures = {p.name for p in (out / "figures").glob("*.png")}
    expected = {"fig4_sigmoid.png", "fig5_sgn_vs_sigmoid.png", "fig7_tuning.png", "fig16_errors.png",
                "fig17_compute_time.png", "limit_vs_responses.png"}
    expected |= {f"response_{c}_r3.png" for c in ("mccmpc", "pid", "mpc", "dobc", "rate-mpc")}
    assert expected <= figures
    text = report.read_text()
    for png in re.findall(r"\]\((figures/[^)]+\.png)\)", text):
        assert (out / png).exists(), png
    assert set(re.findall(r"\]\((figures/[^)]+\.png)\)", text)) >= {f"figures/{f}" for f in expected}


def test_csv_numbers_are_those_in_report(two_runs):
    report, _ = two_runs
    text = report.read_text()
    rows = list(csv.DictReader(open(report.parent / "table1.csv")))
    assert {row["controller"] for row in rows} >= {"mccmpc", "pid", "mpc", "dobc", "rate-mpc"}
    for row in rows:
        for key in ("steady_rmse_m", "settling_2pct_s", "settling_5pct_s", "overshoot_pct"):
            assert format_value(float(row[key])) in text, (row["controller"], key)


def test_two_runs_identical_numbers(two_runs):
    a, b = two_runs
    assert (a.parent / "table1.csv").read_text() == (b.parent / "table1.csv").read_text()
    assert (a.parent / "limits.csv").read_text() == (b.parent / "limits.csv").read_text()
    verdicts = [json.loads((p.parent / "verdicts.json").read_text()) for p in (a, b)]
    # compute times are measurements; every other verdict is a function of the tables
    assert [v for v in verdicts[0] if "NLP" not in v["claim"]] == [
        v for v in verdicts[1] if "NLP" not in v["claim"]]
