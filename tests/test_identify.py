"""Identification from logs of the simulated protocol: accuracy, warnings, errors.

The logs come from :func:`run_protocol` on the exact plant with parameters 10-30 % off
the paper's and 1 cm white depth noise (fixed seeds); the estimator starts from the
paper's values and knows only the CSV columns.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from drifter.cli import main
from drifter.experiments.protocol import run_protocol
from drifter.identify import (
    IdentificationWarning,
    actuator_modes,
    actuator_quantum,
    identify,
    simulate_depth,
)
from drifter.logs import DrifterLog, LogError, write_log
from drifter.params import DrifterParams

BASE = DrifterParams()
NAMES = ("k", "k_uF", "k_p", "k_pq", "dp0")
# Factors on the paper's values: the simulated drifters the estimator must recover.
TRUTHS = {
    "all+20%": dict.fromkeys(NAMES, 1.2),
    "mixed": dict(zip(NAMES, (0.75, 1.3, 0.8, 1.15, 0.7), strict=True)),
    "mixed2": dict(zip(NAMES, (1.3, 0.8, 1.25, 0.7, 1.3), strict=True)),
    "all-10%": dict.fromkeys(NAMES, 0.9),
}


def _truth(name: str) -> DrifterParams:
    return BASE.replace(**{n: getattr(BASE, n) * f for n, f in TRUTHS[name].items()})


def _identify_quiet(logs, base=BASE, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = identify(logs, base, **kw)
    return result, [str(w.message) for w in caught if w.category is IdentificationWarning]


def _rel_err(result, truth, name):
    return getattr(result.params, name) / getattr(truth, name) - 1.0


@pytest.mark.parametrize("case", sorted(TRUTHS))
def test_recovers_parameters_within_5_percent(case: str) -> None:
    truth = _truth(case)
    logs = run_protocol(truth, noise=0.01, seed=11)
    result, notes = _identify_quiet(logs)
    for name in NAMES:
        assert abs(_rel_err(result, truth, name)) < 0.05, (name, result.summary(truth))
    assert notes == []
    # The fit explains the depth record down to the sensor noise (1 cm), no further.
    assert 0.009 < result.residuals["depth"] < 0.011
    # The 95 % interval is consistent with the actual error (3 half-widths: a fixed seed).
    for name in ("k", "k_uF"):
        lo, hi = result.ci[name]
        assert abs(getattr(result.params, name) - getattr(truth, name)) < 1.5 * (hi - lo)
    # The written parameters are what the rest of drifter loads.
    assert result.params.m == BASE.m and result.params.k_dp == BASE.k_dp


def test_without_flag_columns_and_with_flow_sensor_noise() -> None:
    """Only t, depth, actuator (noisy): pump/valve inferred from the actuator slope."""
    truth = _truth("mixed")
    logs = run_protocol(truth, noise=0.01, seed=5, actuator_noise=0.1)
    logs = [dataclasses.replace(log, pump=None, valve=None) for log in logs]
    result, _ = _identify_quiet(logs)
    for name in NAMES:
        assert abs(_rel_err(result, truth, name)) < 0.05, (name, result.summary(truth))


def test_integer_flow_sensor_counts() -> None:
    """A quantised actuator (whole units): the pump moves 6 or 7 per second, the surface
    valve 1 or 2; one quantum of jitter is not a stop, and the rates still come out."""
    truth = _truth("mixed")
    logs = [dataclasses.replace(log, actuator=np.round(log.actuator), pump=None, valve=None)
            for log in run_protocol(truth, noise=0.01, seed=16)]
    assert actuator_quantum(logs[0]) == 1.0
    result, notes = _identify_quiet(logs)
    for name in NAMES:
        assert abs(_rel_err(result, truth, name)) < 0.05, (name, result.summary(truth))
    assert notes == []


def test_mass_is_not_identifiable_only_ratios_are() -> None:
    """m v' = k_uF u - k v|v| is homogeneous: doubling the assumed m doubles k, k_uF."""
    truth = _truth("all+20%")
    logs = run_protocol(truth, noise=0.01, seed=2)
    one, _ = _identify_quiet(logs)
    two, _ = _identify_quiet(logs, BASE.replace(m=2 * BASE.m))
    assert two.params.k / two.params.m == pytest.approx(one.params.k / one.params.m, rel=1e-4)
    assert two.params.k_uF / two.params.m == pytest.approx(one.params.k_uF / one.params.m,
                                                           rel=1e-4)
    assert "not identifiable" in one.method["m"]


