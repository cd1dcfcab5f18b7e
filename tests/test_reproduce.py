"""The report folder: every table and figure, CSV numbers equal report.md's, deterministic,
the caveats at the top, every rule beside its verdict, ``--params`` in every stage."""

import csv
import json
import re
import tomllib

import numpy as np
import pytest

from drifter.cli import main
from drifter.experiments.dives import DiveProtocol, run_dives, with_paper
from drifter.experiments.paper import PAPER_RESPONSE_FIGURES
from drifter.experiments.reproduce import ReproduceConfig, reproduce
from drifter.experiments.reproduce.claims import judge
from drifter.experiments.reproduce.config import CONTROLLERS, DISPLAY
from drifter.experiments.reproduce.stages import _timing_job
from drifter.params import DrifterParams
from drifter.report import format_value
from drifter.tuning.grid import PAPER_PROCEDURE_PICKS

CONFIG = ReproduceConfig(setpoints=(3.0,), figure_setpoints=(3.0,), protocol=DiveProtocol(duration=300.0),
                         tuning_duration=200.0, compute_duration=20.0)
HEAVIER = {"m": DrifterParams().m * 1.2}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One report with the paper's drifter, and one through the command line with ``--params``
    (a 20 % heavier drifter), both with ``--quick`` reduced to ``CONFIG``."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DRIFTER_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        a = reproduce(tmp_path_factory.mktemp("a") / "report", CONFIG, progress=False)
        mp.setattr(ReproduceConfig, "quick", classmethod(lambda cls: CONFIG))
        toml = tmp_path_factory.mktemp("params") / "heavier.toml"
        toml.write_text("[drifter]\n" + "".join(f"{k} = {v!r}\n" for k, v in HEAVIER.items()))
        out = tmp_path_factory.mktemp("b") / "report"
        assert main(["reproduce", "--quick", "--params", str(toml), "--out", str(out)]) == 0
    return a, out / "report.md"


@pytest.mark.slow
def test_folder_holds_every_table_and_figure(runs):
    report, _ = runs
    out = report.parent
    for name in ("table1.csv", "table1.json", "limits.csv", "compute_time.json", "verdicts.json",
                 "versions.json", "options.toml"):
        assert (out / name).stat().st_size > 0, name
    figures = {p.name for p in (out / "figures").glob("*.png")}
    expected = {"fig4_sigmoid.png", "fig5_sgn_vs_sigmoid.png", "fig7_tuning.png", "fig16_errors.png",
                "fig17_compute_time.png", "limit_vs_responses.png"}
    expected |= {f"response_{c}_r3.png" for c in CONTROLLERS}
    assert expected <= figures
    text = report.read_text()
    embedded = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert set(embedded) == {f"figures/{f}" for f in figures}  # images only, every one
    linked = set(re.findall(r"(?<!!)\[[^\]]*\]\((figures/[^)]+)\)", text))
    data = {"fig4_sigmoid.csv", "fig7_tuning.csv", "fig17_compute_time.csv", "response_pid_r3.csv"}
    assert {p for p in linked if p.endswith(".csv")} >= {f"figures/{name}" for name in data}
    for path in embedded + sorted(linked):
        assert (out / path).is_file(), path


@pytest.mark.slow
def test_no_partial_folder_left_beside_the_report(runs):
    for report in runs:
        assert [p.name for p in report.parent.parent.iterdir()] == ["report"]


@pytest.mark.slow
def test_csv_numbers_are_those_in_report(runs):
    report, _ = runs
    text = report.read_text()
    rows = list(csv.DictReader(open(report.parent / "table1.csv")))
    assert {row["controller"] for row in rows} == set(CONTROLLERS)
    for row in rows:
        assert format_value(1e3 * float(row["steady_rmse_m"])) in text, row["controller"]  # mm
        for key in ("settling_2pct_s", "settling_5pct_s", "overshoot_pct"):
            value = float(row[key])
            shown = format_value(value) if np.isfinite(value) else "not settled within 300 s"
            assert shown in text, (row["controller"], key)


