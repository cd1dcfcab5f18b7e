"""Campaigns: spec checks, rows equal to simulate, resume after SIGKILL, changed specs, failed
runs, the Dask path, trajectories, the report."""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
import xarray as xr

from drifter import DrifterParams, make_estimator, make_pilot, seeding, simulate
from drifter.campaign.report import campaign_report, wilson
from drifter.campaign.runner import run_campaign, run_in_memory
from drifter.campaign.spec import CampaignSpec
from drifter.campaign.store import SpecChanged, read_results
from drifter.cli import main
from drifter.io import write_toml
from drifter.metrics import summarize
from drifter.parallel import imap_jobs
from drifter.sensors import Sensors


def make_spec(**campaign):
    table = {"controllers": ["pid"], "setpoints": [3.0], "duration": 60.0, "window": 20.0,
             "estimator": "none", **campaign}
    return CampaignSpec.from_mapping({"campaign": table})


def same_rows(a, b):
    """Rows equal in every column but the wall-clock time."""
    strip = [{k: v for k, v in row.items() if k != "wall_s"} for row in a]
    return strip == [{k: v for k, v in row.items() if k != "wall_s"} for row in b]


def by_id(rows):
    return sorted(rows, key=lambda row: row["run_id"])


@pytest.mark.parametrize("table, message", [
    ({"controllers": ["pid"], "setpoints": [3.0], "sed": 2}, "unknown key(s) ['sed'] in [campaign]"),
    ({"controllers": ["nope"], "setpoints": [3.0]}, "'nope' is not one of"),
    ({"controllers": ["pid"], "setpoints": [0.0]}, "not a dive depth"),
    ({"controllers": ["pid"], "setpoints": [3.0], "perturb": {"kk": 0.1}}, "unknown parameter 'kk'"),
    ({"controllers": ["pid"], "setpoints": [3.0], "perturb": {"k": 1.0}}, "fraction in [0, 1)"),
    ({"controllers": ["pid"], "setpoints": [3.0], "options": {"pid": {"kq": 1}}}, "unknown option(s) ['kq']"),
    ({"controllers": ["pid"], "setpoints": [3.0], "options": {"mpc": {"R": 1}}}, "not one of the campaign's"),
    ({"controllers": ["pid"], "setpoints": [3.0], "estimator": "none", "sensors": "default"}, "true state"),
    ({"controllers": ["pid"], "setpoints": [3.0], "duration": 100.0, "window": 100.0}, "shorter than"),
    ({"controllers": ["pid"]}, "campaign.setpoints must be a non-empty list"),
])
def test_bad_spec_names_the_key(table, message):
    with pytest.raises(ValueError) as error:
        CampaignSpec.from_mapping({"campaign": table})
    assert message in str(error.value)


def test_run_ids_are_stable_and_tell_configurations_apart():
    spec = make_spec(controllers=["pid", "mpc"], setpoints=[3.0, 5.0], seeds=3)
    ids = [run.run_id for run in spec.runs()]
    assert len(set(ids)) == 12 and ids == [run.run_id for run in make_spec(
        controllers=["pid", "mpc"], setpoints=[3.0, 5.0], seeds=3).runs()]
    # an option at its default value is the same run; another value is another run
    assert make_spec(options={"pid": {"kp": 2.3}}).runs()[0].run_id == make_spec().runs()[0].run_id
    assert make_spec(options={"pid": {"kp": 2.4}}).runs()[0].run_id != make_spec().runs()[0].run_id


def test_draws_depend_on_the_seed_and_the_parameter_alone():
    spec = make_spec(seeds=200, perturb={"k": 0.2, "k_uF": 0.1})
    draws = np.array([[spec.draws(s)["k"], spec.draws(s)["k_uF"]] for s in spec.seeds])
    assert np.all(np.abs(draws[:, 0] / 30.0 - 1) <= 0.2) and np.all(np.abs(draws[:, 1] / 0.0084 - 1) <= 0.1)
    assert draws[:, 0].std() == pytest.approx(0.2 * 30 / math.sqrt(3), rel=0.15)  # uniform on +-20 %
    alone = make_spec(seeds=200, perturb={"k": 0.2})
    assert [alone.draws(s)["k"] for s in spec.seeds] == list(draws[:, 0])


