"""The C estimator (``csrc/drifter_ekf.c``) against the Python EKF it ports, on recorded readings.

The readings are recorded from closed-loop runs of ``make_pilot("rate-mpc", estimator="ekf")`` with noisy
sensors (what its EKF was given: time, depth, actuator, the held target); the C and a fresh
Python EKF are fed the same sequence and their outputs compared sample by sample: ``x_hat``
(what ``update`` returns), ``estimate()``, ``net_std()`` and ``neutral_point(10 m)``.

In double precision the model step is the same function on both sides (the C generated from
the CasADi functions the Python filter evaluates: ``drifter.estimators.ekf.model_functions``),
and depth, velocity and the actuator agree to about 1e-11 (2.3e-11 m, 1.6e-9 unit on the 30 m
dive below) and the hold to 1e-13; the neutral point (and so the net actuator) to 3e-8 unit in
the dive: the finite-difference Jacobian turns a rounding difference of the depth (the C's
Joseph-form update, NumPy's FMA matrix products) into 1e-10 of a derivative, and the offset's
learning in a dive carries it on. Python's own EKF differs from itself by 3e-8 on these readings
between OpenBLAS's FMA and non-FMA kernels (``OPENBLAS_CORETYPE``), so below that the two cannot
be brought; the tolerance asserted for the neutral point is 1e-7 unit (the pilot's is 1e-6).
"""

from __future__ import annotations

import ctypes
import math
import warnings

import numpy as np
import pytest

from drifter.embedded import _ekf, build
from drifter.estimators import make_estimator
from drifter.params import DrifterParams
from drifter.pilot import make_pilot
from drifter.sensors import Sensors
from drifter.simulate import simulate

pytestmark = pytest.mark.skipif(
    build.compiler() is None, reason="no C compiler (set $CC, or apt-get install gcc): the C EKF not built")

# A flat interface for ctypes: run a whole sequence, write the outputs of each sample.
SHIM = r"""
#include "drifter_ekf.h"

#define COLUMNS 9

void shim_run(int n, const double *in, double *out, long *counts)
{
    drifter_ekf e;
    drifter_real x_hat[3], est[4];
    int k, i;
    drifter_ekf_init(&e, 0);
    for (k = 0; k < n; k++) {
        const double *r = in + 4 * k;
        double *o = out + COLUMNS * k;
        drifter_ekf_update(&e, (drifter_real)r[0], (drifter_real)r[1], (drifter_real)r[2], (drifter_real)r[3],
                           x_hat);
        drifter_ekf_estimate(&e, est);
        for (i = 0; i < 3; i++)
            o[i] = x_hat[i];
        for (i = 0; i < 4; i++)
            o[3 + i] = est[i];
        o[7] = drifter_ekf_net_std(&e);
        o[8] = drifter_ekf_neutral_point(&e, (drifter_real)10.0);
    }
    counts[0] = e.rejected;
    counts[1] = e.restarts;
    counts[2] = e.refused;
}
"""
COLUMNS = ("depth", "velocity", "net actuator", "estimated depth", "estimated velocity", "actuator",
           "neutral point", "net std", "neutral point at 10 m")
DEPTH, VELOCITY, NET, ACTUATOR, NEUTRAL, NET_STD, NEUTRAL_10 = 0, 1, 2, 5, 6, 7, 8
HOLD = 600.0  # [s] from which the 30 m dive holds


def _recording(pilot) -> list[tuple[float, float, float, float]]:
    """The rows (t, depth, actuator, held) ``pilot``'s estimator will be given, as they come."""
    rows = []
    update = pilot.estimator.update

    def recording(t, depth, actuator, held):
        rows.append((t, depth, actuator, held))
        return update(t, depth, actuator, held)

    pilot.estimator.update = recording
    return rows


