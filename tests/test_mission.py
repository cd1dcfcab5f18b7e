"""Missions and scenarios as data: parsed, refused when wrong, and run."""

from __future__ import annotations

import numpy as np
import pytest

from drifter import DrifterParams
from drifter.experiments.scenarios import ScenarioRun, run_scenario, simulate_run
from drifter.missions.mission import MISSIONS, Mission, Segment, load_mission
from drifter.missions.scenario import hold_mask, hold_metrics, load_scenario, scenario_names
from drifter.sea import InternalWaves, Sea


def _mission(segments, **kw):
    return Mission.from_mapping({"segments": segments, **kw})


def test_staircase_and_yoyo_setpoints():
    stairs = MISSIONS["staircase"].setpoint()
    assert [stairs(t) for t in (0.0, 299.0, 300.0, 900.0, 1500.0, 2100.0)] == [1, 1, 10, 15, 1, 0]
    yoyo = MISSIONS["yoyo"]
    assert yoyo.duration == 6 * 1200.0
    r = yoyo.setpoint()
    assert [r(t) for t in (0.0, 600.0, 1200.0, 7199.0)] == [30, 5, 30, 5]


def test_a_ramp_is_linear_from_the_previous_target():
    m = _mission([{"depth": 2.0, "duration": 100.0}, {"depth": 12.0, "duration": 200.0, "ramp": 50.0}])
    r = m.setpoint()
    assert r(100.0) == pytest.approx(2.0)
    assert r(125.0) == pytest.approx(7.0)
    assert r(160.0) == pytest.approx(12.0)
    first = _mission([{"depth": 10.0, "duration": 100.0, "ramp": 20.0}]).setpoint(d0=0.0)
    assert first(10.0) == pytest.approx(5.0)


def test_an_isopycnal_target_heaves_with_the_waves():
    sea = Sea([InternalWaves(2.0, 600.0)], "coastal-summer")
    m = _mission([{"isopycnal": 1023.9, "duration": 1200.0}])
    r = m.setpoint(sea)
    assert r(150.0) - r(450.0) == pytest.approx(4.0, abs=0.01)  # crest to trough: twice 2 m
    for t in (0.0, 150.0, 450.0, 777.0):  # the water there came from the isopycnal's rest depth
        z = r(t)
        assert sea._density.potential(z - sea.heave(t, z)) == pytest.approx(1023.9, abs=1e-4)
    with pytest.raises(ValueError, match="density profile"):
        m.setpoint(Sea())


@pytest.mark.parametrize(("segments", "message"), [
    ([{"depth": -1.0, "duration": 10.0}], "positive down"),
    ([{"depth": 1.0, "duration": 10.0, "speed": 2}], "unknown key"),
    ([{"depth": 1.0, "duration": 100.0}, {"depth": 2.0, "duration": 10.0, "start": 50.0}], "overlapping"),
    ([{"depth": 1.0}], "duration"),
    ([{"depth": 1.0, "isopycnal": 1025.0, "duration": 5.0}], "exactly one"),
    ([{"depth": 1.0, "duration": 0.0}], "duration"),
    ([{"depth": 1.0, "duration": 10.0, "ramp": 20.0}], "ramp"),
    ([], "no segments"),
])
def test_bad_missions_are_refused_with_a_clear_error(segments, message):
    with pytest.raises(ValueError, match=message):
        _mission(segments)


def test_a_mission_beyond_the_rated_depth_is_refused_and_files_load(tmp_path):
    deep = _mission([{"depth": 150.0, "duration": 10.0}])
    with pytest.raises(ValueError, match="max_depth"):
        deep.setpoint(params=DrifterParams())
    path = tmp_path / "m.toml"
    path.write_text('[mission]\nrepeat = 2\ntimeout = 300\nsegments = [{depth = 3.0, duration = 60.0}]\n')
    m = load_mission(path)
    assert m.name == "m" and m.duration == 120.0 and m.timeout == 300.0 and m.deepest == 3.0
    assert Mission.from_mapping(m.to_dict()) == m
    path.write_text('[mission]\nsegments = [{depth = 3.0, duration = 60.0, depht = 1}]\n')
    with pytest.raises(ValueError, match=r"m\.toml.*unknown key"):
        load_mission(path)
    with pytest.raises(ValueError, match="unknown mission"):
        load_mission("no-such-mission")
    assert Segment(10.0, depth=1.0).ramp == 0.0


