"""The MCCMPC controller in C (``drifter_mccmpc.c``) against :class:`~drifter.controllers.mccmpc.MCCMPC`.

The inputs ``(t, x, r)`` the Python controller gets inside a noisy closed-loop pilot run
(``make_pilot("mccmpc")``, a 1,500 s dive to 10 m and hold) are recorded and fed to the C:
targets, ``changed`` and the failure count are compared at every sample, and so is each
step's problem (free-response error, impulse responses, move bounds, the QP's ``H``, ``f``
and bounds, the three cases' costs). Then single precision, the refused inputs, the surface
and end stops, the ZOH's series-exponential path and the configurations ``constants`` refuses.
"""

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest

from c_controller import ShimController  # the test helper next to this file
from drifter.controllers import make_controller
from drifter.controllers.incremental import CondensedCost
from drifter.controllers.mccmpc import MCCMPC
from drifter.embedded import _mccmpc, build
from drifter.params import DrifterParams
from drifter.pilot import make_pilot
from drifter.plant import Plant
from drifter.sensors import Sensors
from drifter.simulate import simulate

pytestmark = pytest.mark.skipif(build.compiler() is None, reason="no C compiler (set $CC or install gcc)")

# Measured on the recorded dive (x86-64, gcc -O2): double 1.1e-11 unit, single 3.6e-4 unit.
DOUBLE_TOL = 1e-6
SINGLE_TOL = 2e-3

# Flat functions over the controller's public API and its struct (the step's problem).
SHIM = r"""
#include <stddef.h>
#include "drifter_mccmpc.h"

size_t shim_size(void);
void shim_init(void *c);
double shim_step(void *c, double t, double d, double v, double u, double r);
int shim_changed(const void *c);
void shim_restart(void *c);
int shim_failures(const void *c);
void shim_problem(const void *c, double *e0, double *h, double *s, double *H, double *f, double *lo,
                  double *up);

size_t shim_size(void) { return sizeof(drifter_controller); }
void shim_init(void *c) { drifter_controller_init((drifter_controller *)c); }
double shim_step(void *c, double t, double d, double v, double u, double r) {
    drifter_real x[3];
    x[0] = (drifter_real)d;
    x[1] = (drifter_real)v;
    x[2] = (drifter_real)u;
    return (double)drifter_controller_step((drifter_controller *)c, (drifter_real)t, x, (drifter_real)r);
}
int shim_changed(const void *c) { return drifter_controller_changed((const drifter_controller *)c); }
void shim_restart(void *c) { drifter_controller_restart((drifter_controller *)c); }
int shim_failures(const void *c) { return drifter_controller_failures((const drifter_controller *)c); }
void shim_problem(const void *cv, double *e0, double *h, double *s, double *H, double *f, double *lo,
                  double *up) {
    const drifter_controller *c = (const drifter_controller *)cv;
    int i;
    for (i = 0; i < DRIFTER_MCCMPC_NP; ++i) {
        e0[i] = c->e0[i];
        h[i] = c->h[0][i];
        h[DRIFTER_MCCMPC_NP + i] = c->h[1][i];
    }
    s[0] = c->rate_up;
    s[1] = c->rate_down;
    s[2] = c->weight;
    for (i = 0; i < 3; ++i) s[3 + i] = c->cost[i];
    s[6] = c->last_case;
    for (i = 0; i < DRIFTER_MCCMPC_NC; ++i) {  /* H is packed (its lower triangle): unpacked here */
        int k;
        for (k = 0; k < DRIFTER_MCCMPC_NC; ++k)
            H[i * DRIFTER_MCCMPC_NC + k] = c->H[i >= k ? i * (i + 1) / 2 + k : k * (k + 1) / 2 + i];
    }
    for (i = 0; i < DRIFTER_MCCMPC_NC; ++i) f[i] = c->f[i];
    for (i = 0; i < 2 * DRIFTER_MCCMPC_NC; ++i) {
        lo[i] = c->lower[i];
        up[i] = c->upper[i];
    }
}
"""


class CController(ShimController):
    """The C controller of ``controller``'s configuration, built in ``directory``."""

    def __init__(self, controller: MCCMPC, directory: Path, precision: str = "double") -> None:
        directory.mkdir(parents=True, exist_ok=True)
        build.copy_sources(("drifter_common.h", *_mccmpc.SOURCES), directory)
        build.write_config(directory / "drifter_config.h", _mccmpc.constants(controller), precision)
        (directory / "shim.c").write_text(SHIM)
        lib = ctypes.CDLL(str(build.build_shared(directory)))
        lib.shim_size.restype = ctypes.c_size_t
        lib.shim_step.restype = ctypes.c_double
        lib.shim_step.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 5
        for name in ("shim_init", "shim_changed", "shim_restart", "shim_failures"):
            getattr(lib, name).argtypes = [ctypes.c_void_p]
        lib.shim_problem.argtypes = [ctypes.c_void_p] * 8
        self.lib, self.Np, self.Nc = lib, controller.Np, controller.Nc
        self.state = ctypes.create_string_buffer(lib.shim_size())
        lib.shim_init(self.state)

    def step(self, t: float, x, r: float) -> float:
        return self.lib.shim_step(self.state, float(t), *map(float, x), float(r))


    def problem(self) -> dict[str, np.ndarray]:
        """The last step's problem as the struct holds it (``H``, ``f``, bounds: case b's QP)."""
        Np, Nc = self.Np, self.Nc
        out = {"e0": np.zeros(Np), "h": np.zeros(2 * Np), "s": np.zeros(7), "H": np.zeros(Nc * Nc),
               "f": np.zeros(Nc), "lower": np.zeros(2 * Nc), "upper": np.zeros(2 * Nc)}
        self.lib.shim_problem(self.state, *(a.ctypes.data_as(ctypes.c_void_p) for a in out.values()))
        return out