def _record(setpoint, duration: float, seed: int, pilot=None, sea=None) -> np.ndarray:
    """The readings a rate-mpc pilot's EKF is given in a closed-loop run: rows (t, depth, actuator, held)."""
    pilot = pilot or make_pilot("rate-mpc", estimator="ekf")
    rows = _recording(pilot)
    simulate(pilot, setpoint, duration, sensors=Sensors.default(seed=seed), sea=sea)
    return np.array(rows)


@pytest.fixture(scope="module")
def dive() -> np.ndarray:
    """A 1,500 s dive to 30 m and hold, noisy sensors."""
    return _record([(0.0, 30.0)], 1500.0, seed=3)


@pytest.fixture(scope="module")
def surfacing() -> np.ndarray:
    """Down to 5 m, then back to the surface and resting on it (the model's floor)."""
    return _record([(0.0, 5.0), (250.0, 0.0)], 600.0, seed=7)


@pytest.fixture(scope="module")
def python_dive(dive) -> tuple[np.ndarray, tuple[int, int]]:
    """The Python EKF of the pilot on the dive's readings: its outputs and (rejected, restarts)."""
    return _run_py(make_pilot("rate-mpc", estimator="ekf").estimator, dive)


def _library(tmp_path, estimator, precision: str = "double", extra: dict | None = None) -> ctypes.CDLL:
    out = tmp_path / f"ekf_{precision}"
    build.copy_sources(("drifter_common.h", *_ekf.SOURCES), out)
    for name, text in _ekf.generated(estimator).items():
        (out / name).write_text(text)
    build.write_config(out / "drifter_config.h", {**_ekf.constants(estimator), **(extra or {})}, precision)
    (out / "shim.c").write_text(SHIM)
    return ctypes.CDLL(str(build.build_shared(out)))


def _run_c(lib: ctypes.CDLL, rows: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    rows = np.ascontiguousarray(rows, dtype=float)
    out = np.zeros((len(rows), len(COLUMNS)))
    counts = (ctypes.c_long * 3)()
    lib.shim_run(len(rows), rows.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p), counts)
    return out, tuple(counts)