def test_every_built_in_scenario_loads_and_a_users_own_is_found(tmp_path, monkeypatch):
    names = scenario_names()
    assert {"still", "internal-waves", "turbulence", "staircase", "isopycnal"} <= set(names)
    for name in names:
        scenario = load_scenario(name)
        assert scenario.duration > scenario.settle
    own = tmp_path / "mine.toml"
    own.write_text('[scenario]\nmission = "hold-10m-1h"\n[scenario.sea]\nprofile = "fresh-lake"\n')
    monkeypatch.setenv("DRIFTER_SCENARIOS", str(tmp_path))
    assert "mine" in scenario_names()
    assert load_scenario("mine").sea.profile.name == "fresh-lake"
    own.write_text('[scenario]\nmission = "hold-10m-1h"\nwind = 3\n')
    with pytest.raises(ValueError, match="unknown key"):
        load_scenario(own)
    own.write_text('[scenario]\nmission = "hold-10m-1h"\n[scenario.drifter]\nmas = 3\n')
    with pytest.raises(ValueError, match="mas"):
        load_scenario(own)


@pytest.mark.slow
def test_a_scenario_run_measures_its_hold(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text('[scenario]\nsettle = 300.0\n'
                    'mission = { segments = [{ depth = 5.0, duration = 600.0 }] }\n'
                    '[scenario.drifter]\nneutral_offset = 20.0\n'
                    '[scenario.sea]\n'
                    'water = [{ model = "internal_waves", amplitude = 0.5, period = 600.0 }]\n')
    run = ScenarioRun(str(path), "rate-mpc")
    result, scenario = simulate_run(run)
    mask = hold_mask(result, scenario)
    assert mask.sum() == 301 and not mask[299] and mask[300]
    metrics = hold_metrics(result, mask, scenario.truth())
    err = np.abs(result.depth - 5.0)[mask]
    assert metrics["p95_m"] == pytest.approx(np.percentile(err, 95))
    assert metrics["p95_m"] < 0.2 and not metrics["surfaced"]
    assert metrics["starts_per_h"] == pytest.approx(np.nansum(result.starts[300:600]) / (300 / 3600))
    row = run_scenario(run)
    assert row["p95_m"] == metrics["p95_m"] and row["pilot"] == "default"


@pytest.mark.slow
def test_the_scenario_commands_write_and_print(tmp_path, capsys):
    from drifter.cli import main

    path = tmp_path / "tiny.toml"
    path.write_text('[scenario]\nsettle = 200.0\n'
                    'mission = { segments = [{ depth = 3.0, duration = 300.0 }] }\n'
                    '[scenario.sea]\nprofile = "open-ocean"\n')
    assert main(["scenario", "--list"]) == 0
    assert "internal-waves" in capsys.readouterr().out
    assert main(["scenario", str(path), "--controller", "mccmpc", "--out", str(tmp_path / "o")]) == 0
    written = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert written == ["tiny_mccmpc_default.csv", "tiny_mccmpc_default.png", "tiny_mccmpc_default.toml",
                       "tiny_mccmpc_default_metrics.json"]
    assert "water_density" in (tmp_path / "o" / "tiny_mccmpc_default.csv").read_text().splitlines()[0]
    table = ["scenarios", "--scenarios", str(path), "--controllers", "pid", "--out", str(tmp_path / "t")]
    assert main(table) == 0
    out = capsys.readouterr().out
    assert "| tiny | pid | default |" in out and "| tiny | pid | moving-water |" in out
    assert (tmp_path / "t" / "scenarios.csv").exists()
    assert main(["scenario", "no-such-sea"]) == 1
