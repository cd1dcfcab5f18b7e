"""The closed loop's bookkeeping, on a hand-checkable toy plant and on the real one."""

from dataclasses import dataclass

import numpy as np
import pytest

from drifter.controllers import make_controller
from drifter.controllers.base import Controller
from drifter.params import DrifterParams
from drifter.pilot import StopRun, make_pilot
from drifter.plant import Plant
from drifter.sensors import Sensors
from drifter.simulate import Result, as_setpoint, simulate


@dataclass
class _Report:
    x: np.ndarray
    pump_time: float
    valve_time: float
    travel: float
    switches: int
    first_mode: int
    last_mode: int
    starts: int
    actuator: object


class _ToyPlant:
    """Actuator jumps to u_c; depth integrates u. Enough to check the loop's arithmetic."""

    name = "toy"
    params = DrifterParams()

    def advance(self, x, u_c, dt, actuator=None, t=0.0):
        mode = int(np.sign(u_c - x[2]))
        moved = abs(u_c - x[2])
        x = np.array([x[0] + u_c * dt, 0.0, u_c])
        return _Report(x, dt * (mode < 0), dt * (mode > 0), moved, 0, mode, mode, int(mode != 0), None)


class _Sequence(Controller):
    """Plays back a fixed list of u_c and records what it was shown."""

    name = "sequence"

    def __init__(self, params, values, dt=1.0):
        self.values = list(values)
        self.seen = []
        super().__init__(params, dt)

    def reset(self):
        self.k = 0
        self.seen = []

    def _step(self, t, x, r):
        self.seen.append((t, x.copy(), r))
        self.k += 1
        return self.values[self.k - 1]


def test_zero_order_hold_and_bookkeeping():
    ctrl = _Sequence(DrifterParams(), [1.0, 2.0, -1.0, -1.0, 3.0])
    res = simulate(ctrl, [(0.0, 1.0), (2.0, 4.0)], 5.0, plant=_ToyPlant())
    assert np.array_equal(res.t, [0, 1, 2, 3, 4, 5])
    assert np.array_equal(res.setpoint, [1, 1, 4, 4, 4, 4])
    assert np.array_equal(res.depth, [0, 1, 3, 2, 1, 4])
    assert np.array_equal(res.u_c[:-1], [1, 2, -1, -1, 3]) and np.isnan(res.u_c[-1])
    # valve, valve, pump (reversal), idle, valve (reversal after the idle sample)
    assert np.array_equal(res.switches[:-1], [0, 0, 1, 0, 1])
    assert res.travel[:-1].sum() == pytest.approx(1 + 1 + 3 + 0 + 4)
    # the controller saw the state at each sample time and the setpoint then
    assert [s[0] for s in ctrl.seen] == [0, 1, 2, 3, 4]
    assert [s[2] for s in ctrl.seen] == [1, 1, 4, 4, 4]