@pytest.mark.slow
def test_reruns_give_the_same_numbers_and_verdicts(runs):
    report, _ = runs
    out = report.parent
    rows = with_paper([row for row, _ in run_dives(CONTROLLERS, CONFIG.setpoints, DrifterParams(),
                                                   CONFIG.protocol, options=PAPER_PROCEDURE_PICKS)])
    saved = json.loads((out / "table1.json").read_text())["rows"]
    assert json.loads(json.dumps(rows).replace("Infinity", "null")) == saved
    limits = list(csv.DictReader(open(out / "limits.csv")))
    limit_rows = [{k: float(v) for k, v in row.items() if k.endswith("_s") or k == "r_m"} for row in limits]
    compute = json.loads((out / "compute_time.json").read_text())
    again = [v.__dict__ for v in judge(rows, limit_rows, compute, CONFIG.protocol.duration)]
    assert again == json.loads((out / "verdicts.json").read_text())


@pytest.mark.slow
def test_caveats_come_first(runs):
    report, _ = runs
    head = report.read_text().split("## Verdicts")[0]
    assert "no measurement noise, no disturbances" in head and "exact state feedback" in head
    # the reduced run names what it leaves out, exactly
    assert CONFIG.omissions() and all(line in head for line in CONFIG.omissions())
    assert "not settled within 300 s: pid at r = 3 m (2 %)" in head.lower()


def test_quick_leaves_out_exactly_the_other_depths():
    assert ReproduceConfig().omissions() == []
    (line,) = ReproduceConfig.quick().omissions()
    assert "r = 1, 2, 4, 5, 6, 7, 8, 9 m" in line


@pytest.mark.slow
def test_every_rule_is_printed_with_its_verdict(runs):
    report, _ = runs
    table = report.read_text().split("## Verdicts")[1].split("## Settings")[0]
    lines = [line for line in table.splitlines() if line.startswith("| ") and line[2].isdigit()]
    verdicts = json.loads((report.parent / "verdicts.json").read_text())
    assert len(lines) == len(verdicts)
    for line, v in zip(lines, verdicts, strict=True):
        assert f"**{v['verdict']}**" in line and v["rule"] in line and v["claim"] in line
    assert any(v["verdict"] == "not comparable" for v in verdicts)


@pytest.mark.slow
def test_settings_list_every_effective_option_and_why(runs):
    report, _ = runs
    section = report.read_text().split("## Settings")[1].split("## Metric")[0]
    options = tomllib.loads((report.parent / "options.toml").read_text())["controllers"]
    for name in CONTROLLERS:
        line = next(line for line in section.splitlines() if line.startswith(f"| {name} |"))
        for key in options[name]:
            assert f"{key}=" in line, (name, key)
        assert line.count("|") == 5  # controller, settings, what differs, why
    assert "Np 20 (default 70)" in section
    assert options["mccmpc"]["Np"] == PAPER_PROCEDURE_PICKS["mccmpc"]["Np"]


@pytest.mark.slow
def test_response_figures_are_named_after_the_paper(runs):
    report, _ = runs
    text = report.read_text()
    for (name, r), number in PAPER_RESPONSE_FIGURES.items():
        if r == 3:
            assert f"### Fig. {number}: {DISPLAY[name]}, r = 3 m" in text
    assert "### rate-mpc, r = 3 m (beyond the paper)" in text
    assert "Fig. 7: MCCMPC tuning" in text and "{'" not in text  # no Python dicts


@pytest.mark.slow
def test_params_reach_every_stage(runs):
    paper, heavier = (r.parent for r in runs)
    options = tomllib.loads((heavier / "options.toml").read_text())["drifter"]
    assert options["m"] == pytest.approx(HEAVIER["m"])
    for data in ("table1.csv", "limits.csv", "figures/fig5_sgn_vs_sigmoid.csv", "figures/fig7_tuning.csv",
                 "figures/response_mccmpc_r3.csv"):
        assert (paper / data).read_text() != (heavier / data).read_text(), data
    # the timed dive of Fig. 17 (run in its own process by the report) with the same drifter
    default = _timing_job((DrifterParams(), 5.0))
    changed = _timing_job((DrifterParams().replace(**HEAVIER), 5.0))
    assert not np.allclose(default["cost_qp"], changed["cost_qp"])


@pytest.mark.slow
def test_table_1d_runs_the_dives_on_the_sensors(runs):
    report_md = runs[0]
    text = report_md.read_text()
    assert "## Table 1d: the same dives on what a drifter measures" in text
    with open(report_md.parent / "table1_sensed.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {row["controller"] for row in rows} == set(CONTROLLERS)
    for row in rows:
        # 1 cm depth noise: no controller holds to the noise-free fraction of a millimetre
        assert float(row["steady_rmse_m"]) > 1e-4 and float(row["starts_per_h"]) > 0.0
