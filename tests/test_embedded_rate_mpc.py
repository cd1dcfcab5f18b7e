"""The generated pilot's rate-mpc controller (``csrc/drifter_rate_mpc.c``) equals the Python one.

The controller of ``make_pilot("rate-mpc")`` is recorded inside a noisy closed-loop pilot run
(a 1,500 s dive to 10 m and its hold): every ``(t, x, r)`` it was given and what it returned.
The C controller, fed the same, returns the same targets to 1e-6 unit in double precision
(measured 1.6e-8) with the same ``changed`` and failure counts; a restart, readings beyond the
surface and the end stops, the learned mechanics and the failure policy agree too, and so does
a dive whose plan reaches an end stop (up to 39 end-stop rows active at once: the QP's
workspace has room for a row per variable). The C solves each step's QP from the last step's
working set (``drifter_qpb``), the Python controller with DAQP from the last multipliers: the
QP's answer is unique, so the targets agree all the same. In single precision it builds and
follows within a unit (measured 0.56): the QP's Hessian has a condition number near 3e7, beyond
float's 1e-7.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from c_controller import ShimController  # the test helper next to this file
from drifter.controllers.base import make_controller
from drifter.controllers.qp import QPResult, register_backend
from drifter.embedded import _rate_mpc
from drifter.embedded.build import build_shared, compiler, copy_sources, write_config
from drifter.params import DrifterParams
from drifter.pilot import make_pilot
from drifter.sensors import Sensors
from drifter.simulate import simulate

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler (set $CC or install gcc)")

# Flat functions over the controller's state for ctypes.
SHIM = """#include "drifter_rate_mpc.h"
int shim_size(void) { return (int)sizeof(drifter_controller); }
void shim_init(void *c) { drifter_controller_init((drifter_controller *)c); }
double shim_step(void *c, double t, const double *x, double r)
{
    drifter_real xs[3];
    xs[0] = (drifter_real)x[0];
    xs[1] = (drifter_real)x[1];
    xs[2] = (drifter_real)x[2];
    return (double)drifter_controller_step((drifter_controller *)c, (drifter_real)t, xs, (drifter_real)r);
}
int shim_changed(void *c) { return drifter_controller_changed((drifter_controller *)c); }
void shim_restart(void *c) { drifter_controller_restart((drifter_controller *)c); }
void shim_reframe(void *c, double shift)
{
    drifter_controller_reframe((drifter_controller *)c, (drifter_real)shift);
}
int shim_failures(void *c) { return drifter_controller_failures((drifter_controller *)c); }
/* End-stop rows in the last solve's working set (0 when the end stops were not in the QP). */
int shim_end_rows(void *c)
{
    const drifter_controller *k = (const drifter_controller *)c;
    int j, count = 0;
    if (!k->have_start || k->start_rows != 2 * DRIFTER_RATE_MPC_N)
        return 0;
    for (j = 0; j < DRIFTER_RATE_MPC_N; ++j)
        count += k->start[DRIFTER_RATE_MPC_NZ + DRIFTER_RATE_MPC_N + j] != 0;
    return count;
}
"""


class Recorder:
    """Wraps a pilot's controller: records each step's input and output, and each restart."""

    def __init__(self, inner) -> None:
        self.inner, self.events = inner, []
        self.name, self.params, self.dt = inner.name, inner.params, inner.dt

    def reset(self) -> None:
        self.inner.reset()
        self.events.clear()

    def restart(self) -> None:
        self.inner.restart()
        self.events.append(("restart",))

    def reframe(self, shift: float) -> None:
        self.inner.reframe(shift)
        self.events.append(("reframe", float(shift)))

    def step(self, t, x, r):
        x = np.array(x, dtype=float)
        u = self.inner.step(t, x.copy(), r)
        self.events.append(("step", float(t), x, float(r), float(u), getattr(self.inner, "changed", True),
                            self.inner.solver_failures))
        return u

    def settings(self):
        return self.inner.settings()


class CController(ShimController):
    """The C controller built from ``controller``'s constants in ``precision``."""

    def __init__(self, directory, controller, precision: str = "double", **extra) -> None:
        write_config(directory / "drifter_config.h", {**_rate_mpc.constants(controller), **extra}, precision)
        copy_sources(("drifter_common.h", *_rate_mpc.SOURCES), directory)
        (directory / "shim.c").write_text(SHIM)
        self.lib = ctypes.CDLL(str(build_shared(directory)))
        self.lib.shim_step.restype = ctypes.c_double
        self.lib.shim_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_double]
        self.state = ctypes.create_string_buffer(self.lib.shim_size())
        self.lib.shim_init(self.state)

    def step(self, t: float, x, r: float) -> float:
        x = np.ascontiguousarray(x, dtype=float)
        return self.lib.shim_step(self.state, t, x.ctypes.data_as(ctypes.c_void_p), r)