def test_save_load_roundtrip(tmp_path):
    ctrl = _Sequence(DrifterParams(), [1.0, 2.0, 3.0])
    res = simulate(ctrl, 2.0, 3.0, plant=_ToyPlant())
    res.save(tmp_path / "run")
    back = Result.load(tmp_path / "run.csv")
    for name in res.series:
        np.testing.assert_array_equal(back.series[name], res.series[name])
    assert back.meta["controller"]["name"] == "sequence"
    assert back.meta["plant"]["params"]["k_p"] == DrifterParams().k_p
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"duration": 0.5}, "duration"),
        ({"x0": [-1.0, 0.0, 0.0]}, "x0"),
        ({"x0": [0.0, float("nan"), 0.0]}, "x0"),
        ({"setpoint": -2.0}, "setpoint"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = {"setpoint": 1.0, "duration": 3.0, "plant": _ToyPlant(), **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate(_Sequence(DrifterParams(), [0.0] * 5), **args)


def test_profile_validation():
    with pytest.raises(ValueError, match="t=0"):
        as_setpoint([(5.0, 1.0)])
    with pytest.raises(ValueError, match="increasing"):
        as_setpoint([(0.0, 1.0), (0.0, 2.0)])
    with pytest.raises(ValueError, match="max_depth"):
        as_setpoint([(0.0, 1.0), (3.0, -2.0)])
    with pytest.raises(ValueError, match="max_depth = 100"):
        as_setpoint([(0.0, 1.0), (3.0, 120.0)])
    profile = as_setpoint([(0.0, 1.0), (10.0, 5.0)])
    assert profile(9.99) == 1.0 and profile(10.0) == 5.0


def test_bad_setpoint_from_callable_mid_run():
    with pytest.raises(ValueError, match="setpoint"):
        simulate(_Sequence(DrifterParams(), [0.0] * 5), lambda t: 3.0 if t < 2 else float("nan"),
                 4.0, plant=_ToyPlant())


def test_a_run_too_long_for_memory_is_refused_before_it_starts():
    from drifter.controllers import make_controller

    with pytest.raises(ValueError, match=r"GiB .*MAX_SERIES_BYTES"):
        simulate(make_controller("pid"), 3.0, duration=1e9)


@pytest.mark.parametrize(("x0", "match"), [
    ([0.0, 1e6, 0.0], "terminal speed"),
    ([-1.0, 0.0, 0.0], "max_depth"),
    ([150.0, 0.0, 0.0], "max_depth = 100"),
    ([1.0, 0.0, 500.0], "end stops"),
    ([1.0, 0.0], "3 finite numbers"),
    ([1.0, np.nan, 0.0], "3 finite numbers"),
])
def test_an_unphysical_start_is_refused(x0, match):
    from drifter.controllers import make_controller

    with pytest.raises(ValueError, match=match):
        simulate(make_controller("pid"), 3.0, 10.0, x0=x0)


def test_a_setpoint_beyond_the_rated_depth_is_refused_by_loop_and_controller():
    from drifter.controllers import make_controller

    deep = DrifterParams(max_depth=20.0)
    with pytest.raises(ValueError, match="max_depth = 20"):
        simulate(make_controller("pid", deep), 25.0, 10.0, params=deep)
    with pytest.raises(ValueError, match="max_depth = 20"):
        make_controller("mccmpc", deep).step(0.0, [1.0, 0.0, 0.0], 25.0)
    res = simulate(make_controller("pid", deep), 20.0, 5.0, params=deep)
    assert res.setpoint[0] == 20.0


def test_save_keeps_every_dot_of_the_name(tmp_path):
    from drifter.controllers import make_controller

    a = simulate(make_controller("pid"), 3.5, 5.0)
    b = simulate(make_controller("pid"), 3.7, 5.0)
    paths = a.save(tmp_path / "r3.5m") + b.save(tmp_path / "r3.7m")
    assert [p.name for p in paths] == ["r3.5m.csv", "r3.5m.toml", "r3.7m.csv", "r3.7m.toml"]
    assert Result.load(tmp_path / "r3.5m").setpoint[0] == 3.5
    assert Result.load(tmp_path / "r3.7m.csv").setpoint[0] == 3.7
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)


class _Stopping:
    """The pid pilot, until it ends its run at ``t_stop``."""

    def __init__(self, t_stop):
        self.pilot, self.t_stop = make_pilot("pid"), t_stop
        self.name, self.dt, self.params = "stopping", 1.0, DrifterParams()
        self.estimator = self.pilot.estimator

    def reset(self):
        self.pilot.reset()

    def step(self, t, depth, actuator, r):
        if t >= self.t_stop:
            raise StopRun("told to stop")
        return self.pilot.step(t, depth, actuator, r)

    def settings(self):
        return self.pilot.settings()


def test_a_pilot_that_stops_its_run_leaves_with_the_run_until_then():
    full = simulate(make_pilot("pid"), 5.0, 30.0, sensors=Sensors.default(2))
    with pytest.raises(StopRun, match="told to stop") as stop:
        simulate(_Stopping(12.0), 5.0, 30.0, sensors=Sensors.default(2))
    part = stop.value.result
    assert len(part.t) == 13 and part.meta["duration"] == 12.0 and np.isnan(part.u_c[12])
    for column in ("depth", "velocity", "actuator", "depth_reading", "u_c"):
        np.testing.assert_array_equal(part.series[column][:12], full.series[column][:12])
    assert part.depth[12] == full.depth[12]  # the state it stopped in


def test_map_groups_gives_each_group_its_results_in_order():
    from drifter.parallel import map_groups

    out = map_groups([(abs, [-3, 2, -1]), (str, [7]), (abs, [])], workers=2)
    assert out == [[3, 2, 1], ["7"], []]


_P = DrifterParams()


class _Recording(Plant):
    """The exact plant, recording the times the loop gives it."""

    def __init__(self, params=None):
        super().__init__(params)
        self.times = []

    def advance(self, x, u_c, dt, actuator=None, t=0.0):
        self.times.append(t)
        return super().advance(x, u_c, dt, actuator, t=t)


def test_every_plant_is_given_the_samples_start_time():
    plant = _Recording(_P)
    simulate(make_controller("pid", _P, dt=0.5), 3.0, 5.0, dt=0.5, plant=plant)
    assert plant.times == [k * 0.5 for k in range(10)]


def test_a_plant_whose_step_takes_no_time_is_refused_before_the_run():
    class Untimed:
        name, params = "untimed", _P

        def advance(self, x, u_c, dt, actuator=None):
            raise AssertionError("never called")

    with pytest.raises(TypeError, match=r"takes no t: a plant's step is advance\(x, u_c, dt, actuator=None"):
        simulate(make_controller("pid", _P), 3.0, 5.0, plant=Untimed())