def test_terminal_velocity_only_refuses_drag_and_buoyancy_reports_ratio() -> None:
    """A constant level held at terminal velocity shows only sqrt(k_uF u / k): k and k_uF
    are refused (kept from the base), the ratio is reported with an interval."""
    truth = _truth("mixed")
    dive = run_protocol(truth, noise=0.01, seed=3, levels=(120.0,), flow_test=False,
                        max_depth=60.0)[0]
    mode = actuator_modes(dive)
    moving = np.flatnonzero(mode != 0)
    plateau_start = moving[moving < np.argmax(mode == -1)][-1] + 30  # 30 s after valve stop
    plateau_end = np.argmax(mode == -1)
    piece = slice(plateau_start, plateau_end)
    log = DrifterLog(dive.t[piece], dive.depth[piece], dive.actuator[piece], name="terminal")
    assert np.ptp(log.actuator) == 0.0 and len(log) > 100
    result, notes = _identify_quiet([log])
    assert (result.params.k, result.params.k_uF) == (BASE.k, BASE.k_uF)
    assert {"k", "k_uF"} <= set(result.unidentified)
    assert any("k and k_uF not identified" in n and "drifter experiment" in n for n in notes)
    # What it does determine, the terminal velocity, is right, with a nonzero interval.
    ratio, (lo, hi) = result.combinations["k_uF/k"]
    assert ratio == pytest.approx(truth.k_uF / truth.k, rel=0.02)
    assert lo < truth.k_uF / truth.k < hi and 0.0 < (hi - lo) / ratio < 0.1


def test_single_level_dive_is_flagged() -> None:
    truth = _truth("all-10%")
    logs = run_protocol(truth, noise=0.01, seed=4, levels=(100.0,), flow_test=False)
    _, notes = _identify_quiet(logs)
    assert any("1 constant actuator level" in n for n in notes)


def test_valve_at_a_single_depth_keeps_offset_and_warns() -> None:
    """Pump and valve run at the surface only: f(0) = k_pq sqrt(dp0) is all there is."""
    truth = _truth("mixed")
    flow = run_protocol(truth, noise=0.01, seed=6, levels=(), flow_test=True)[0]
    surface = flow.depth < 0.1
    end = np.argmin(surface)  # first sample below the surface: the dive starts
    log = DrifterLog(flow.t[:end], flow.depth[:end], flow.actuator[:end], name="surface")
    result, notes = _identify_quiet([log])
    assert any("k_pq cannot be separated from the offset dp0" in n for n in notes)
    assert result.params.dp0 == BASE.dp0 and "base" in result.method["dp0"]
    assert result.params.valve_rate(0.0) == pytest.approx(truth.valve_rate(0.0), rel=0.01)
    assert abs(_rel_err(result, truth, "k_p")) < 0.01


def test_no_pump_run_keeps_base_and_warns() -> None:
    truth = _truth("all+20%")
    dive = run_protocol(truth, noise=0.01, seed=7, levels=(150.0,), flow_test=False)[0]
    first_pump = int(np.argmax(actuator_modes(dive) == -1))
    log = DrifterLog(dive.t[:first_pump], dive.depth[:first_pump], dive.actuator[:first_pump],
                     name="down")
    result, notes = _identify_quiet([log])
    assert result.params.k_p == BASE.k_p
    assert any("k_p not identified" in n for n in notes)


def test_simulation_matches_exact_plant() -> None:
    """Cross-check of two solvers: the fit's RK4 with the logged actuator as input vs
    the exact hybrid plant that made the (noise-free) log."""
    truth = _truth("mixed2")
    for log in run_protocol(truth, noise=0.0, levels=(60.0, 200.0)):
        assert np.max(np.abs(simulate_depth(log, truth) - log.depth)) < 1e-3


def test_modes_inferred_from_slope_match_plant_flags() -> None:
    for log in run_protocol(_truth("all-10%"), noise=0.01, levels=(80.0,)):
        truth_mode = np.where(log.valve[:-1] == 1, 1, np.where(log.pump[:-1] == 1, -1, 0))
        bare = dataclasses.replace(log, pump=None, valve=None)
        np.testing.assert_array_equal(actuator_modes(bare), truth_mode)


