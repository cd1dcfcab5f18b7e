"""The physical limit: two independent solvers agree, the exact plant confirms the optimum."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drifter import limits
from drifter.limits import minimum_time, solve_direct, solve_shooting, valve_open_reach_time
from drifter.limits.shooting import simulate_arcs
from drifter.params import DrifterParams
from drifter.plant import Plant

P = DrifterParams()


@pytest.fixture()
def fresh_cache(tmp_path, monkeypatch):
    """A private, empty cache (file and memory) for tests that compute."""
    monkeypatch.setenv("DRIFTER_CACHE_DIR", str(tmp_path))
    limits._minimum_time_cached.cache_clear()
    yield tmp_path
    limits._minimum_time_cached.cache_clear()


def test_valve_open_reach_time_matches_exact_plant():
    # 87.7 s on the printed model; the exact plant, valve held open (target at the end
    # stop), must cross 10 m at the same time.
    t_ref = valve_open_reach_time(10.0, P)
    assert t_ref == pytest.approx(87.7, abs=0.05)
    plant, x, t, h = Plant(P), np.zeros(3), 0.0, 0.05
    while x[0] < 10.0:
        x_prev, x = x, plant.step(x, P.u_max, h)
        t += h
    t_cross = t - h + h * (10.0 - x_prev[0]) / (x[0] - x_prev[0])
    assert t_cross == pytest.approx(t_ref, abs=2e-3)


def test_rest_direct_and_shooting_agree_and_plant_confirms():
    direct = solve_direct(2.0, None, P)
    shoot = solve_shooting(2.0, None, P)  # default guess: independent of the direct solve
    assert direct["success"] and shoot["success"]
    assert abs(direct["T"] - shoot["T"]) < 0.1
    # Replay the bang-bang arcs on the exact plant (valve, pump, valve), each with its
    # end stop as target so the device runs the whole arc: the drifter ends at rest at r.
    plant, x = Plant(P), np.zeros(3)
    for i, tau in enumerate(shoot["arcs"]):
        x = plant.step(x, P.u_max if i % 2 == 0 else P.u_min, tau)
    assert x[0] == pytest.approx(2.0, abs=2e-3)
    assert abs(x[1]) < 1e-3 and abs(x[2]) < 1e-2


def test_band_limit_cross_check_and_ordering(fresh_cache):
    res = minimum_time(1.0, 0.05, P)
    assert res.agree and abs(res.T - res.T_direct) < 0.1
    rest = minimum_time(1.0, None, P)
    assert rest.agree
    # Entering a band is faster than resting at its centre, and no faster than the valve
    # wide open reaching the band's near edge (full valve maximises depth at every time).
    assert valve_open_reach_time(0.95, P) < res.T < rest.T
    # The direct solution respects the rate bounds (f grows with depth, so f at the
    # deepest point bounds every interval's mean) and stays in the band after entry.
    assert np.all(res.u_rate >= -P.k_p - 1e-6)
    # (1e-4 relative: the band holds at the nodes, the path may peak slightly between them)
    assert np.all(res.u_rate <= P.valve_rate(res.x[:, 0].max()) * (1 + 1e-4))
    after = res.t >= res.T_direct - 1e-9
    assert np.all(np.abs(res.x[after, 0] - 1.0) <= 0.05 + 1e-6)
    # The shooting arcs replayed on the exact plant in 20 ms pieces: inside the band from
    # T on (the sampled depths, a lower bound on the excursion) and at rest at the end.
    plant, x, t = Plant(P), np.zeros(3), 0.0
    worst = 0.0
    for i, tau in enumerate(res.arcs):
        for h in np.diff(np.linspace(0.0, tau, max(2, int(tau / 0.02) + 1))):
            x, t = plant.step(x, P.u_max if i % 2 == 0 else P.u_min, h), t + h
            if t > res.T + 1e-6:
                worst = max(worst, abs(x[0] - 1.0))
    assert worst <= 0.05 * (1 + 1e-5)
    assert abs(x[1]) < 1e-3 and abs(x[2]) < 1e-2


def test_cache_round_trip(fresh_cache):
    first = minimum_time(2.0, None, P)
    files = list(fresh_cache.glob("limits/*.json"))
    assert len(files) == 1
    assert json.loads(files[0].read_text())["result"]["T"] == first.T
    limits._minimum_time_cached.cache_clear()
    again = minimum_time(2.0, None, P)  # from the file
    assert again.T == first.T and np.array_equal(again.x, first.x)
    files[0].write_text("{not json")
    limits._minimum_time_cached.cache_clear()
    assert minimum_time(2.0, None, P).T == pytest.approx(first.T, abs=1e-9)  # recomputed


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"r": -1.0}, "setpoint"), ({"r": 0.0}, "start depth"), ({"r": 1.0, "band": 1.5}, "band")],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        minimum_time(**kwargs)


def _central_differences(tau, edge, h=1e-5):
    """Per arc duration: the paths with that duration moved by +h and -h, and h."""
    for i in range(tau.size):
        e = np.zeros(tau.size)
        e[i] = h
        yield i, simulate_arcs(tau + e, 1, [0.0, 0.0, 0.0], P, edge), simulate_arcs(
            tau - e, 1, [0.0, 0.0, 0.0], P, edge), h


@pytest.mark.parametrize("edge", [0.95, 2.0])
def test_arc_gradients_match_finite_differences(edge):
    # The exact derivatives w.r.t. the arc durations (variational equation + switching
    # times) against central differences of the same integration: final state, band-edge
    # crossing time (edge 0.95 m: crossed in the third arc) and turning-point depths.
    tau = np.array([20.9, 5.0, 17.0, 0.8, 0.3])
    path = simulate_arcs(tau, 1, [0.0, 0.0, 0.0], P, edge)
    for i, hi, lo, h in _central_differences(tau, edge):
        fd = (hi.x - lo.x) / (2 * h)
        assert np.allclose(path.dx[:, i], fd, rtol=1e-5, atol=1e-6)
        if np.isfinite(path.t_edge):
            assert path.dt_edge[i] == pytest.approx((hi.t_edge - lo.t_edge) / (2 * h), abs=1e-5)
        assert len(hi.turns) == len(lo.turns) == len(path.turns)
        for (_, _s, ds), (_, s_hi, _), (_, s_lo, _) in zip(path.turns, hi.turns, lo.turns,
                                                         strict=True):
            # d(depth at v = 0)/dtau: the v dt* term vanishes at a turning point.
            assert ds[0, i] == pytest.approx((s_hi[0] - s_lo[0]) / (2 * h), abs=1e-5)
    assert np.isfinite(path.t_edge) == (edge < 1.5)


# A valve that passes no oil near the surface: f(d) = 0 above -dp0 / k_dp = 1.02 m.
CLOSED_NEAR_SURFACE = DrifterParams().replace(dp0=-0.01)


def test_direct_integrator_uses_the_plant_valve_law():
    # Above the cut-off depth no oil flows (up to the 1e-12 MPa floor); below it the
    # interval advances u by f(d) h, as the plant does.
    from drifter.limits.direct import SETTINGS, _integrator

    p = CLOSED_NEAR_SURFACE
    F = _integrator(p, SETTINGS.substeps, SETTINGS.floor)
    assert float(F([0.5, 0.0, 0.0], 1.0, 0.0, 1.0)[2]) == pytest.approx(0.0, abs=1e-5)
    assert float(F([5.0, 0.0, 0.0], 1.0, 0.0, 1e-3)[2]) == pytest.approx(p.valve_rate(5.0) * 1e-3,
                                                                         rel=1e-6)


@pytest.mark.parametrize(("r", "band", "d0"), [(5.0, None, 2.0), (5.0, 0.02, 2.0), (2.0, None, 5.0)])
def test_solvers_agree_with_a_valve_closed_near_the_surface(r, band, d0):
    # Moves below the cut-off depth: both solvers see the plant's law, so they agree
    # (the direct solve used to clamp dp0 at 0 and found a rest time 5 s too short at 5 m).
    p = CLOSED_NEAR_SURFACE
    res = minimum_time(r, band, p, d0, cache=False)
    assert res.agree and abs(res.T - res.T_direct) < 0.1
    if band is None:  # the arcs replayed on the exact plant end at rest at r
        plant, x = Plant(p), np.array([d0, 0.0, 0.0])
        for i, tau in enumerate(res.arcs):
            x = plant.step(x, p.u_max if (i % 2 == 0) == (r > d0) else p.u_min, tau)
        assert x[0] == pytest.approx(r, abs=2e-3)
        assert abs(x[1]) < 1e-3 and abs(x[2]) < 1e-2


def test_dive_from_above_the_valve_cut_off_is_refused():
    # From rest with u = 0 where f(d0) = 0 the actuator can only pump: no dive is possible.
    with pytest.raises(ValueError, match="cannot start sinking"):
        minimum_time(3.0, 0.02, CLOSED_NEAR_SURFACE)
    with pytest.raises(ValueError, match="cannot start sinking"):
        limits.limit_table([3.0], CLOSED_NEAR_SURFACE, d0=0.5)


@pytest.mark.slow
@pytest.mark.parametrize("r", [50.0, 100.0])
def test_deep_rest_limits_coast_at_the_end_stop_and_the_plant_confirms(r):
    # Below about 48 m the valve fills the bladder (u = u_max) before the brake: the first
    # arc ends in a coast at the end stop. The shooting solve used to refuse such dives.
    res = minimum_time(r, None, P, cache=False)
    assert res.agree and abs(res.T - res.T_direct) < 0.1
    path = simulate_arcs(res.arcs, 1, [0.0, 0.0, 0.0], P)
    assert path.u_range[1] == pytest.approx(P.u_max, abs=1e-9) and path.u_range[0] >= P.u_min
    plant, x = Plant(P), np.zeros(3)
    for i, tau in enumerate(res.arcs):
        x = plant.step(x, P.u_max if i % 2 == 0 else P.u_min, tau)
    assert x[0] == pytest.approx(r, abs=2e-3)
    assert abs(x[1]) < 1e-3 and abs(x[2]) < 1e-2


@pytest.mark.slow
def test_a_deep_band_limit_agrees_and_an_ascent_from_depth_coasts_at_the_other_stop():
    res = minimum_time(80.0, 0.05, P, cache=False)
    assert res.agree and abs(res.T - res.T_direct) < 0.1
    up = minimum_time(2.0, None, P, d0=100.0, cache=False)
    assert up.agree and abs(up.T - up.T_direct) < 0.1


@pytest.mark.parametrize("edge", [None, 40.0])
def test_arc_gradients_match_finite_differences_through_an_end_stop(edge):
    # The first arc fills the bladder to u_max and coasts there (crossing 40 m while it
    # coasts); the pump arc leaves the stop.
    tau = np.array([200.0, 60.0, 5.0])
    path = simulate_arcs(tau, 1, [0.0, 0.0, 0.0], P, edge)
    assert path.u_range[1] == pytest.approx(P.u_max, abs=1e-9)
    for i, hi, lo, h in _central_differences(tau, edge):
        assert np.allclose(path.dx[:, i], (hi.x - lo.x) / (2 * h), rtol=1e-5, atol=1e-5)
        if edge is not None:
            assert path.dt_edge[i] == pytest.approx((hi.t_edge - lo.t_edge) / (2 * h), abs=1e-5)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"r": 100.5}, "max_depth"), ({"r": 1e9}, "max_depth"), ({"r": 3.0, "d0": 150.0}, "max_depth"),
])
def test_a_limit_beyond_the_rated_depth_is_refused_at_once(kwargs, match):
    with pytest.raises(ValueError, match=match):
        minimum_time(**kwargs, cache=False)


def test_drifter_limits_refuses_a_setpoint_beyond_the_rating_in_one_line(capsys):
    from drifter.cli import main

    assert main(["limits", "1e9", "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "max_depth" in err
