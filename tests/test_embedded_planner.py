"""The C hold planner (``csrc/drifter_planner.c``) equals :class:`drifter.planner.HoldPlanner`.

The planner's calls (engage and step, their arguments and results) are recorded inside a noisy
closed-loop run of the rate-mpc pilot whose plant's devices run longer than the pilot knows (so
the planner plans often), then replayed in order into the C planner, whose state evolves from
its own calls: its decisions must be the Python's, its targets and band equal to 1e-9 in double
precision; single precision is held to what was measured.
"""

from __future__ import annotations

import ctypes
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from drifter import DrifterParams, simulate
from drifter import planner as hold
from drifter.embedded import _planner, build
from drifter.pilot import make_pilot
from drifter.planner import Forecast, HoldPlanner
from drifter.sensors import Sensors

pytestmark = pytest.mark.skipif(build.compiler() is None,
                                reason="no C compiler found (set $CC, or install one: apt-get install gcc)")

# The pilot's documented minimum on-times [s], and the plant's: its devices overshoot small moves.
DOCUMENTED = {"pump_min_on": 0.2, "valve_min_on": 0.05}
LONGER = {"pump_min_on": 0.4, "valve_min_on": 0.1}

# The fields of drifter_forecast, as Forecast names them (its water and push are still water's).
FIELDS = ("depth", "velocity", "actuator", "neutral", "slope", "neutral_std", "return_std")


def _fill(first: int) -> str:
    """C lines setting drifter_forecast f from the doubles x[first], x[first + 1], ..."""
    return "".join(f"    f.{name} = (drifter_real)x[{first + i}];\n" for i, name in enumerate(FIELDS))


SHIM = r"""
#include "drifter_planner.h"
unsigned long shim_size(void) { return (unsigned long)sizeof(drifter_planner); }
void shim_init(void *p) { drifter_planner_init((drifter_planner *)p); }
int shim_engage(void *p, double t, double error, double velocity, double std, double r) {
    return drifter_planner_engage((drifter_planner *)p, (drifter_real)t, (drifter_real)error,
                                  (drifter_real)velocity, (drifter_real)std, (drifter_real)r);
}
int shim_step(void *p, double t, double r, const double *x, double command, double *target) {
    drifter_forecast f;
    drifter_real out = (drifter_real)0;
    int moved;
""" + _fill(0) + r"""    moved = drifter_planner_step((drifter_planner *)p, (drifter_real)t, (drifter_real)r,
                                 &f, (drifter_real)command, &out);
    *target = (double)out;
    return moved;
}
double shim_band(const void *p) { return (double)((const drifter_planner *)p)->band; }
int shim_engaged(const void *p) { return ((const drifter_planner *)p)->engaged; }
"""


class CPlanner:
    """The C planner of ``planner``'s configuration, built in ``directory``, behind ctypes."""

    def __init__(self, planner: HoldPlanner, directory, precision: str = "double") -> None:
        build.copy_sources(("drifter_common.h", *_planner.SOURCES), directory)
        build.write_config(directory / "drifter_config.h", _planner.constants(planner), precision)
        (directory / "shim.c").write_text(SHIM)
        lib = ctypes.CDLL(str(build.build_shared(directory)))
        lib.shim_size.restype = ctypes.c_ulong
        lib.shim_init.argtypes = [ctypes.c_void_p]
        lib.shim_engage.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 5
        lib.shim_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                  ctypes.POINTER(ctypes.c_double), ctypes.c_double,
                                  ctypes.POINTER(ctypes.c_double)]
        lib.shim_band.restype = ctypes.c_double
        lib.shim_band.argtypes = lib.shim_engaged.argtypes = [ctypes.c_void_p]
        self.lib = lib
        self.memory = ctypes.create_string_buffer(lib.shim_size())
        lib.shim_init(self.memory)

    @property
    def band(self) -> float:
        return self.lib.shim_band(self.memory)

    @property
    def engaged(self) -> bool:
        return bool(self.lib.shim_engaged(self.memory))

    def engage(self, t, error, velocity, neutral_std, r) -> bool:
        return bool(self.lib.shim_engage(self.memory, t, error, velocity, neutral_std, r))

    def step(self, t, r, state, command) -> float | None:
        out = ctypes.c_double()
        x = (ctypes.c_double * len(FIELDS))(*state)
        moved = self.lib.shim_step(self.memory, t, r, x, command, ctypes.byref(out))
        return out.value if moved else None