def record(seed: int = 3, hold: bool = True):
    """The controller's events in a noisy closed-loop pilot run, and the controller."""
    pilot = make_pilot("rate-mpc", hold=hold)
    recorder = Recorder(pilot.controller)
    pilot.controller = recorder
    simulate(pilot, 10.0, 1500.0, sensors=Sensors.default(seed=seed))
    return recorder.events, recorder.inner


def replay(events, c: CController) -> tuple[float, int]:
    """Feed the events to ``c``; the largest difference of the targets, and the samples compared."""
    worst, count = 0.0, 0
    for event in events:
        if event[0] == "restart":
            c.restart()
            continue
        if event[0] == "reframe":
            c.reframe(event[1])
            continue
        _, t, x, r, u, changed, failures = event
        u_c = c.step(t, x, r)
        worst = max(worst, abs(u_c - u))
        count += 1
        assert c.changed == changed and c.failures == failures, t
    return worst, count


def steps(events, c):
    """The step events of a recording, each after the reframes before it are given to ``c``."""
    for event in events:
        if event[0] == "reframe":
            c.reframe(event[1])
        elif event[0] == "step":
            yield event


def python_events(controller, inputs, restart_at=()):
    """A fresh Python ``controller`` over ``inputs`` ``(t, x, r)``, restarted before the given samples."""
    controller.reset()
    events = []
    for k, (t, x, r) in enumerate(inputs):
        if k in restart_at:
            controller.restart()
            events.append(("restart",))
        u = controller.step(t, x.copy(), r)
        events.append(("step", t, x, r, u, getattr(controller, "changed", True), controller.solver_failures))
    return events


@pytest.fixture(scope="module")
def run():
    return record()


@pytest.fixture(scope="module")
def inputs(run):
    return [(e[1], e[2], e[3]) for e in run[0] if e[0] == "step"]


@pytest.fixture(scope="module")
def double(run, tmp_path_factory):
    return tmp_path_factory.mktemp("rate-mpc"), run[1]


def test_the_pilot_run_matches_in_double_precision(run, double):
    events, controller = run
    worst, count = replay(events, CController(*double))
    assert count > 100  # the dive until the planner takes the hold
    assert worst <= 1e-6  # measured 1.6e-8


def test_single_precision_builds_and_follows(run, tmp_path):
    events, controller = run
    c = CController(tmp_path, controller, "single")
    diffs = []
    for _, t, x, r, u, _, _ in steps(events, c):
        diffs.append(abs(c.step(t, x, r) - u))
    assert max(diffs) < 3.0  # measured 0.56 unit
    assert np.median(diffs) < 1e-3  # measured 7e-7: most samples follow closely


def test_a_restart_matches(inputs, double):
    controller = make_pilot("rate-mpc").controller
    events = python_events(controller, inputs[:130], restart_at=(60, 61, 100))
    worst, _ = replay(events, CController(double[0], controller))
    assert worst <= 1e-6


def test_readings_beyond_the_surface_and_the_end_stops(inputs, double):
    """A depth above the surface is the surface, an actuator beyond an end stop that end stop."""
    controller = make_pilot("rate-mpc").controller
    odd = [(t, x.copy(), r) for t, x, r in inputs[:80]]
    for k in range(0, 12, 3):
        odd[k][1][0] = -0.05
    odd[40][1][2] = 900.0
    odd[41][1][2] = -900.0
    worst, _ = replay(python_events(controller, odd), CController(double[0], controller))
    assert worst <= 1e-6


@pytest.mark.parametrize("options", [{}, {"adapt": False}], ids=["adapt-mechanics", "no-adapt"])
def test_other_options_match(inputs, tmp_path, options):
    """The controller alone learns k_uF / m and k / m too (``adapt_mechanics``, its default), or nothing."""
    controller = make_controller("rate-mpc", make_pilot("rate-mpc").controller.params, **options)
    events = python_events(controller, inputs)
    worst, _ = replay(events, CController(tmp_path, controller))
    assert worst <= 1e-6