def _record(hold: bool = True, params: DrifterParams | None = None, r: float = 10.0, d0: float = 0.0,
            duration: float = 1500.0):
    """The pilot's controller and its events in a noisy 1,500 s dive to 10 m and hold (or from
    ``d0`` to ``r`` in ``params``' drifter): ("step", t, x, r, u_c, changed, failures) and
    ("restart",)."""
    pilot = make_pilot("mccmpc", hold=hold)
    controller = pilot.controller
    events = []
    step, restart = controller.step, controller.restart

    def recorded_step(t, x, r):
        u = step(t, x, r)
        events.append(("step", float(t), np.array(x, dtype=float), float(r), u,
                       bool(getattr(controller, "changed", True)), controller.solver_failures))
        return u

    def recorded_restart():
        events.append(("restart",))
        restart()

    controller.step, controller.restart = recorded_step, recorded_restart
    truth = params or DrifterParams()
    simulate(pilot, r, duration, params=truth, x0=[d0, 0.0, truth.neutral_point(d0)],
             sensors=Sensors.default(seed=1))
    return controller, events


@pytest.fixture(scope="module")
def dive():
    """The default pilot's run: the planner holds once the dive has arrived (about 120 steps of
    the controller)."""
    controller, events = _record()
    assert sum(e[0] == "step" for e in events) > 100
    return controller, events


def _replay(c: CController, events) -> float:
    """Feed the recorded events to ``c``; the largest target difference [unit]."""
    worst = 0.0
    for event in events:
        if event[0] == "restart":
            c.restart()
            continue
        _, t, x, r, u, changed, failures = event
        worst = max(worst, abs(c.step(t, x, r) - u))
        assert c.changed == changed
        assert c.failures == failures
    return worst


def test_double_equals_python_on_a_noisy_dive(dive, tmp_path):
    controller, events = dive
    worst = _replay(CController(controller, tmp_path / "c"), events)
    assert worst <= DOUBLE_TOL, worst


def test_double_equals_python_on_an_ascent_in_its_braking_envelope(tmp_path):
    # A 10 -> 2 m ascent of a drifter with 20 % more drag and a weaker gain, pump and valve: the
    # pump's moves bounded by the valve's braking envelope (MCCMPCOptions.ascent_envelope).
    truth = DrifterParams().scaled({"k": 1.2, "k_uF": 0.8, "k_p": 0.8, "k_pq": 0.8})
    controller, events = _record(params=truth, r=2.0, d0=10.0, duration=300.0)
    assert controller.options.ascent_envelope > 0.0
    assert _replay(CController(controller, tmp_path), events) <= 1e-6


@pytest.mark.slow
def test_double_equals_python_when_the_controller_holds(tmp_path):
    """Without the planner the controller holds the depth itself: 1,500 steps."""
    controller, events = _record(hold=False)
    assert sum(e[0] == "step" for e in events) == 1500
    worst = _replay(CController(controller, tmp_path / "c"), events)
    assert worst <= DOUBLE_TOL, worst


def test_each_step_forms_python_problem(dive, tmp_path):
    """Free response, impulse responses, bounds, case b's QP and the three costs, at every sample."""
    controller, events = dive
    c = CController(controller, tmp_path / "c")
    ref = MCCMPC(controller.params, controller.options)
    p, Nc = ref.params, ref.Nc
    for event in events:
        if event[0] == "restart":
            c.restart()
            ref.restart()
            continue
        _, t, x, r = event[:4]
        clamped = np.array([max(x[0], 0.0), x[1], min(max(x[2], p.u_min), p.u_max)])
        prob = ref.problem(clamped, r)
        costs = ref.solve(prob).costs
        ref.step(t, x, r)
        c.step(t, x, r)
        got = c.problem()
        n = prob.e0.size  # the step's horizon (MCCMPC.horizon): the struct's first n entries
        assert n == ref.horizon(clamped, r)
        np.testing.assert_allclose(got["e0"][:n], prob.e0, rtol=0, atol=1e-11)
        impulses = np.r_[got["h"][:n], got["h"][c.Np:c.Np + n]]
        np.testing.assert_allclose(impulses, np.r_[prob.Phi_v[:, 0], prob.Phi_p[:, 0]], rtol=1e-12,
                                   atol=1e-15)
        assert got["s"][:3].tolist() == pytest.approx([prob.rate_up, prob.rate_down, prob.R], rel=1e-15)
        cost = CondensedCost.build(prob.Phi_v, prob.e0, prob.R)
        np.testing.assert_allclose(got["H"], cost.H.ravel(), rtol=1e-12)
        np.testing.assert_allclose(got["f"], cost.f, rtol=1e-9, atol=1e-9 * np.abs(cost.f).max())
        np.testing.assert_array_equal(got["lower"], np.r_[np.full(Nc, -prob.rate_down), np.zeros(Nc)])
        upper = np.r_[np.full(Nc, prob.rate_up), np.full(Nc, p.u_max - prob.x3)]
        np.testing.assert_array_equal(got["upper"], upper)
        np.testing.assert_allclose(got["s"][3:6], [costs[k] for k in "abc"], rtol=1e-10)