def _fields(state: Forecast) -> tuple[float, ...]:
    return tuple(getattr(state, name) for name in FIELDS)


def _recorded(pilot) -> list[tuple]:
    """Wrap ``pilot.planner`` to record its calls: (kind, arguments, result, band, engaged, pending)."""
    planner = pilot.planner
    calls: list[tuple] = []
    engage, step = planner.engage, planner.step

    def recording_engage(t, error, velocity, neutral_std, r):
        held = engage(t, error, velocity, neutral_std, r)
        calls.append(("engage", (t, error, velocity, neutral_std, r), held, planner.band, planner.engaged,
                      0.0))
        return held

    def recording_step(t, r, state, command):
        target = step(t, r, state, command)
        calls.append(("step", (t, r, _fields(state), command), target, planner.band, planner.engaged,
                      planner._pending))
        return target

    planner.engage, planner.step = recording_engage, recording_step
    return calls


def _grid_steps(a: float, b: float, state: tuple[float, ...]) -> float:
    """How many of the planner's settings (from the neutral point) apart targets ``a`` and
    ``b`` [unit] are (inf: one of them is not a setting)."""
    grid = dict(zip(FIELDS, state, strict=True))["neutral"] + hold._NET
    i, j = (int(np.argmin(np.abs(grid - x))) for x in (a, b))
    on_grid = abs(grid[i] - a) <= 1e-4 and abs(grid[j] - b) <= 1e-4
    return abs(i - j) if on_grid else math.inf


def _replay(c: CPlanner, calls: list[tuple]) -> dict[str, Any]:
    """Replay ``calls`` into ``c`` in order: the decisions that differ, the largest differences,
    and the grid steps between the targets that differ by more than 2e-5 unit."""
    out: dict[str, Any] = {"decisions": 0, "target": 0.0, "band": 0.0, "moves": 0, "apart": []}
    for kind, args, result, band, engaged, _ in calls:
        got = c.engage(*args) if kind == "engage" else c.step(*args)
        if kind == "step" and got is not None and result is not None:
            out["target"] = max(out["target"], abs(got - result))
            out["moves"] += 1
            if abs(got - result) > 2e-5:
                out["apart"].append(_grid_steps(got, result, args[2]))
        elif (got is None) != (result is None) or (kind == "engage" and got != result):
            out["decisions"] += 1
        out["decisions"] += c.engaged != engaged
        out["band"] = max(out["band"], abs(c.band - band))
    return out


def _dive(known: DrifterParams, truth: dict[str, float], duration: float = 1500.0, **pilot_options):
    """Record the planner's calls over a noisy dive to 10 m and hold (1,500 s by default)."""
    pilot = make_pilot("rate-mpc", known, **pilot_options)
    calls = _recorded(pilot)
    plant = DrifterParams(neutral_offset=30.0, **truth)
    simulate(pilot, 10.0, duration, params=plant, x0=[0.0, 0.0, 30.0], sensors=Sensors.default(0))
    pilot.planner.reset()
    return pilot.planner, calls


def _moves(calls: list[tuple]) -> int:
    return sum(kind == "step" and target is not None for kind, _, target, *_ in calls)


@pytest.fixture(scope="module")
def budget_dive():
    # A budget of 60 starts an hour: the band adapts (up to band_max) from the starts of the hold.
    return _dive(DrifterParams(**DOCUMENTED), LONGER, 2400.0, starts_per_hour=60.0)


def test_a_budget_hold_replays_with_the_same_decisions_and_targets(budget_dive, tmp_path):
    planner, calls = budget_dive
    pulses = sum(kind == "step" and pending != 0.0 for kind, *_, pending in calls)
    assert _moves(calls) >= 40 and pulses >= 3  # it planned, moved and pulsed often
    assert len({band for *_, band, _, _ in calls}) > 10  # and the band adapted
    diff = _replay(CPlanner(planner, tmp_path), calls)
    assert diff["decisions"] == 0
    assert diff["target"] <= 1e-9
    assert diff["band"] <= 1e-12


