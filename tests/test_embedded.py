"""The exported C pilot: its files and API, and its equality with the Python pilot on recorded readings."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from drifter import embedded
from drifter.embedded import build
from drifter.embedded.check import python_pilot
from drifter.embedded.readings import record, replay
from drifter.params import DrifterParams
from drifter.pilot import make_pilot

pytestmark = pytest.mark.skipif(build.compiler() is None,
                                reason="no C compiler: install one (apt-get install gcc) to test the C pilot")


@pytest.fixture(scope="module")
def rate_mpc_dir(tmp_path_factory):
    return embedded.export("rate-mpc", tmp_path_factory.mktemp("rate_mpc"))


@pytest.fixture(scope="module")
def readings():
    return record(make_pilot("rate-mpc"), duration=600.0, seed=3)


def test_export_writes_the_header_with_the_api(rate_mpc_dir):
    header = (rate_mpc_dir / "drifter_pilot.h").read_text()
    config = (rate_mpc_dir / "drifter_config.h").read_text()
    assert "typedef double drifter_real;" in (rate_mpc_dir / "drifter_common.h").read_text()
    assert "void drifter_pilot_init(drifter_pilot *p);" in header
    step = (r"drifter_real drifter_pilot_step\(drifter_pilot \*p, drifter_real t, drifter_real depth_m,\s+"
            r"drifter_real actuator_unit, drifter_real setpoint_m\);")
    assert re.search(step, header)
    assert repr(DrifterParams().k_uF) in config  # the parameters it was generated from


def test_sources_have_no_dynamic_memory(rate_mpc_dir):
    for path in rate_mpc_dir.glob("*.[ch]"):
        code = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
        assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", code), path.name


def test_builds_with_plain_c99_and_the_header_as_cpp(rate_mpc_dir, tmp_path):
    cc = build.compiler()
    objects = subprocess.run([cc, "-std=c99", "-O2", "-c", *map(str, rate_mpc_dir.glob("*.c"))],
                             cwd=tmp_path, capture_output=True, text=True)
    assert objects.returncode == 0, objects.stderr
    cxx = shutil.which("c++")
    if cxx:
        main = tmp_path / "use.cpp"
        main.write_text('#include "drifter_pilot.h"\nint main() { drifter_pilot p; drifter_pilot_init(&p); '
                        "return drifter_pilot_step(&p, 0.0, 0.0, 0.0, 5.0) > 1e9; }\n")
        done = subprocess.run([cxx, "-I", str(rate_mpc_dir), "-fsyntax-only", str(main)], capture_output=True,
                              text=True)
        assert done.returncode == 0, done.stderr


def test_c_pilot_equals_python_on_recorded_readings(rate_mpc_dir, readings):
    c = embedded.load(rate_mpc_dir)
    python = readings["target"]
    ok = np.isfinite(python)
    assert np.max(np.abs(replay(c, readings)[ok] - python[ok])) <= 1e-6


def test_manifest_rebuilds_the_python_pilot(rate_mpc_dir):
    assert python_pilot(rate_mpc_dir).settings() == make_pilot("rate-mpc").settings()


def test_unsupported_pilots_are_refused(tmp_path):
    with pytest.raises(ValueError, match="pid"):
        embedded.export("pid", tmp_path)
    with pytest.raises(ValueError, match="water"):
        embedded.export_pilot(make_pilot("rate-mpc", estimator_options={"water": "push"}), tmp_path)
    with pytest.raises(ValueError, match="precision"):
        embedded.export("rate-mpc", tmp_path, precision="half")


def test_the_moving_water_pilot_equals_python(tmp_path):
    # Its EKF carries the water's velocity as a random process, and it holds without the planner.
    from drifter.pilot import PRESETS

    pilot = make_pilot("rate-mpc", **PRESETS["moving-water"])
    directory = embedded.export_pilot(pilot, tmp_path / "moving")
    assert python_pilot(directory).settings() == pilot.settings()
    readings = record(python_pilot(directory), duration=300.0, seed=0)
    ok = np.isfinite(readings["target"])
    # Measured 1.2e-7 over a 300 s dive; the filter's sensitivity then takes it to 3e-5 by 600 s.
    assert np.max(np.abs(replay(embedded.load(directory), readings)[ok] - readings["target"][ok])) <= 1e-6


def _scenario_readings(pilot, name, duration):
    """The readings and targets of ``pilot`` over the first ``duration`` s of scenario ``name``."""
    import dataclasses

    from drifter.experiments.scenarios import ScenarioRun
    from drifter.missions.scenario import load_scenario
    from drifter.runs import execute

    spec = ScenarioRun(name).run_spec(load_scenario(name))
    spec = dataclasses.replace(spec, agent=pilot, duration=duration)
    run = execute(spec).series
    return {key: np.asarray(run[column], float) for key, column in
            (("t", "t"), ("depth", "depth_reading"), ("actuator", "actuator_reading"),
             ("setpoint", "setpoint"), ("target", "u_c"))}


def test_the_default_pilot_equals_python_in_turbulence(tmp_path):
    # The bank's random water ("ou") leads in turbulence, and the planner holds in its wide band
    # against the water's forecast and the spread of its random part: the C's targets are the Python's.
    pilot = make_pilot("rate-mpc")
    directory = embedded.export_pilot(pilot, tmp_path / "default")
    readings = _scenario_readings(pilot, "turbulence", 1200.0)
    ok = np.isfinite(readings["target"])
    moves = np.count_nonzero(np.diff(readings["target"][ok]) != 0.0)
    assert pilot.estimator.leader == "ou" and pilot.planner.band == pilot.planner.options.random_band
    assert moves >= 10
    assert np.max(np.abs(replay(embedded.load(directory), readings)[ok] - readings["target"][ok])) <= 1e-6


def test_the_bank_pilot_equals_python_in_internal_waves(tmp_path):
    # The bank preset (still water and the internal waves' four filters, the planner forecasting
    # the leader's waves) on its own noisy readings in the internal-waves scenario: the hold's
    # moves are planned against the moving water, and the C's targets are the Python's.
    from drifter.pilot import PRESETS

    pilot = make_pilot("rate-mpc", **PRESETS["bank"])
    directory = embedded.export_pilot(pilot, tmp_path / "bank")
    readings = _scenario_readings(pilot, "internal-waves", 1500.0)
    ok = np.isfinite(readings["target"])
    moves = np.count_nonzero(np.diff(readings["target"][ok]) != 0.0)
    assert moves >= 10 and pilot.estimator.leader != "none"  # the waves lead; the hold moves
    assert np.max(np.abs(replay(embedded.load(directory), readings)[ok] - readings["target"][ok])) <= 1e-6


def test_the_water_frame_pilot_equals_python_on_a_heaving_setpoint(tmp_path):
    # A setpoint that moves with the water (an isopycnal heaved 1.5 m every 10 min) and jumps
    # once: the C pilot reads the depth in the setpoint's frame as the Python one does.
    import math

    from drifter.sensors import Sensors
    from drifter.simulate import simulate

    pilot = make_pilot("rate-mpc", pilot_options={"water_frame": True})
    directory = embedded.export_pilot(pilot, tmp_path / "water")

    def heaving(t):
        return (10.0 if t < 600.0 else 6.0) + 1.5 * math.sin(2.0 * math.pi * t / 600.0)

    run = simulate(pilot, heaving, 900.0, sensors=Sensors.default(0)).series
    readings = {key: np.asarray(run[column], float) for key, column in
                (("t", "t"), ("depth", "depth_reading"), ("actuator", "actuator_reading"),
                 ("setpoint", "setpoint"), ("target", "u_c"))}
    ok = np.isfinite(readings["target"])
    assert np.max(np.abs(replay(embedded.load(directory), readings)[ok] - readings["target"][ok])) <= 1e-6


def test_the_c_pilot_runs_under_the_runtime_and_the_supervisor_as_in_simulate():
    import threading

    from drifter.runtime import Runtime, RuntimeOptions, ServerOptions, SimServer, parse_url
    from drifter.safety.supervisor import make_supervisor
    from drifter.sensors import Sensors
    from drifter.simulate import simulate

    params, duration = DrifterParams(drop_weight=5.0), 60.0
    pilot = embedded.compiled(make_pilot("rate-mpc", params))
    server = SimServer(params, duration, Sensors.default(4), options=ServerOptions(fast=True, idle_exit=5.0))
    box = {}
    thread = threading.Thread(target=lambda: box.setdefault("result", server.run()), daemon=True)
    thread.start()
    runtime = Runtime(parse_url(f"tcp://127.0.0.1:{server.port}"),
                      lambda dt: make_supervisor(pilot, params), lambda t: 5.0, duration, None,
                      options=RuntimeOptions(grace=15.0))
    runtime.run()
    thread.join(20.0)
    python = make_supervisor(make_pilot("rate-mpc", params), params)
    reference = simulate(python, 5.0, duration, params=params, sensors=Sensors.default(4))
    logged = np.array([r["u_c"] for r in runtime.log.rows[:-1]])
    assert np.max(np.abs(logged - reference.u_c[:-1])) <= 1e-6
    assert np.max(np.abs(box["result"].series["depth"] - reference.series["depth"])) <= 1e-6


@pytest.mark.slow
@pytest.mark.parametrize(("controller", "precision", "median", "largest"), [
    ("rate-mpc", "double", 5e6, 20e6), ("mccmpc", "double", 2e6, 20e6), ("rate-mpc", "single", 5e5, 20e6)])
def test_the_pilot_on_the_stm32f405_meets_its_budgets(controller, precision, median, largest, tmp_path):
    from drifter.embedded import target

    missing = target.missing_tools_message()
    if missing:
        pytest.skip(missing)
    directory = embedded.export(controller, tmp_path / "c", precision=precision)
    readings = record(python_pilot(directory), duration=1500.0, seed=0)
    report = target.check_target(directory, readings)
    if precision == "double":  # the target, the host and Python give the same targets
        ok = np.isfinite(readings["target"])
        assert report.max_difference <= 1e-6
        assert np.max(np.abs(report.target[ok] - readings["target"][ok])) <= 1e-6
    assert np.median(report.instructions) <= median and np.max(report.instructions) <= largest
    assert report.flash_bytes <= 256 * 1024 and report.ram_bytes <= 64 * 1024
    assert report.stack_bytes <= 16 * 1024


def test_no_mutable_state_outside_the_pilot(rate_mpc_dir, tmp_path):
    # Every object's data is read-only: no .data or .bss symbol (a static or global variable).
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm (binutils) to list the objects' symbols")
    cc = build.compiler()
    for source in rate_mpc_dir.glob("*.c"):
        obj = tmp_path / (source.stem + ".o")
        done = subprocess.run([cc, "-std=c99", "-O2", "-c", str(source), "-o", str(obj)], capture_output=True,
                              text=True)
        assert done.returncode == 0, done.stderr
        symbols = subprocess.run([nm, str(obj)], capture_output=True, text=True).stdout.split("\n")
        mutable = [line for line in symbols if re.match(r"^\S*\s+[bBdDcC]\s", line)]
        assert not mutable, (source.name, mutable)


@pytest.mark.slow
def test_the_rounding_spread_of_an_unperturbed_loop_is_the_loop_itself(rate_mpc_dir):
    # No perturbation: every draw is the closed loop itself, to the start (the loops are
    # deterministic); a float's rounding of the readings parts them (docs/embedded.md).
    from drifter.embedded.check import rounding_spread

    (row,) = rounding_spread(rate_mpc_dir, seeds=(0,), jitter=0.0, draws=2)
    assert row["low"] == row["high"] == row["python_starts"] > 0.0