def test_bad_inputs_raise_naming_the_problem(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one log"):
        identify([])
    bad = tmp_path / "bad.csv"
    bad.write_text("t,depth\n0,0\n1,0\n2,0\n3,0\n4,0\n5,0\n")
    with pytest.raises(LogError, match="missing column.*'actuator'"):
        identify([bad])


def test_cli_round_trip_writes_loadable_params_and_plot(tmp_path: Path, capsys) -> None:
    truth = _truth("mixed")
    truth_path = tmp_path / "truth.toml"
    truth.to_toml(truth_path)
    assert main(["experiment", "--out", str(tmp_path / "logs"), "--params", str(truth_path),
                 "--seed", "1", "--levels", "60", "140", "220"]) == 0
    logs = sorted((tmp_path / "logs").glob("*.csv"))
    assert len(logs) == 4
    out = tmp_path / "id" / "mine.toml"
    assert main(["identify", *map(str, logs), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "95% CI" in printed and "residual RMS" in printed
    loaded = DrifterParams.from_toml(out)
    for name in NAMES:
        assert math.isclose(getattr(loaded, name), getattr(truth, name), rel_tol=0.05), name
    assert out.with_suffix(".png").stat().st_size > 10_000


def test_written_logs_are_identified_like_in_memory_ones(tmp_path: Path) -> None:
    logs = run_protocol(_truth("all+20%"), noise=0.01, seed=9, levels=(70.0, 170.0))
    paths = [write_log(log, tmp_path / f"{log.name}.csv") for log in logs]
    a, _ = _identify_quiet(logs)
    b, _ = _identify_quiet(paths)
    for name in NAMES:
        assert getattr(a.params, name) == pytest.approx(getattr(b.params, name), rel=1e-9)


@pytest.mark.parametrize("controller", ["pid", "dobc", "mccmpc"])
def test_closed_loop_log_rates_from_full_rate_runs_only(controller: str) -> None:
    """A controller moves u_c a little every sample: most pump/valve intervals stop inside
    the sample and move slower than the device rate; only full-rate runs may count. The
    drifter hovers for minutes with u near 0, where an open-loop simulation drifts with
    the smallest error: the drag fit's windows must keep it in check."""
    from drifter.controllers import controller_names, make_controller
    from drifter.simulate import simulate

    if controller not in controller_names():
        pytest.skip(f"controller {controller!r} not available")
    truth = _truth("mixed")
    run = simulate(make_controller(controller, truth), [(0, 5.0), (300, 15.0), (600, 8.0)],
                   900, params=truth)
    rng = np.random.default_rng(8)
    log = DrifterLog(run.t, run.depth + 0.01 * rng.standard_normal(run.t.size), run.actuator,
                     name="pid")
    result, _ = _identify_quiet([log])
    # A controller that stops the valve just short of the sample end (DOBC here: 98 % of
    # the sample) looks like a slower valve; the offset dp0 takes most of that.
    for name, bound in zip(NAMES, (0.05, 0.05, 0.05, 0.05, 0.10), strict=True):
        assert abs(_rel_err(result, truth, name)) < bound, (name, result.summary(truth))
    assert "left out as partial" in result.method["k_p"] + result.method["k_pq"]
    assert result.residuals["depth"] < 0.012


def test_time_gap_splits_log_into_parts_with_own_start() -> None:
    """Samples missing for minutes: the actuator path across the gap is unknown."""
    truth = _truth("all-10%")
    logs = run_protocol(truth, noise=0.01, seed=12)
    dive = logs[2]
    keep = np.r_[0:60, 160:len(dive)]  # 100 s missing mid-dive
    logs[2] = DrifterLog(dive.t[keep], dive.depth[keep], dive.actuator[keep], name=dive.name)
    result, notes = _identify_quiet(logs)
    assert any("split the logs into 7 parts" in n for n in notes)
    assert f"depth:{dive.name}#2" in result.residuals
    for name in NAMES:
        assert abs(_rel_err(result, truth, name)) < 0.05, name


def test_cli_reports_a_bad_log_and_fails(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,depth,valve\n" + "".join(f"{i},0,0\n" for i in range(10)))
    assert main(["identify", str(bad), "-o", str(tmp_path / "x.toml")]) == 1
    assert "missing column(s) ['actuator']" in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()


def test_actuator_beyond_configured_limits_is_reported() -> None:
    logs = run_protocol(_truth("mixed"), noise=0.01, seed=13, levels=(100.0,))
    narrow = BASE.replace(u_min=-150.0, u_max=150.0)
    result, notes = _identify_quiet(logs, narrow)
    assert any("beyond the configured limits" in n for n in notes)
    assert (result.params.u_min, result.params.u_max) == (-150.0, 150.0)


def test_logs_of_two_drifters_are_flagged() -> None:
    """Pump runs at two rates: the faster (here the few runs of a second drifter) is the
    envelope, the many slower runs are left out, and a warning asks why."""
    one = run_protocol(_truth("all-10%"), noise=0.01, seed=14, levels=(80.0, 160.0))
    other = run_protocol(_truth("all+20%"), noise=0.01, seed=15, levels=(120.0,),
                         flow_test=False)
    result, notes = _identify_quiet(one + other)
    assert any("are all logs from one drifter?" in n for n in notes)


def test_constant_actuator_from_the_start_fig6_literally() -> None:
    """Fig. 6 read literally: u held at each level from t = 0 (no valve ramp), the
    drifter leaving the surface at rest; only drag and buoyancy are in such logs."""
    from drifter.plant import Plant

    truth = _truth("mixed")
    rng = np.random.default_rng(17)
    logs = []
    for level in (40.0, 80.0, 120.0, 160.0, 200.0):
        plant, x = Plant(truth), np.array([0.0, 0.0, level])
        depth = [0.0]
        for _ in range(200):
            x = plant.step(x, level, 1.0)
            depth.append(x[0])
        logs.append(DrifterLog(np.arange(201.0), np.array(depth) + 0.01 * rng.standard_normal(201),
                               np.full(201, level), name=f"u{level:.0f}"))
    result, notes = _identify_quiet(logs)
    for name in ("k", "k_uF"):
        assert abs(_rel_err(result, truth, name)) < 0.05, (name, result.summary(truth))
    assert any("k_p not identified" in n for n in notes)


def test_model_misfit_is_reported() -> None:
    """Neutral buoyancy at u = -20 instead of 0 (an actuator zero offset): no parameter
    set of the model explains the depth, and the residual says so."""
    logs = [dataclasses.replace(log, actuator=log.actuator + 20.0)
            for log in run_protocol(_truth("mixed"), noise=0.01, seed=18, levels=(60.0, 180.0))]
    result, notes = _identify_quiet(logs)
    assert result.residuals["depth"] > 0.05
    assert any("does not describe these logs well" in n for n in notes)


def test_cli_reads_other_column_names_and_reports_log_repairs(tmp_path: Path, capsys) -> None:
    """A log with its own header names (and the actuator's sign reversed) is read with
    --columns; the reader's repairs (a dropped row) are printed as notes."""
    truth = _truth("all-10%")
    logs = run_protocol(truth, noise=0.01, seed=19, levels=(90.0, 180.0))
    paths = []
    for log in logs:
        path = write_log(dataclasses.replace(log, actuator=-log.actuator), tmp_path / f"{log.name}.csv")
        lines = path.read_text().splitlines()
        lines[0] = lines[0].replace("t,depth,actuator", "time_s,Depth [m],ballast_cc")
        lines[5] = lines[5].split(",", 1)[0] + ",," + lines[5].split(",", 2)[2]  # empty depth
        path.write_text("\n".join(lines) + "\n")
        paths.append(path)
    out = tmp_path / "id.toml"
    assert main(["identify", *map(str, paths), "-o", str(out), "--no-plot", "--columns",
                 "t=time_s", "depth=depth", "actuator=-ballast_cc"]) == 0
    printed = capsys.readouterr().out
    assert "note: flow: dropped 1 of" in printed and "(lines 6)" in printed
    loaded = DrifterParams.from_toml(out)
    for name in NAMES:
        assert math.isclose(getattr(loaded, name), getattr(truth, name), rel_tol=0.01), name