def test_single_precision_makes_the_same_decisions_to_float_rounding(budget_dive, tmp_path):
    planner, calls = budget_dive
    diff = _replay(CPlanner(planner, tmp_path, "single"), calls)
    # Measured: no decision differs, the band within 3e-8, the targets (tens of units) within
    # 3e-6 but one of 68 (see _same_to_float_rounding).
    _same_to_float_rounding(diff)
    assert diff["band"] <= 1e-6


def _same_to_float_rounding(diff: dict[str, Any]) -> None:
    """Single precision: the same decisions, and the same targets to float rounding but for a
    near tie between neighbouring settings that float's forecasts break the other way (one
    step of the grid apart), in at most one move in thirty."""
    assert diff["decisions"] == 0
    assert len(diff["apart"]) <= diff["moves"] / 30
    assert all(steps == 1 for steps in diff["apart"])


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "single"])
def test_the_default_pilot_replays_with_the_same_decisions(precision, tmp_path):
    # make_pilot("rate-mpc") as it is (an ideal device as the pilot knows it: up to ~1,000 plans
    # a sample), on a plant whose devices run at least 0.25 s / 0.0625 s: over 300 plans, 100 moves.
    planner, calls = _dive(DrifterParams(), {"pump_min_on": 0.25, "valve_min_on": 0.0625})
    assert _moves(calls) >= 100
    diff = _replay(CPlanner(planner, tmp_path, precision), calls)
    if precision == "double":
        assert diff["decisions"] == 0
        assert diff["target"] <= 1e-9
    else:  # measured: one target of 155 one setting away, the others within 2e-5
        _same_to_float_rounding(diff)
    assert diff["band"] <= (1e-12 if precision == "double" else 1e-6)


def _still(taus):
    return np.zeros(len(taus)), np.zeros(len(taus))


def _none(taus):
    return np.zeros(len(taus))


def _random_holds(params: DrifterParams, tmp_path, n: int, seed: int, r: float, dt: float = 1.0,
                  **options) -> int:
    """Drive a Python and a C planner with the same random states near ``r``: the decisions that differ."""
    rng = np.random.default_rng(seed)
    python = HoldPlanner(params, dt, **options)
    c = CPlanner(python, tmp_path)
    neutral, differ = rng.normal(0.0, 20.0), 0
    for i in range(n):
        t = float(i)
        error, velocity, std = rng.normal(0.0, 0.01), rng.normal(0.0, 0.005), abs(rng.normal(0.0, 0.5))
        engaged = python.engage(t, error, velocity, std, r)
        differ += engaged != c.engage(t, error, velocity, std, r)
        if not engaged:
            continue
        actuator = neutral + rng.normal(0.0, 1.0) * rng.choice([0.01, 0.3, 3.0])
        command = actuator + rng.choice([0.0, 0.0, rng.normal(0.0, 1.0)])
        state = (max(r + error, 0.0), velocity, actuator, neutral, rng.choice([0.0, -0.5, 0.3]), std,
                 std * rng.uniform(0.0, 1.0))
        with np.errstate(all="ignore"):  # a valve that passes no oil forecasts 0/0
            expected = python.step(t, r, Forecast(*state[:6], _still, _none, state[6]), command)
        got = c.step(t, r, state, command)
        differ += (got is None) != (expected is None) or (got is not None and abs(got - expected) > 1e-9)
        differ += c.engaged != python.engaged or abs(c.band - python.band) > 1e-12
    return differ


@pytest.mark.parametrize(("params", "r", "options"), [
    (DrifterParams(), 10.0, {"smallest_move": 0.0}),  # an ideal device: kicks of 0, zero moves safe
    (DrifterParams(dp0=-0.05, **DOCUMENTED), 2.0, {}),  # a valve that passes no oil above 5 m
    (DrifterParams(**DOCUMENTED), 5.0, {"starts_per_hour": 30.0, "settle": 0.0}),  # a budget from the start
    # a slow pump (1 s on at least): kicks of 5 mm/s, the capture and release speeds scaled up
    (DrifterParams(pump_min_on=1.0, valve_min_on=0.25), 10.0, {}),
    pytest.param(DrifterParams(**DOCUMENTED), 0.0, {}, marks=pytest.mark.slow),  # at the surface
    # the band reaches the surface: errors told from |d - r|
    pytest.param(DrifterParams(**DOCUMENTED), 0.02, {}, marks=pytest.mark.slow),
    # Other sample times: no whole-sample shortcut of the devices; at 0.1 s the holds' sums of
    # the sample time are not its multiples.
    (DrifterParams(**DOCUMENTED), 5.0, {"dt": 0.5, "horizon": 300.0}),
    pytest.param(DrifterParams(**DOCUMENTED), 5.0, {"dt": 0.1, "horizon": 30.0}, marks=pytest.mark.slow),
])
def test_random_states_give_the_same_decisions(params, r, options, tmp_path):
    assert _random_holds(params, tmp_path, 50, 3, r, **options) == 0