@pytest.mark.slow
def test_rows_equal_simulate_of_the_same_configuration(tmp_path):
    spec = CampaignSpec.from_mapping({"campaign": {
        "controllers": ["mccmpc", "pid"], "setpoints": [3.0], "seeds": [0, 7], "duration": 150.0,
        "window": 50.0, "perturb": {"k": 0.2, "k_uF": 0.2}}})
    summary = run_campaign(spec, tmp_path, workers=2)
    rows = read_results(tmp_path).to_pylist()
    assert (summary.ran, summary.errors, len(rows)) == (4, 0, 4)
    known = DrifterParams()
    for row in rows:
        seed = row["seed"]
        u = np.random.default_rng(seeding.child(seed, "perturb", "k")).uniform(-1, 1)
        assert row["param_k"] == 30.0 * (1 + 0.2 * u)
        truth = known.replace(k=row["param_k"], k_uF=row["param_k_uF"])
        pilot = make_pilot(row["controller"], known, make_estimator("ekf", known), hold=True)
        sensors = seeding.seed_run(seed, sensors=Sensors.default()).sensors
        result = simulate(pilot, 3.0, 150.0, params=truth, x0=[0.0, 0.0, 0.0], sensors=sensors)
        for name, value in summarize(result, 3.0, window=50.0).items():
            assert row[name] == value, name
        assert row["rmse_m"] == math.sqrt(np.mean((result.depth - 3.0) ** 2))
        assert row["status"] == "ok" and row["message"] == "" and row["wall_s"] > 0