def test_single_precision_builds_and_stays_close(dive, tmp_path):
    controller, events = dive
    c = CController(controller, tmp_path / "c", precision="single")
    worst = 0.0
    for event in events:
        if event[0] == "step":
            _, t, x, r, u = event[:5]
            worst = max(worst, abs(c.step(t, x, r) - u))
    assert worst <= SINGLE_TOL, worst
    assert c.failures == 0


def test_refused_readings_hold_and_keep_the_memory(tmp_path):
    """What Controller.step refuses (NaN, inf, a setpoint out of range) holds the actuator reading,
    counts a failure and leaves the memory: the next steps equal Python's without that reading."""
    ref = make_controller("mccmpc")
    c = CController(ref, tmp_path / "c")
    x = [2.0, 0.05, 30.0]
    assert c.step(0.0, x, 10.0) == pytest.approx(ref.step(0.0, x, 10.0), abs=1e-9)
    for t, reading, r, held in ((1.0, [math.nan, 0.05, 30.0], 10.0, 30.0),
                                (1.0, [2.0, math.inf, 30.0], 10.0, 30.0),
                                (1.0, [2.0, 0.05, math.nan], 10.0, 0.0),
                                (1.0, [2.0, 0.05, 30.0], -1.0, 30.0),
                                (1.0, [2.0, 0.05, 30.0], math.nan, 30.0),
                                (math.nan, [2.0, 0.05, 30.0], 10.0, 30.0)):
        failures = c.failures
        assert c.step(t, reading, r) == held
        assert c.failures == failures + 1
        with pytest.raises(ValueError):
            ref.step(t, reading, r)
    x = [2.1, 0.06, 31.0]
    assert c.step(1.0, x, 10.0) == pytest.approx(ref.step(1.0, x, 10.0), abs=1e-9)


def test_surface_and_end_stops_are_clamped_as_in_python(tmp_path):
    ref = make_controller("mccmpc")
    c = CController(ref, tmp_path / "c")
    readings = [[-0.05, -0.01, 0.0], [-0.2, 0.0, -470.0], [0.0, -0.1, 500.0], [0.3, 0.02, 461.0],
                [0.4, 0.03, 455.0], [0.0, -0.2, -465.0], [5.0, 0.1, -100.0], [5.2, 0.05, 2.0]]
    for k, x in enumerate(readings):
        for r in (0.0, 10.0, 100.0):
            assert c.step(float(k), x, r) == pytest.approx(ref.step(float(k), x, r), abs=1e-9)
    assert c.failures == ref.solver_failures == 0


def test_short_sample_takes_the_series_exponential(tmp_path, monkeypatch):
    """At dt = 0.01 s the valve branch's poles are close ((a + g) dt < 1): Python takes
    scipy.linalg.expm, the C its series; a closed loop on the exact plant stays equal."""
    from drifter import model

    calls = []
    expm = model.discretize
    monkeypatch.setattr(model, "discretize", lambda *a: calls.append(1) or expm(*a))
    dt = 0.01
    ref = make_controller("mccmpc", dt=dt, min_move=0.0)  # its moves are below 0.01 unit
    c = CController(ref, tmp_path / "c")
    plant, x = Plant(ref.params), np.zeros(3)
    worst = 0.0
    for k in range(100):
        u = ref.step(dt * k, x, 3.0)
        worst = max(worst, abs(c.step(dt * k, x, 3.0) - u) / (abs(u) + 1e-12))
        x = plant.step(x, u, dt)
    assert len(calls) >= 100 and x[2] > 0.002  # it moved (a 0.7 s horizon moves slowly)
    assert worst <= 1e-9, worst


def test_constants_refuse_what_the_c_does_not_implement():
    with pytest.raises(ValueError, match="literal"):
        _mccmpc.constants(make_controller("mccmpc", literal=True))
    with pytest.raises(ValueError, match="MCCMPC"):
        _mccmpc.constants(make_controller("pid"))
    values = _mccmpc.constants(make_pilot("mccmpc").controller)
    assert values["DRIFTER_QP_NMAX"] >= values["DRIFTER_MCCMPC_NC"]
    assert values["DRIFTER_QP_MMAX"] >= values["DRIFTER_MCCMPC_NC"]