def test_equal_keys_keep_the_plans_order_as_a_stable_sort(monkeypatch, tmp_path):
    # The C keeps the best plans in the order of a stable sort of their keys. NumPy's default
    # argsort is not stable and its order of equal keys depends on the CPU (AVX-512 or not);
    # where ties decide the plan (at the surface with a valve that passes no oil, every
    # upward plan forecast alike) the C is the Python with a stable sort.
    def stable(a, *args, **kwargs):
        kwargs.setdefault("kind", "stable")
        return np.argsort(a, *args, **kwargs)

    monkeypatch.setattr(hold, "np", SimpleNamespace(**{**vars(np), "argsort": stable}))
    # Measured: 4 differences over these 15 samples with NumPy's default sort on an AVX-512 CPU.
    assert _random_holds(DrifterParams(dp0=-0.05, **DOCUMENTED), tmp_path, 15, 5, 0.0) == 0


def test_a_nan_in_the_forecast_moves_nothing_as_in_python(tmp_path):
    params = DrifterParams(**DOCUMENTED)
    c = CPlanner(HoldPlanner(params, 1.0), tmp_path)
    for field in range(7):
        python = HoldPlanner(params, 1.0)
        c.lib.shim_init(c.memory)
        state = [10.01, 0.001, 3.0, 2.0, 0.0, 0.3, 0.2]
        state[field] = math.nan
        assert python.engage(1.0, 0.0, 0.0, 0.1, 10.0) and c.engage(1.0, 0.0, 0.0, 0.1, 10.0)
        with np.errstate(all="ignore"):
            assert python.step(2.0, 10.0, Forecast(*state[:6], _still, _none, state[6]), 3.0) is None
        assert c.step(2.0, 10.0, state, 3.0) is None
        assert c.engaged == python.engaged


def test_the_initial_band_is_the_pythons(tmp_path):
    for index, options in enumerate(({}, {"band": 0.03}, {"pulse_factor": 3.0, "smallest_move": 0.5})):
        for params in (DrifterParams(), DrifterParams(**DOCUMENTED)):
            python = HoldPlanner(params, 1.0, **options)
            directory = tmp_path / f"{index}-{params.pump_min_on}"
            assert CPlanner(python, directory).band == python.band


def test_the_planners_memory_is_under_25_kb(tmp_path):
    # The default pilot's planner (an ideal device: 1,029 plans): measured 12,016 B in double
    # precision (the holds of 601 samples, a byte each for a plan's target and kick).
    c = CPlanner(make_pilot("rate-mpc").planner, tmp_path)
    assert c.lib.shim_size() <= 25_000


def test_constants_size_the_plans_and_refuse_another_planner():
    pilot = make_pilot("rate-mpc")
    values = _planner.constants(pilot.planner)
    assert all(name.startswith("DRIFTER_PLANNER_") for name in values)
    assert values["DRIFTER_PLANNER_STEPS"] == 600 and values["DRIFTER_PLANNER_RING"] == 1
    assert values["DRIFTER_PLANNER_UNIT_DT"]
    assert values["DRIFTER_PLANNER_PLANS"] == 49 * 33  # an ideal device: 15 kicks a side to 20 units, +1
    budget_pilot = make_pilot("rate-mpc", DrifterParams(**DOCUMENTED), starts_per_hour=20.0)
    budget = _planner.constants(budget_pilot.planner)
    # The ring keeps the last `count` starts, and one more while a new one is counted.
    assert budget["DRIFTER_PLANNER_BUDGET"]
    assert budget["DRIFTER_PLANNER_RING"] == budget["DRIFTER_PLANNER_COUNT"] + 1 == 11
    assert budget["DRIFTER_PLANNER_PLANS"] == 49 * 15  # 6 kicks a side (and one for rounding)
    with pytest.raises(ValueError, match="HoldPlanner"):
        _planner.constants(object())