@pytest.mark.slow
def test_resume_after_sigkill_ends_with_every_run_once(tmp_path):
    spec_path = tmp_path / "spec.toml"
    write_toml(spec_path, {"campaign": {"controllers": ["pid"], "setpoints": [2.0, 4.0, 6.0], "seeds": 20,
                                        "duration": 100.0, "window": 30.0, "perturb": {"k": 0.2}}})
    folder = tmp_path / "out"
    argv = [sys.executable, "-m", "drifter.cli", "campaign", str(spec_path), "--out", str(folder),
            "--workers", "2", "--batch", "2", "--quiet"]
    proc = subprocess.Popen(argv, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not list((folder / "results.parquet").glob("part-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed = read_results(folder).to_pylist()
    assert 0 < len(killed) < 60 and len(killed) % 2 == 0  # whole batches only
    assert len({row["run_id"] for row in killed}) == len(killed)
    assert subprocess.run(argv, capture_output=True).returncode == 0
    rows = read_results(folder).to_pylist()
    spec = CampaignSpec.load(spec_path)
    assert sorted(row["run_id"] for row in rows) == sorted(run.run_id for run in spec.runs())
    assert same_rows(by_id(rows), by_id(run_in_memory(spec, workers=2)))


def test_changed_spec_is_refused_with_the_difference_unless_new(tmp_path, capsys):
    spec_path = tmp_path / "spec.toml"
    write_toml(spec_path, {"campaign": {"controllers": ["pid"], "setpoints": [3.0], "duration": 60.0,
                                        "window": 20.0, "estimator": "none"}})
    argv = ["campaign", str(spec_path), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]
    assert main(argv) == 0
    write_toml(spec_path, {"campaign": {"controllers": ["pid"], "setpoints": [3.0], "duration": 60.0,
                                        "window": 20.0, "estimator": "none", "seeds": 2}})
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "another spec" in err and "campaign.seeds: 1 -> 2" in err and "--new" in err
    assert len(read_results(tmp_path / "out")) == 1
    assert main([*argv, "--new"]) == 0
    assert sorted(read_results(tmp_path / "out").column("seed").to_pylist()) == [0, 1]


def test_failing_run_is_a_row_with_its_error(tmp_path):
    # end stops drawn below the neutral offset: no such drifter can be built
    spec = make_spec(seeds=10, drifter={"neutral_offset": 300.0}, perturb={"u_max": 0.5})
    summary = run_campaign(spec, tmp_path, workers=1)
    rows = read_results(tmp_path).to_pylist()
    failed = [row for row in rows if row["status"] == "error"]
    assert len(rows) == 10 and 0 < len(failed) < 10 and summary.errors == len(failed)
    for row in rows:
        assert (row["status"] == "error") == (row["param_u_max"] <= 300.0)
    for row in failed:
        assert "neutral_offset" in row["message"] and row["settling_2pct_s"] is None
        assert row["surfaced"] is None and row["wall_s"] >= 0


def test_dask_cluster_gives_the_local_rows(tmp_path):
    from dask.distributed import LocalCluster

    spec = make_spec(controllers=["pid", "dobc"], seeds=3, perturb={"k": 0.2})
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        summary = run_campaign(spec, tmp_path, dask=cluster.scheduler_address, batch=2)
    assert summary.where.startswith("Dask cluster at") and summary.ran == 6
    assert same_rows(by_id(read_results(tmp_path).to_pylist()), by_id(run_in_memory(spec, workers=1)))


def test_dask_local_spec_is_checked(tmp_path):
    with pytest.raises(ValueError, match="local:N"):
        run_campaign(make_spec(), tmp_path / "c", dask="local:0")
    assert not (tmp_path / "c").exists()


def test_trajectories_are_cf_netcdf_of_the_runs(tmp_path):
    spec = make_spec(controllers=["pid"], setpoints=[2.0, 4.0], seeds=2, estimator="ekf", sensors="default",
                     hold=True)
    run_campaign(spec, tmp_path, workers=1, trajectories=True, batch=3)
    files = sorted((tmp_path / "trajectories").glob("part-*.nc"))
    parts = sorted((tmp_path / "results.parquet").glob("*.parquet"))
    assert [f.stem for f in files] == [p.stem for p in parts]
    with xr.open_mfdataset(files, combine="nested", concat_dim="run") as ds:
        assert ds.sizes == {"run": 4, "time": 61}
        assert ds.depth.attrs["positive"] == "down" and ds.depth.attrs["units"] == "m"
        assert ds.time.attrs["units"] == "s" and ds.attrs["Conventions"].startswith("CF")
        from drifter.campaign.execute import simulate_run

        run = spec.runs()[3]
        i = list(ds.run_id.values).index(run.run_id)
        np.testing.assert_array_equal(ds.depth.values[i], simulate_run(spec, run).depth)
        np.testing.assert_array_equal(ds.est_depth.values[i], simulate_run(spec, run).est_depth)


def test_start_removes_what_a_kill_left(tmp_path):
    spec = make_spec(seeds=4)
    run_campaign(spec, tmp_path, workers=1, trajectories=True, batch=2)
    orphan = tmp_path / "trajectories" / "part-000009.nc"
    orphan.write_bytes(b"written before its results were committed")
    stale = tmp_path / "results.parquet" / ".part-000003.abcd.parquet"
    stale.write_bytes(b"half a file")
    summary = run_campaign(spec, tmp_path, workers=1, trajectories=True)
    assert summary.ran == 0 and not orphan.exists() and not stale.exists()
    assert pq.read_table(tmp_path / "results.parquet").num_rows == 4


def test_a_second_runner_is_refused(tmp_path):
    code = (f"from drifter.campaign.store import Store\nwith Store({str(tmp_path)!r}).lock():\n"
            "    print('locked', flush=True)\n    input()\n")
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline() == "locked\n"
        with pytest.raises(ValueError, match="in use by another campaign run"):
            run_campaign(make_spec(), tmp_path, workers=1)
    finally:
        holder.communicate("\n")
    assert run_campaign(make_spec(), tmp_path, workers=1).ran == 1


def test_missing_spec_file_with_results_is_refused(tmp_path):
    run_campaign(make_spec(), tmp_path, workers=1)
    (tmp_path / "spec.toml").unlink()
    with pytest.raises(SpecChanged, match="spec.toml is missing"):
        run_campaign(make_spec(), tmp_path, workers=1)


def test_report_rates_and_intervals(tmp_path):
    spec = make_spec(controllers=["pid", "dobc"], setpoints=[2.0, 4.0], seeds=8,
                     drifter={"neutral_offset": 300.0}, perturb={"u_max": 0.5})
    assert any(spec.draws(s)["u_max"] <= 300.0 for s in spec.seeds)  # a failed run to report
    run_campaign(spec, tmp_path, workers=2)
    files = campaign_report(tmp_path)
    assert {f.name for f in files} >= {"rates.csv", "metrics.csv", "report.md", "ecdf_settling_2pct_s.png"}
    rows = read_results(tmp_path).to_pylist()
    text = (tmp_path / "report" / "report.md").read_text()
    assert "## Failures" in text and "neutral_offset" in text
    import csv

    rates = list(csv.DictReader(open(tmp_path / "report" / "rates.csv")))
    assert len(rates) == 4
    for rate in rates:
        group = [r for r in rows
                 if r["controller"] == rate["controller"] and r["setpoint"] == float(rate["setpoint"])]
        assert int(rate["failed"]) == sum(r["status"] == "error" for r in group)
    metrics = list(csv.DictReader(open(tmp_path / "report" / "metrics.csv")))
    key = ("dobc", "2.0", "rmse_m")
    row = next(m for m in metrics if (m["controller"], m["setpoint"], m["metric"]) == key)
    values = sorted(r["rmse_m"] for r in rows if r["controller"] == "dobc" and r["setpoint"] == 2.0
                    and r["status"] == "ok")
    assert float(row["median"]) == values[(len(values) - 1) // 2]  # the lower middle: no interpolation
    assert float(row["p2_5"]) == values[0] and float(row["p97_5"]) == values[-1]


def test_wilson_interval():
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_cli_campaign_and_report(tmp_path, capsys):
    spec_path = tmp_path / "spec.toml"
    write_toml(spec_path, {"campaign": {"controllers": ["pid"], "setpoints": [3.0], "seeds": 2,
                                        "duration": 60.0, "window": 20.0, "estimator": "none"}})
    assert main(["campaign", str(spec_path), "--out", str(tmp_path / "c"), "--workers", "1", "--quiet"]) == 0
    assert "2 runs (0 failed)" in capsys.readouterr().out
    # the folder's canonical spec is the same spec: resuming from it runs nothing
    folder_spec = str(tmp_path / "c" / "spec.toml")
    assert main(["campaign", folder_spec, "--out", str(tmp_path / "c"), "--workers", "1", "--quiet"]) == 0
    assert "0 runs (0 failed)" in capsys.readouterr().out and len(read_results(tmp_path / "c")) == 2
    assert main(["campaign-report", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "report" / "report.md").exists()


def test_imap_jobs_yields_every_result():
    assert sorted(imap_jobs(abs, range(-20, 0), workers=2)) == list(range(1, 21))
    assert list(imap_jobs(abs, [-3, -1], workers=1)) == [3, 1]


@pytest.mark.slow
def test_a_scenario_is_a_case_of_the_campaign(tmp_path):
    from drifter.missions.scenario import hold_mask, hold_metrics, load_scenario

    sea = tmp_path / "sea.toml"
    sea.write_text('[scenario]\nsettle = 100.0\n'
                   'mission = { segments = [{ depth = 4.0, duration = 240.0 }] }\n'
                   '[scenario.drifter]\nneutral_offset = 10.0\n'
                   '[scenario.sea]\nprofile = "open-ocean"\n'
                   'water = [{ model = "internal_waves", amplitude = 0.5, period = 300.0 }]\n')
    spec = CampaignSpec.from_mapping({"campaign": {
        "controllers": ["mccmpc"], "setpoints": [3.0], "scenarios": [str(sea)], "seeds": 2,
        "duration": 150.0, "window": 50.0, "perturb": {"k": 0.2}}})
    runs = spec.runs()
    assert [(r.scenario, r.seed) for r in runs] == [("", 0), ("", 1), (str(sea), 0), (str(sea), 1)]
    summary = run_campaign(spec, tmp_path / "c", workers=2, trajectories=True)
    rows = by_id(read_results(tmp_path / "c").to_pylist())
    assert (summary.ran, summary.errors) == (4, 0)
    scenario = load_scenario(sea)
    known = DrifterParams()
    for row in (r for r in rows if r["scenario"]):
        truth = scenario.truth(known.replace(k=row["param_k"]))
        pilot = make_pilot("mccmpc", known, make_estimator("ekf", known), hold=True)
        seeded = seeding.seed_run(row["seed"], sensors=scenario.sensors, sea=scenario.sea)
        assert seeded.sea is scenario.sea  # internal waves draw nothing
        result = simulate(pilot, scenario.mission.setpoint(scenario.sea, 0.0, truth), scenario.duration,
                          params=truth, x0=[0.0, 0.0, 10.0], sensors=seeded.sensors, sea=scenario.sea)
        hold = hold_metrics(result, hold_mask(result, scenario), truth)
        assert row["steady_p95_m"] == hold["p95_m"] and row["starts_per_h"] == hold["starts_per_h"]
        assert math.isnan(row["setpoint"]) and row["settling_2pct_s"] is None
    ds = xr.open_mfdataset(str(tmp_path / "c" / "trajectories" / "*.nc"), combine="nested", concat_dim="run",
                           join="outer")  # batches of other lengths: NaN beyond each run
    assert ds.sizes["time"] == 241  # the scenario's 240 s; the 150 s dives padded with NaN
    assert "water_density" in ds and ds.depth.attrs["positive"] == "down"
    files = campaign_report(tmp_path / "c")
    report = next(f for f in files if f.name == "report.md").read_text()
    assert "| mccmpc | r = 3 m |" in report and f"| mccmpc | {sea} |" in report
    with pytest.raises(ValueError, match="campaign.scenarios"):
        CampaignSpec.from_mapping({"campaign": {"controllers": ["pid"], "scenarios": ["no-such-sea"]}})
