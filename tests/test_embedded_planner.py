"""The C hold planner (``csrc/drifter_planner.c``) equals :class:`drifter.planner.HoldPlanner`.

The planner's calls (engage and step, their arguments and results) are recorded inside a noisy
closed-loop run of the rate-mpc pilot whose plant's devices run longer than the pilot knows (so
the planner plans often), in still water and in internal waves (the bank pilot, whose leading
EKF forecasts the waves: its coefficients are drifter_forecast's), then replayed in order into
the C planner, whose state evolves from its own calls: its decisions must be the Python's, its
targets and band equal to 1e-9 in double precision; single precision is held to what was
measured.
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
from drifter.estimators.ekf import HEAVE, OMEGA, WQ, W
from drifter.pilot import PRESETS, make_pilot
from drifter.planner import Forecast, HoldPlanner
from drifter.sensors import Sensors

pytestmark = pytest.mark.skipif(build.compiler() is None,
                                reason="no C compiler found (set $CC, or install one: apt-get install gcc)")

# The pilot's documented minimum on-times [s], and the plant's: its devices overshoot small moves.
DOCUMENTED = {"pump_min_on": 0.2, "valve_min_on": 0.05}
LONGER = {"pump_min_on": 0.4, "valve_min_on": 0.1}

# The fields of drifter_forecast: Forecast's, then its water and push as the waves EKF's
# coefficients (its full state's W, WQ, OMEGA and HEAVE: drifter_planner.h), the decay time of
# the "ou" water's velocity (infinite: none) and the random water's std.
FIELDS = ("depth", "velocity", "actuator", "neutral", "slope", "neutral_std", "return_std",
          "water_w", "water_q", "omega", "heave", "correlation", "random_std")
# Still water's coefficients: no velocity, quadrature or heave, at any frequency, nothing random.
STILL = (0.0, 0.0, 1.0, 0.0, math.inf, 0.0)


def _fill(first: int) -> str:
    """C lines setting drifter_forecast f from the doubles x[first], x[first + 1], ..."""
    return "".join(f"    f.{name} = (drifter_real)x[{first + i}];\n" for i, name in enumerate(FIELDS))


SHIM = r"""
#include "drifter_planner.h"
unsigned long shim_size(void) { return (unsigned long)sizeof(drifter_planner); }
void shim_init(void *p) { drifter_planner_init((drifter_planner *)p); }
int shim_engage(void *p, double t, double error, double velocity, double std, double r,
                double random_std) {
    return drifter_planner_engage((drifter_planner *)p, (drifter_real)t, (drifter_real)error,
                                  (drifter_real)velocity, (drifter_real)std, (drifter_real)r,
                                  (drifter_real)random_std);
}
int shim_step(void *p, double t, double r, const double *x, double command, double *target) {
    drifter_forecast f;
    drifter_real out = (drifter_real)0;
    int moved;
""" + _fill(0) + r"""    moved = drifter_planner_step((drifter_planner *)p, (drifter_real)t,
                                 (drifter_real)r, &f, (drifter_real)command, &out);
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
        lib.shim_engage.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 6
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

    def engage(self, t, error, velocity, neutral_std, r, random_std=0.0) -> bool:
        return bool(self.lib.shim_engage(self.memory, t, error, velocity, neutral_std, r, random_std))

    def step(self, t, r, state, command) -> float | None:
        assert len(state) == len(FIELDS)  # a missing omega would be 0
        out = ctypes.c_double()
        x = (ctypes.c_double * len(FIELDS))(*state)
        moved = self.lib.shim_step(self.memory, t, r, x, command, ctypes.byref(out))
        return out.value if moved else None


def _waves(w: float, q: float, omega: float, heave: float, correlation: float = math.inf,
           random_std: float = 0.0):
    """The waves EKF's forecast (``EKF._water``, ``EKF._push``) of these coefficients: Forecast's
    ``water`` and ``push``; with a finite ``correlation``, the "ou" EKF's (no push)."""
    if math.isfinite(correlation):
        def decaying(taus):
            decay = np.exp(-taus / correlation)
            return w * decay, -w * decay / correlation

        return decaying, lambda taus: np.zeros(len(taus))

    def water(taus):
        c, s = np.cos(omega * taus), np.sin(omega * taus)
        return w * c + q * s, omega * (q * c - w * s)

    def push(taus):
        c, s = np.cos(omega * taus), np.sin(omega * taus)
        return -heave * (q * c - w * s) / omega

    return water, push


def _coefficients(estimator) -> tuple[float, ...]:
    """The water's coefficients of drifter_forecast of ``estimator`` (an EKF or a bank of them,
    whose leader forecasts) as it is now: still water's for a filter of still water."""
    lead = getattr(estimator, "lead", estimator)
    if lead.options.water == "none":
        return STILL
    full = lead._full(lead.x)
    if lead.options.water == "ou":
        return full[W], 0.0, 1.0, 0.0, lead.options.water_correlation, lead.options.water_std
    assert lead.options.water == "waves"
    return full[W], full[WQ], full[OMEGA], full[HEAVE] if lead.options.heave else 0.0, math.inf, 0.0


def _fields(state: Forecast, water: tuple[float, ...] = STILL) -> tuple[float, ...]:
    """drifter_forecast's fields of ``state``, whose water's coefficients are ``water``; they
    must reproduce its forecasts."""
    taus = np.linspace(0.0, 900.0, 31)
    expected, push = _waves(*water)
    for got, want in zip((*state.water(taus), state.push(taus)), (*expected(taus), push(taus)), strict=True):
        assert np.max(np.abs(np.asarray(got) - want)) <= 1e-12
    assert (state.random_correlation, state.random_std) == water[4:] or state.random_std == water[5] == 0.0
    return (*(getattr(state, name) for name in FIELDS[:7]), *water)


def _recorded(pilot) -> list[tuple]:
    """Wrap ``pilot.planner`` to record its calls: (kind, arguments, result, band, engaged, pending)."""
    planner = pilot.planner
    calls: list[tuple] = []
    engage, step = planner.engage, planner.step

    def recording_engage(t, error, velocity, neutral_std, r, random_std=0.0):
        held = engage(t, error, velocity, neutral_std, r, random_std)
        calls.append(("engage", (t, error, velocity, neutral_std, r, random_std), held, planner.band,
                      planner.engaged, 0.0))
        return held

    def recording_step(t, r, state, command):
        water = _coefficients(pilot.estimator)  # the water now, which state's forecasts read
        target = step(t, r, state, command)
        calls.append(("step", (t, r, _fields(state, water), command), target, planner.band, planner.engaged,
                      planner._pending))
        return target

    planner.engage, planner.step = recording_engage, recording_step
    return calls


def _forecast(state: tuple[float, ...]) -> Forecast:
    """The Forecast of drifter_forecast's fields ``state``."""
    return Forecast(*state[:6], *_waves(*state[7:]), state[6], random_std=state[12],
                    random_correlation=state[11])


def _replay(c: CPlanner, calls: list[tuple]) -> dict[str, Any]:
    """Replay ``calls`` into ``c`` in order: the decisions that differ, the largest differences,
    and the targets that differ by more than 2e-5 unit (by how much)."""
    out: dict[str, Any] = {"decisions": 0, "target": 0.0, "band": 0.0, "moves": 0, "apart": []}
    for kind, args, result, band, engaged, _ in calls:
        got = c.engage(*args) if kind == "engage" else c.step(*args)
        if kind == "step" and got is not None and result is not None:
            out["target"] = max(out["target"], abs(got - result))
            out["moves"] += 1
            if abs(got - result) > 2e-5:
                out["apart"].append(abs(got - result))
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


@pytest.mark.parametrize("dive", ["budget_dive", "waves_dive"])
def test_single_precision_makes_the_same_decisions_to_float_rounding(dive, request, tmp_path):
    # Measured: no decision differs, the band within 3e-7 (budget) and 1.1e-9 (waves), the
    # targets (tens of units) within 2e-5 but 1 of 67 and 10 of 81 (_same_to_float_rounding).
    planner, calls = request.getfixturevalue(dive)
    diff = _replay(CPlanner(planner, tmp_path, "single"), calls)
    _same_to_float_rounding(diff)
    assert diff["band"] <= 1e-6


def _same_to_float_rounding(diff: dict[str, Any]) -> None:
    """Single precision: the same decisions, and the same targets to float rounding but for
    near ties that float's forecasts break the other way: between neighbouring settings, or,
    once the bank's waves lead, on the finer grid around the water's push (its settings then
    from a push of float's rounding), in at most one move in six, by under 0.5 unit (measured
    on the replays here: 1 of 67, 10 of 81 and 17 of 134 moves, by up to 0.16 unit in still water
    and waves, and 0.45 unit where the random water's filter led a while)."""
    assert diff["decisions"] == 0
    assert len(diff["apart"]) <= diff["moves"] / 6
    assert diff["target"] <= 0.5


def _moving(state: tuple[float, ...]) -> bool:
    """Whether drifter_forecast's fields ``state`` carry moving water (HoldPlanner's _moving)."""
    return hold._moving(_forecast(state))


def _waves_dive(known: DrifterParams, truth: dict[str, float], duration: float):
    """Record the bank pilot's planner calls in the internal-waves scenario (waves of 3 m and
    10 min at the 10 m it dives to and holds, its EKFs' leader one of waves) over ``duration`` s."""
    from drifter.missions.scenario import load_scenario

    scenario = load_scenario("internal-waves")
    pilot = make_pilot("rate-mpc", known, **PRESETS["bank"])
    calls = _recorded(pilot)
    plant = scenario.truth(known.replace(**truth))
    simulate(pilot, 10.0, duration, params=plant, x0=[0.0, 0.0, plant.neutral_point(0.0)],
             sensors=scenario.sensors, sea=scenario.sea)
    pilot.planner.reset()
    return pilot.planner, calls


@pytest.fixture(scope="module")
def waves_dive():
    # The pilot knows the documented on-times, the plant's devices run longer.
    return _waves_dive(DrifterParams(**DOCUMENTED), LONGER, 1800.0)


def test_a_hold_in_internal_waves_replays_with_the_same_decisions_and_targets(waves_dive, tmp_path):
    planner, calls = waves_dive
    moving = [(target, band, pending) for kind, args, target, band, _, pending in calls
              if kind == "step" and _moving(args[2])]
    # Measured: 81 moves over the hold, each in moving water.
    assert sum(target is not None for target, _, _ in moving) >= 40
    assert sum(pending != 0.0 for *_, pending in moving) >= 5
    assert {band for _, band, _ in moving} == {planner.moving_band} != {planner._still_band}
    diff = _replay(CPlanner(planner, tmp_path), calls)
    assert diff["decisions"] == 0
    assert diff["target"] <= 1e-9  # measured: 0 (the recurrence's cosines have not decided a hold)
    assert diff["band"] <= 1e-12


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
    else:  # measured: 17 targets of 134 apart, by up to 0.16 unit
        _same_to_float_rounding(diff)
    assert diff["band"] <= (1e-12 if precision == "double" else 1e-6)


def _still(taus):
    return np.zeros(len(taus)), np.zeros(len(taus))


def _none(taus):
    return np.zeros(len(taus))


def _random_water(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Random waves' coefficients (drifter_forecast's): a velocity of up to 4 cm/s at a random
    phase, a period of 300-1200 s, a heave's push of 0 to -2 unit/m; still water one time in four."""
    if rng.uniform() < 0.25:
        return STILL
    amplitude, phase = rng.uniform(0.0, 0.04), rng.uniform(0.0, 2.0 * math.pi)
    omega = 2.0 * math.pi / rng.uniform(300.0, 1200.0)
    heave = rng.uniform(-2.0, 0.0)
    return amplitude * math.cos(phase), amplitude * math.sin(phase), omega, heave, math.inf, 0.0


def _random_holds(params: DrifterParams, tmp_path, n: int, seed: int, r: float, dt: float = 1.0,
                  waves: bool = False, **options) -> int:
    """Drive a Python and a C planner with the same random states near ``r``: the decisions that
    differ. ``waves``: in random waves (:func:`_random_water`; the other states drawn as in still
    water)."""
    rng, water_rng = np.random.default_rng(seed), np.random.default_rng([seed, 1])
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
        water = _random_water(water_rng) if waves else STILL
        forecasts = _waves(*water) if waves else (_still, _none)
        with np.errstate(all="ignore"):  # a valve that passes no oil forecasts 0/0
            expected = python.step(t, r, Forecast(*state[:6], *forecasts, state[6]), command)
        got = c.step(t, r, (*state, *water), command)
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
@pytest.mark.parametrize("waves", [False, True], ids=["still", "waves"])
def test_random_states_give_the_same_decisions(params, r, options, waves, tmp_path):
    assert _random_holds(params, tmp_path, 50, 3, r, waves=waves, **options) == 0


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
        assert c.step(2.0, 10.0, (*state, *STILL), 3.0) is None
        assert c.engaged == python.engaged


def test_a_nan_in_a_forecast_of_waves_decides_as_in_python(tmp_path):
    # In waves a plan moves the actuator from this state. A NaN in the water's coefficients is
    # moving water (bool(nan) is true: the moving band) whose forecasts are NaN, as the others'.
    params = DrifterParams(**DOCUMENTED)
    c = CPlanner(HoldPlanner(params, 1.0), tmp_path)
    decisions = []
    for field in [None, *range(len(FIELDS))]:
        python = HoldPlanner(params, 1.0)
        c.lib.shim_init(c.memory)
        state = [10.01, 0.001, 3.0, 2.0, 0.0, 0.3, 0.2, 0.01, 0.005, 2.0 * math.pi / 600.0, -1.0,
                 math.inf, 0.0]
        if field is not None:
            state[field] = math.nan
        assert python.engage(1.0, 0.0, 0.0, 0.1, 10.0) and c.engage(1.0, 0.0, 0.0, 0.1, 10.0)
        with np.errstate(all="ignore"):
            expected = python.step(2.0, 10.0, _forecast(state), 3.0)
        got = c.step(2.0, 10.0, state, 3.0)
        assert (got is None) == (expected is None)
        assert got is None or abs(got - expected) <= 1e-9
        assert c.engaged == python.engaged and c.band == python.band == python.moving_band
        decisions.append(expected is not None)
    # The state alone moves; a NaN return spread too (unused: no pulse is due), and a NaN decay time
    # or random std (no random water: NaN is not above 0, nor finite); any other NaN does not.
    assert decisions == [True] + [False] * 6 + [True] + [False] * 4 + [True, True]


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
# a step (engage: {0, t, error, velocity, neutral_std, r, random_std}; step: {1, t, r, the
# forecast's fields, command}), its output the target (NaN: none) or whether it holds.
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
                                                    (drifter_real)x[4], (drifter_real)x[5],
                                                    (drifter_real)x[6]);
    }