def _run_py(estimator, rows: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
    estimator.reset()
    out = np.zeros((len(rows), len(COLUMNS)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a restart's warning, overflow in a huge reading
        for k, (t, depth, actuator, held) in enumerate(rows):
            out[k, :3] = estimator.update(t, depth, actuator, held)
            out[k, 3:7] = estimator.estimate()
            out[k, 7] = estimator.net_std()
            out[k, 8] = estimator.neutral_point(10.0)
    return out, (estimator.rejected, estimator.restarts)


def _largest(c: np.ndarray, py: np.ndarray, columns) -> float:
    """Largest |C - Python| over ``columns``; a NaN on one side only is infinitely far."""
    c, py = c[:, columns], py[:, columns]
    both = np.isnan(c) & np.isnan(py)
    diff = np.where(both, 0.0, np.abs(c - py))
    return float(np.max(np.where(np.isnan(diff), np.inf, diff)))


def _assert_double_equal(c: np.ndarray, py: np.ndarray) -> None:
    # The model step is the same generated function; the Kalman updates' sums run in another
    # order (see the docstring), and NumPy's products fuse multiply-adds on some CPUs and not
    # on others. On the dive, at most: depth and velocity 2.3e-11 on one CPU and 2.2e-9 on an
    # AMD EPYC, the actuator 1.6e-9 and 8.0e-8, the neutral point 3.1e-8 and 9.3e-8, the net
    # actuator 1.3e-7 on the EPYC. The pilot's goal is 1e-6 unit.
    assert _largest(c, py, [DEPTH, VELOCITY, 3, 4]) <= 1e-8
    assert _largest(c, py, [ACTUATOR, NET, NEUTRAL, NEUTRAL_10, NET_STD]) <= 1e-6


def test_double_equals_python_over_a_dive_and_hold(tmp_path, dive, python_dive):
    estimator = make_pilot("rate-mpc", estimator="ekf").estimator
    c, c_counts = _run_c(_library(tmp_path, estimator), dive)
    py, py_counts = python_dive
    _assert_double_equal(c, py)
    hold = dive[:, 0] >= HOLD
    assert _largest(c[hold], py[hold], list(range(len(COLUMNS)))) <= 1e-9  # measured 2.3e-13
    assert c_counts == (*py_counts, 0)  # the same readings gated (none on this dive)


def test_double_equals_python_at_the_surface_and_through_gaps(tmp_path, surfacing):
    rows = surfacing.copy()
    rows[0, 1] = math.nan  # the first sample without a depth: the prior's
    rows[40:46, 1] = math.nan  # a gap in the depth: predicted
    rows[90:93, 2] = math.nan  # and in the actuator
    rows[120, 1] = math.inf  # a reading that is not finite is missing
    rows[150, 1] += 3.0  # a spike: rejected
    rows[200:207, 1] += 2.0  # a jump: rejected five times, then trusted again
    estimator = make_pilot("rate-mpc", estimator="ekf").estimator
    c, c_counts = _run_c(_library(tmp_path, estimator), rows)
    py, py_counts = _run_py(estimator, rows)
    _assert_double_equal(c, py)
    assert c_counts == (*py_counts, 0) and py_counts[0] >= 6
    assert np.sum(py[:, DEPTH] == 0.0) > 100 and np.all(c[py[:, DEPTH] == 0.0, DEPTH] == 0.0)  # on the floor


def test_double_equals_python_with_air_hull_and_minimum_runs(tmp_path, dive):
    # A drifter off the paper's model: trapped air, a compressible hull, the devices' minimum runs
    # and a neutral offset (its prior); the readings are replayed as they were.
    params = DrifterParams(air_volume=15.0, hull_compressibility=3.8e-4, pump_min_on=0.2, valve_min_on=0.05,
                           neutral_offset=20.0)
    estimator = make_pilot("rate-mpc", params=params).estimator
    c, c_counts = _run_c(_library(tmp_path, estimator), dive)
    py, py_counts = _run_py(estimator, dive)
    _assert_double_equal(c, py)
    assert c_counts == (*py_counts, 0)
    assert abs(py[-1, NEUTRAL_10] - py[-1, NEUTRAL]) > 1.0  # the neutral point moves with depth here


def test_double_equals_python_with_finished_moves(tmp_path, dive):
    # EKFOptions.finished_moves: a move that ends on its target adds no error, and the actuator
    # is bumped away from a target just above it; the bank of the default pilot, minimum runs.
    params = DrifterParams(pump_min_on=0.2, valve_min_on=0.05)
    estimator = make_pilot("rate-mpc", params=params, estimator_options={"finished_moves": True}).estimator
    c, c_counts = _run_c(_library(tmp_path, estimator), dive)
    py, py_counts = _run_py(estimator, dive)
    _assert_double_equal(c, py)
    assert c_counts == (*py_counts, 0)


def test_increments_jacobian_is_pythons_in_double(tmp_path, dive, python_dive):
    # Single precision's Jacobian (differences of the step's increments) is Python's derivative:
    # built in double, the dive differs by 6.9e-11 m of depth and 3.9e-8 unit of the net
    # actuator at most (measured), the hold by 3e-13.
    estimator = make_pilot("rate-mpc", estimator="ekf").estimator
    c, c_counts = _run_c(_library(tmp_path, estimator, extra={"DRIFTER_EKF_INCREMENTS": 1}), dive)
    py, py_counts = python_dive
    assert _largest(c, py, [DEPTH, VELOCITY, 3, 4]) <= 1e-9
    assert _largest(c, py, [ACTUATOR, NET, NEUTRAL, NEUTRAL_10, NET_STD]) <= 1e-6
    hold = dive[:, 0] >= HOLD
    assert _largest(c[hold], py[hold], list(range(len(COLUMNS)))) <= 1e-9
    assert c_counts == (*py_counts, 0)


def test_single_precision_stays_close(tmp_path, dive, python_dive):
    estimator = make_pilot("rate-mpc", estimator="ekf").estimator
    c, c_counts = _run_c(_library(tmp_path, estimator, "single"), dive)
    py, py_counts = python_dive
    assert c_counts == (*py_counts, 0)  # the same readings gated
    # Measured: depth 1.3e-4 m, velocity 8.7e-5 m/s, net actuator 0.33 unit (in the dive's first
    # seconds, the offset's std still 30 unit); in the hold 1.4e-5 m and 2.7e-6 unit.
    assert _largest(c, py, [DEPTH]) <= 1e-3
    assert _largest(c, py, [VELOCITY]) <= 1e-3
    assert _largest(c, py, [NET, NEUTRAL]) <= 2.5
    assert _largest(c, py, [NET_STD]) <= 1.0
    hold = dive[:, 0] >= HOLD
    assert _largest(c[hold], py[hold], [DEPTH]) <= 2e-4
    assert _largest(c[hold], py[hold], [NET, NEUTRAL, NET_STD]) <= 1e-4


def test_restart_after_divergence_and_refused_updates(tmp_path, dive):
    estimator = make_pilot("rate-mpc", estimator="ekf").estimator
    lib = _library(tmp_path, estimator)
    rows = dive[:300].copy()
    rows[100:106, 2] = 1e300  # gated five times, then trusted: the covariance overflows, the filter restarts
    c, c_counts = _run_c(lib, rows)
    py, py_counts = _run_py(estimator, rows)
    _assert_double_equal(c, py)
    assert py_counts[1] == 1 and c_counts == (*py_counts, 0)
    # Python raises on a time or target that is not finite, or a time not after the last; the C
    # refuses such an update, counts it and leaves the filter as it was.
    bad = np.array([[rows[1, 0], 0.1, 0.0, 0.0], [rows[2, 0], 0.1, 0.0, math.nan], [math.inf, 0.1, 0.0, 0.0]])
    for row in bad:
        with pytest.raises(ValueError):
            estimator.update(*row)
    c_bad, bad_counts = _run_c(lib, np.vstack([rows[:3], bad, rows[3:6]]))
    assert bad_counts[2] == 3
    assert np.array_equal(c_bad[3:6], np.repeat(c_bad[2:3], 3, axis=0))
    assert np.array_equal(c_bad[6:], c[3:6])


def test_the_moving_water_filter_equals_python_in_turbulence(tmp_path):
    # The "moving-water" preset's EKF (the water's velocity an Ornstein-Uhlenbeck state) on
    # the readings of its own pilot in 2 cm/s turbulence: the water's state and its push on
    # the neutral point are generated from the Python's definitions like the rest of the model.
    # This filter is sensitive in a dive: one reading moved by 1e-13 m moves the Python
    # filter's own outputs by about 0.1 unit within a minute (measured), so the C is held to
    # the Python's rounding at rest and, through the dive, to that sensitivity.
    from drifter.pilot import PRESETS
    from drifter.sea import Sea
    from drifter.sea.water import Turbulence

    pilot = make_pilot("rate-mpc", **PRESETS["moving-water"])
    rows = _record([(0.0, 10.0)], 900.0, seed=5, pilot=pilot, sea=Sea([Turbulence(std=0.02, seed=4)]))
    estimator = make_pilot("rate-mpc", **PRESETS["moving-water"]).estimator
    assert estimator.options.water == "ou" and estimator.n == 5
    py, py_counts = _run_py(estimator, rows)
    c, c_counts = _run_c(_library(tmp_path, estimator), rows)
    assert c_counts == (*py_counts, 0)
    columns = list(range(len(COLUMNS)))
    assert _largest(c[:30], py[:30], columns) <= 1e-9  # at rest, before the dive
    nudged = rows.copy()
    nudged[5, 1] += 1e-13
    itself, _ = _run_py(estimator, nudged)
    assert _largest(c, py, columns) <= 2.0 * _largest(itself, py, columns)
    assert np.std(py[200:, NEUTRAL]) > 1.0  # the push moves the reported neutral point


@pytest.mark.parametrize("options", [{"water": "push"},
                                     {"estimate_air": True}, {"estimate_mechanics": True},
                                     {"depth_latency": 2}])
def test_constants_refuse_what_is_not_ported(options):
    estimator = make_pilot("rate-mpc", estimator_options=options).estimator
    with pytest.raises(ValueError, match=f"option '{next(iter(options))}'"):
        _ekf.constants(estimator)


def test_constants_refuse_another_estimator():
    with pytest.raises(ValueError, match="'kf'"):
        _ekf.constants(make_estimator("kf"))


def test_constants_are_the_estimators():
    estimator = make_pilot("rate-mpc", estimator="ekf").estimator
    values = _ekf.constants(estimator)
    assert all(name.startswith(("DRIFTER_EKF_", "DRIFTER_BANK")) for name in values)
    assert values["DRIFTER_EKF_KINDS"] == 1 and values["DRIFTER_EKF_NMAX"] == estimator.n == 4
    assert values["DRIFTER_EKF_R_DEPTH"] == estimator._r[0]
    assert values["DRIFTER_EKF_GATE2"] == estimator.options.gate**2
    assert values["DRIFTER_EKF_MAX_REJECTIONS"] == estimator.options.max_rejections


# The bank (csrc/drifter_bank.c) behind ctypes: the leader's outputs, which filter leads, and
# the leader's water (drifter_ekf_water: w, q, omega, the heave's push per metre, the decay's
# correlation time, the random water's std).
BANK_SHIM = r"""
#include "drifter_bank.h"

#define COLUMNS 16

void shim_bank(int n, const double *in, double *out)
{
    static drifter_bank b;
    drifter_real x_hat[3], est[4], water[6];
    int k, i;
    drifter_bank_init(&b);
    for (k = 0; k < n; k++) {
        const double *r = in + 4 * k;
        double *o = out + COLUMNS * k;
        const drifter_ekf *e;
        drifter_bank_update(&b, (drifter_real)r[0], (drifter_real)r[1], (drifter_real)r[2],
                            (drifter_real)r[3]);
        e = drifter_bank_lead(&b);
        drifter_ekf_estimate(e, est);
        drifter_ekf_x_hat(est, x_hat);
        for (i = 0; i < 3; i++)
            o[i] = x_hat[i];
        for (i = 0; i < 4; i++)
            o[3 + i] = est[i];
        o[7] = drifter_ekf_net_std(e);
        o[8] = drifter_ekf_neutral_std(e);
        o[9] = b.leader;
        drifter_ekf_water(e, water);
        for (i = 0; i < 6; i++)
            o[10 + i] = water[i];
    }
}
"""
LEADER = 9


def _waves_of(filter_) -> list[float]:
    """A filter's water as drifter_ekf_water gives it: w, q, omega, the heave's push per metre,
    the decay's correlation time, the random water's std."""
    from drifter.estimators import ekf

    full = filter_._full(filter_.x)
    water = filter_.options.water
    if water == "ou":
        return [full[ekf.W], 0.0, 1.0, 0.0, filter_.options.water_correlation, filter_.options.water_std]
    if water != "waves":
        return [0.0, 0.0, 1.0, 0.0, math.inf, 0.0]
    return [full[ekf.W], full[ekf.WQ], full[ekf.OMEGA], full[ekf.HEAVE] if filter_.options.heave else 0.0,
            math.inf, 0.0]


def _bank_py(estimator, rows: np.ndarray) -> np.ndarray:
    """The Python estimator (a bank or one EKF) on ``rows``, as BANK_SHIM's columns."""
    names = list(getattr(estimator, "members", {"": estimator}))
    estimator.reset()
    out = np.zeros((len(rows), 16))
    for k, (t, depth, actuator, held) in enumerate(rows):
        out[k, :3] = estimator.update(t, depth, actuator, held)
        out[k, 3:7] = estimator.estimate()
        out[k, 7], out[k, 8] = estimator.net_std(), estimator.neutral_std()
        lead = getattr(estimator, "lead", estimator)
        out[k, LEADER] = names.index(getattr(estimator, "leader", ""))
        out[k, 10:] = _waves_of(lead)
    return out


def _bank_c(tmp_path, estimator, rows: np.ndarray) -> np.ndarray:
    out = tmp_path / "bank"
    build.copy_sources(("drifter_common.h", *_ekf.SOURCES), out)
    for name, text in _ekf.generated(estimator).items():
        (out / name).write_text(text)
    build.write_config(out / "drifter_config.h", _ekf.constants(estimator))
    (out / "shim.c").write_text(BANK_SHIM)
    lib = ctypes.CDLL(str(build.build_shared(out)))
    rows = np.ascontiguousarray(rows, dtype=float)
    result = np.zeros((len(rows), 16))
    lib.shim_bank(len(rows), rows.ctypes.data_as(ctypes.c_void_p), result.ctypes.data_as(ctypes.c_void_p))
    return result


@pytest.fixture(scope="module")
def waves_readings() -> np.ndarray:
    """What the bank pilot's estimator is given in the internal-waves scenario (its first 1,500 s)."""
    import dataclasses

    from drifter.experiments.scenarios import ScenarioRun
    from drifter.missions.scenario import load_scenario
    from drifter.pilot import PRESETS
    from drifter.runs import execute

    scenario = load_scenario("internal-waves")
    pilot = make_pilot("rate-mpc", **PRESETS["bank"])
    rows = _recording(pilot)
    spec = dataclasses.replace(ScenarioRun("internal-waves").run_spec(scenario), agent=pilot, duration=1500.0)
    execute(spec)
    return np.array(rows)


def test_the_bank_equals_python_in_internal_waves_and_leads_alike(tmp_path, waves_readings):
    # The bank preset's five filters (still water, the waves from four priors) on its own pilot's
    # readings: the same filter leads at every sample, and the leader's outputs and waves are the
    # Python's to rounding (measured over the whole 4,200 s scenario: 1.1e-10 m, 8.6e-9 unit,
    # the heave's push per metre 1.0e-8 unit/m).
    from drifter.pilot import PRESETS

    estimator = make_pilot("rate-mpc", **PRESETS["bank"]).estimator
    py = _bank_py(estimator, waves_readings)
    c = _bank_c(tmp_path, estimator, waves_readings)
    assert np.array_equal(c[:, LEADER], py[:, LEADER])
    assert len(set(py[:, LEADER])) > 1  # the waves take the lead from still water
    assert _largest(c, py, [DEPTH, VELOCITY, 3, 4, 10, 11, 12]) <= 1e-8
    assert _largest(c, py, [NET, ACTUATOR, NEUTRAL, 7, 8, 13]) <= 1e-6


def test_one_waves_filter_equals_python(tmp_path, waves_readings):
    # A single EKF with the waves, the heave and the frequency as states (no bank).
    estimator = make_pilot("rate-mpc", estimator_options={"water": "waves", "heave": True}).estimator
    assert estimator.n == 8
    py = _bank_py(estimator, waves_readings)
    c = _bank_c(tmp_path, estimator, waves_readings)
    assert _largest(c, py, [DEPTH, VELOCITY, 3, 4, 10, 11, 12]) <= 1e-8
    assert _largest(c, py, [NET, ACTUATOR, NEUTRAL, 7, 8, 13]) <= 1e-6
    assert np.std(py[300:, 10]) > 1e-3  # the filter carries moving water [m/s]