def test_refused_input_is_nan_and_leaves_the_state(inputs, double):
    controller = make_pilot("rate-mpc").controller
    c = CController(double[0], controller)
    events = python_events(controller, inputs[:20])
    for k, (_, t, x, r, u, _, _) in enumerate(events):
        if k == 10:
            assert math.isnan(c.step(t, [math.nan, x[1], x[2]], r))
            assert math.isnan(c.step(math.nan, x, r))
            assert math.isnan(c.step(t, x, 101.0))  # beyond max_depth
            with pytest.raises(ValueError):
                controller.step(t, [math.nan, x[1], x[2]], r)
        assert abs(c.step(t, x, r) - u) <= 1e-6


def test_the_failure_policy_holds_the_actuator(inputs, tmp_path):
    """Every solve failing: the actuator held (its reading within the end stops), each failure counted."""
    register_backend("failing", lambda *args: QPResult(None, False, "infeasible"))
    controller = make_controller("rate-mpc", make_pilot("rate-mpc").controller.params, qp_solver="failing",
                                 adapt_mechanics=False)
    with pytest.warns(RuntimeWarning):
        events = python_events(controller, inputs[:30])
    c = CController(tmp_path, controller, DRIFTER_QP_ITER_MAX=0)
    worst, _ = replay(events, c)
    assert worst == 0.0 and c.failures == 30


def test_constants_refuse_another_controller():
    with pytest.raises(ValueError, match="rate-mpc"):
        _rate_mpc.constants(make_controller("pid"))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 5, 8])
def test_a_controller_held_run_matches(seed, tmp_path):
    """Without the planner the controller runs all 1,500 samples (measured 1.2e-7 at worst)."""
    events, controller = record(seed, hold=False)
    worst, count = replay(events, CController(tmp_path, controller))
    assert count == 1500 and worst <= 1e-6


def test_an_ascent_matches(tmp_path):
    """A 10 -> 2 m ascent: its plan brakes on less than the valve's rate (ascent_margin)."""
    params = DrifterParams()
    pilot = make_pilot("rate-mpc", params)
    assert pilot.controller.options.ascent_margin > 0.0
    recorder = Recorder(pilot.controller)
    pilot.controller = recorder
    simulate(pilot, 2.0, 400.0, params=params, x0=[10.0, 0.0, params.neutral_point(10.0)],
             sensors=Sensors.default(seed=1))
    worst, count = replay(recorder.events, CController(tmp_path, recorder.inner))
    assert count > 50 and worst <= 1e-6


@pytest.mark.parametrize(
    ("u_max", "depth", "rows"),
    [(None, 80.0, 30), pytest.param(200.0, 30.0, 20, marks=pytest.mark.slow)],
    ids=["default-to-80m", "u_max-200-to-30m"],
)
def test_a_dive_to_the_end_stop_matches(tmp_path, u_max, depth, rows):
    """A deep dive plans at the end stop: an end-stop row active for each interval after it reaches it.

    With room for only 8 active rows the C failed these solves (``DRIFTER_QP_WORKSPACE``: 129
    failures to 80 m, 94 with u_max 200 to 30 m) where the Python solves them all. Measured
    (seed 0, 600 s): to 80 m 39 end-stop rows active at once, 1.2e-8 unit apart; with u_max
    200 to 30 m 29 rows, 1.7e-8 (seeds 1 and 3: at most 2.7e-8).
    """
    params = DrifterParams() if u_max is None else DrifterParams().replace(u_max=u_max)
    pilot = make_pilot("rate-mpc", params)
    recorder = Recorder(pilot.controller)
    pilot.controller = recorder
    simulate(pilot, depth, 600.0, sensors=Sensors.default(seed=0))
    c = CController(tmp_path, recorder.inner)
    worst, most = 0.0, 0
    for _, t, x, r, u, changed, failures in steps(recorder.events, c):
        worst = max(worst, abs(c.step(t, x, r) - u))
        most = max(most, c.lib.shim_end_rows(c.state))
        assert c.changed == changed and c.failures == failures == 0, t
    assert most >= rows  # measured 39 (to 80 m), 29 (u_max 200 to 30 m)
    assert worst <= 1e-6  # measured 1.2e-8, 1.7e-8