""" + _fill(3) + r"""    if (drifter_planner_step(&p->planner, (drifter_real)x[1],
                             (drifter_real)x[2], &f, (drifter_real)x[""" + str(3 + len(FIELDS)) + r"""],
                             &target)) {
        return target;
    }
    return DR_NAN;
}
"""


def _on_target(planner: HoldPlanner, calls: list[tuple], tmp_path) -> np.ndarray:
    """Replay ``calls`` into ``planner``'s C on the emulated STM32F405 in double precision: each
    step's instructions (its outputs must be the Python's)."""
    from drifter.embedded import target

    rows = [[0.0, *args, *[0.0] * (len(FIELDS) - 3)] if kind == "engage"
            else [1.0, args[0], args[1], *args[2], args[3]] for kind, args, *_ in calls]
    build.copy_sources(("drifter_common.h", *_planner.SOURCES), tmp_path)
    build.write_config(tmp_path / "drifter_config.h", _planner.constants(planner))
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
    return report.instructions[steps]


def _target_tools() -> None:
    from drifter.embedded import target

    missing = target.missing_tools_message()
    if missing:
        pytest.skip(missing)


@pytest.mark.slow
def test_the_default_pilots_plans_cost_under_20_million_instructions_on_the_target(tmp_path):
    # The planner's calls in the run drifter export-c --check-target measures (make_pilot("rate-mpc"),
    # readings.record's 1,500 s dive to 10 m and hold), replayed on the STM32F405 in double
    # precision. Measured: at most 18.0 M instructions a call (106 M before the cuts of the
    # forecasts), the median 8.8 k; the outputs are the Python's.
    from drifter.embedded import readings

    _target_tools()
    pilot = make_pilot("rate-mpc")
    calls = _recorded(pilot)
    readings.record(pilot, duration=1500.0, seed=0)
    pilot.planner.reset()
    instructions = _on_target(pilot.planner, calls, tmp_path)
    assert _moves(calls) >= 10 and instructions.max() <= 20e6


@pytest.mark.slow
def test_a_hold_in_internal_waves_plans_on_the_target_as_in_python(tmp_path):
    # The default drifter (an ideal device: up to ~1,000 plans a sample) under the bank pilot in
    # the internal-waves scenario, 1,500 s: every forecast of its 1,325 samples of hold carries
    # the waves, whose force changes at every sample (no constant force at rest). Measured: at
    # most 35.7 M instructions a call (7 calls over 20 M), the median 22 k (the still water's
    # 9.3 k and the waves' four trigonometric calls); the outputs are the Python's.
    _target_tools()
    planner, calls = _waves_dive(DrifterParams(), {}, 1500.0)
    moves = [args for kind, args, target, *_ in calls if kind == "step" and target is not None]
    assert sum(_moving(args[2]) for args in moves) >= 20
    instructions = _on_target(planner, calls, tmp_path)
    assert instructions.max() <= 40e6