# The planner alone on the emulated STM32F405: a pilot that replays recorded planner calls, one
# a step (engage: {0, t, error, velocity, neutral_std, r}; step: {1, t, r, the forecast's seven
# fields, command}), its output the target (NaN: none) or whether it holds.
REPLAY_HEADER = """#ifndef DRIFTER_PILOT_H
#define DRIFTER_PILOT_H
#include "drifter_planner.h"
typedef struct { drifter_planner planner; long call; } drifter_pilot;
void drifter_pilot_init(drifter_pilot *p);
drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                drifter_real actuator_unit, drifter_real setpoint_m);
#endif
"""

REPLAY_SOURCE = r"""#include "drifter_pilot.h"
#include "replay_calls.h"
void drifter_pilot_init(drifter_pilot *p) { drifter_planner_init(&p->planner); p->call = 0; }
drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                drifter_real actuator_unit, drifter_real setpoint_m) {
    const double *x = replay_calls[p->call++];
    drifter_forecast f;
    drifter_real target = (drifter_real)0;
    (void)t; (void)depth_m; (void)actuator_unit; (void)setpoint_m;
    if (x[0] == 0.0) {
        return (drifter_real)drifter_planner_engage(&p->planner, (drifter_real)x[1],
                                                    (drifter_real)x[2], (drifter_real)x[3],
                                                    (drifter_real)x[4], (drifter_real)x[5]);
    }
""" + _fill(3) + r"""    if (drifter_planner_step(&p->planner, (drifter_real)x[1], (drifter_real)x[2], &f,
                             (drifter_real)x[""" + str(3 + len(FIELDS)) + r"""], &target)) {
        return target;
    }
    return DR_NAN;
}
"""


@pytest.mark.slow
def test_the_default_pilots_plans_cost_under_20_million_instructions_on_the_target(tmp_path):
    # The planner's calls in the run drifter export-c --check-target measures (make_pilot("rate-mpc"),
    # readings.record's 1,500 s dive to 10 m and hold), replayed on the STM32F405 in double
    # precision. Measured: at most 18.0 M instructions a call (106 M before the cuts of the
    # forecasts), the median 8.8 k; the outputs are the Python's.
    from drifter.embedded import readings, target

    missing = target.missing_tools_message()
    if missing:
        pytest.skip(missing)
    pilot = make_pilot("rate-mpc")
    calls = _recorded(pilot)
    readings.record(pilot, duration=1500.0, seed=0)
    pilot.planner.reset()
    rows = [[0.0, *args, *[0.0] * (len(FIELDS) - 2)] if kind == "engage"
            else [1.0, args[0], args[1], *args[2], args[3]] for kind, args, *_ in calls]
    build.copy_sources(("drifter_common.h", *_planner.SOURCES), tmp_path)
    build.write_config(tmp_path / "drifter_config.h", _planner.constants(pilot.planner))
    (tmp_path / "drifter_pilot.h").write_text(REPLAY_HEADER)
    (tmp_path / "drifter_pilot.c").write_text(REPLAY_SOURCE)
    table = [f"static const double replay_calls[{len(rows)}][{4 + len(FIELDS)}] = {{"]
    table += ["    {" + ", ".join(target._literal(float(x)) for x in row) + "}," for row in rows]
    (tmp_path / "replay_calls.h").write_text("\n".join([*table, "};", ""]))
    report = target.check_target(tmp_path, np.column_stack([np.arange(len(rows)), np.zeros((len(rows), 3))]))
    for (kind, _, result, *_), got in zip(calls, report.target, strict=True):
        if kind == "engage":
            assert bool(got) == result
        else:
            assert (result is None and math.isnan(got)) or abs(got - result) <= 1e-9
    steps = np.array([kind == "step" for kind, *_ in calls])
    assert _moves(calls) >= 10 and report.instructions[steps].max() <= 20e6
