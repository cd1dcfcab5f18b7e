"""Physics of the plants, checked against known solutions and an independent scipy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drifter.model import smooth_rhs
from drifter.params import DrifterParams
from drifter.plant import Plant, SgnPlant, SigmoidPlant, StepReport, make_plant, plant_names

P = DrifterParams()


# -- an independent reference: scipy DOP853 at rtol = atol = 1e-12 with terminal events -----


def reference_step(x, u_c, dt, p=P, tol=1e-12):
    """Hybrid reference step: solve_ivp with the literal ``v|v|`` and terminal events.

    Returns ``(x_end, pump_time, valve_time)``. Written from the model statement only
    (actuator stop event, surface event, resting phases with linear ``u``).
    """
    d, v, u = (float(c) for c in x)
    uc = min(max(float(u_c), p.u_min), p.u_max)
    t = pump = valve = 0.0
    if d == 0.0 and v < 0.0:
        v = 0.0
    for _ in range(100):
        if t >= dt:
            break
        mode = 0 if u == uc else (1 if uc > u else -1)
        if d <= 0.0 and v <= 0.0 and (u < 0.0 or (u <= 0.0 and mode != 1)):
            d = v = 0.0  # floating at the surface: only the actuator moves
            if mode == 0:
                break
            if mode == -1:
                span = min(dt - t, (u - uc) / p.k_p)
                u = uc if span < dt - t else u - p.k_p * span
                pump += span
            else:
                rate, goal = p.valve_rate(0.0), min(uc, 0.0)
                span = min(dt - t, (goal - u) / rate)
                u = goal if span < dt - t else u + rate * span
                valve += span
            t += span
            continue

        def rhs(_t, y, mode=mode):
            du = {0: 0.0, 1: p.valve_rate(max(y[0], 0.0)), -1: -p.k_p}[mode]
            return [y[1], (p.k_uF * y[2] - p.k * y[1] * abs(y[1])) / p.m, du]

        def surface(_t, y):
            return y[0]

        def stop(_t, y):
            return y[2] - uc

        surface.terminal, surface.direction = True, -1
        stop.terminal = True
        events = [surface, stop] if mode else [surface]
        sol = solve_ivp(rhs, (t, dt), [d, v, u], method="DOP853", rtol=tol, atol=tol, events=events)
        d, v, u = sol.y[:, -1]
        span = sol.t[-1] - t
        valve += span if mode == 1 else 0.0
        pump += span if mode == -1 else 0.0
        t = sol.t[-1]
        if sol.status == 1:
            if sol.t_events[0].size and sol.t_events[0][-1] == t:
                d, v = 0.0, 0.0
            if mode and sol.t_events[1].size and sol.t_events[1][-1] == t:
                u = uc
    return np.array([max(d, 0.0), v, u]), pump, valve


def random_cases(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        d = 0.0 if rng.random() < 0.2 else rng.uniform(0.0, 30.0)
        v = 0.0 if d == 0.0 else rng.uniform(-0.4, 0.4)
        yield np.array([d, v, rng.uniform(-460, 460)]), rng.uniform(-460, 460), rng.choice(
            [0.05, 0.5, 1.0, 4.0, 30.0]
        )


# -- API ----------------------------------------------------------------------------------------


def test_registry_and_report():
    assert plant_names() == ["exact", "sgn", "sigmoid"]
    assert type(make_plant("exact")) is Plant and make_plant("exact").name == "exact"
    assert isinstance(make_plant("sgn", h=0.005), SgnPlant)
    assert make_plant("sigmoid", P, ks=10).ks == 10
    with pytest.raises(ValueError, match="sgn"):
        make_plant("nope")
    with pytest.raises(ValueError, match="option"):
        make_plant("exact", bogus=1)
    report = Plant().advance([1.0, 0.0, 0.0], 5.0, 1.0)
    assert isinstance(report, StepReport) and report.x.shape == (3,)
    np.testing.assert_array_equal(Plant().step([1.0, 0.0, 0.0], 5.0, 1.0), report.x)


@pytest.mark.parametrize("name", ["exact", "sgn", "sigmoid"])
@pytest.mark.parametrize(
    ("x", "u_c", "dt", "match"),
    [
        ([np.nan, 0, 0], 0, 1, "finite"),
        ([1, np.inf, 0], 0, 1, "finite"),
        ([1, 0, 0], np.nan, 1, "u_c"),
        ([1, 0, 0], math.inf, 1, "u_c"),
        ([1, 0, 0], 0, 0.0, "dt"),
        ([1, 0, 0], 0, -1.0, "dt"),
        ([1, 0, 0], 0, math.nan, "dt"),
        ([-0.1, 0, 0], 0, 1, "depth"),
        ([1, 0], 0, 1, "shape"),
        ([[1, 0, 0]], 0, 1, "shape"),
        ([1, 0, 500], 0, 1, "end stops"),
    ],
)
def test_bad_input_is_refused(name, x, u_c, dt, match):
    with pytest.raises(ValueError, match=match):
        make_plant(name).advance(np.array(x, dtype=float), u_c, dt)


# -- mechanics with the actuator stopped ---------------------------------------------------------


@pytest.mark.parametrize("u", [460.0, 100.0, -100.0, -460.0])
def test_terminal_velocity(u):
    """Constant u: v -> sqrt(k_uF |u| / k) with the sign of u (deep water, no surface)."""
    x = Plant().step([2000.0, 0.0, u], u, 200.0)
    assert x[1] == pytest.approx(math.copysign(math.sqrt(P.k_uF * abs(u) / P.k), u), rel=1e-9)
    assert x[1] == pytest.approx(P.terminal_velocity(u), rel=1e-9)


@pytest.mark.parametrize(
    ("v0", "u"),
    [(0.0, 200.0), (0.3, 200.0), (0.5, 50.0), (-0.3, 200.0), (0.3, -200.0), (-0.2, -300.0),
     (0.4, 0.0), (-0.4, 0.0), (0.0, -1.0), (1e-12, 460.0)],
)
@pytest.mark.parametrize("duration", [0.3, 2.0, 20.0])
def test_closed_form_matches_solve_ivp(v0, u, duration):
    """tanh / tan / coast branches and the v = 0 crossing, against DOP853 at 1e-12."""
    x0 = [500.0, v0, u]
    expected, _, _ = reference_step(x0, u, duration)
    got = Plant().step(x0, u, duration)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_mirror_symmetry_and_semigroup():
    """Deep water: (v, u) -> (-v, -u) mirrors the motion; two half steps equal one step."""
    plant = Plant()
    down = plant.step([300.0, 0.2, -150.0], -150.0, 30.0)
    up = plant.step([300.0, -0.2, 150.0], 150.0, 30.0)
    assert down[0] - 300.0 == pytest.approx(300.0 - up[0], abs=1e-12)
    assert down[1] == pytest.approx(-up[1], abs=1e-14)
    x0 = [5.0, -0.1, -40.0]
    whole = plant.step(x0, 120.0, 4.0)
    halves = plant.step(plant.step(x0, 120.0, 2.0), 120.0, 2.0)
    np.testing.assert_allclose(whole, halves, rtol=0, atol=1e-9)


def test_neutral_drifter_loses_kinetic_energy_monotonically():
    plant = Plant()
    x = np.array([50.0, 0.5, 0.0])
    speeds = []
    for _ in range(50):
        x = plant.step(x, 0.0, 1.0)
        speeds.append(x[1])
    assert np.all(np.diff(speeds) < 0) and speeds[-1] > 0
    # coasting: v = v0 / (1 + c v0 t), d = d0 + log(1 + c v0 t) / c
    c = P.k / P.m
    assert speeds[-1] == pytest.approx(0.5 / (1 + c * 0.5 * 50), rel=1e-12)
    assert x[0] == pytest.approx(50 + math.log1p(c * 0.5 * 50) / c, rel=1e-12)


def test_positive_actuator_sinks():
    x = Plant().step([10.0, 0.0, 0.0], 100.0, 20.0)
    assert x[0] > 10.0 and x[1] > 0.0
    x = Plant().step([10.0, 0.0, 0.0], -100.0, 20.0)
    assert x[0] < 10.0 and x[1] < 0.0


# -- actuator -------------------------------------------------------------------------------------


@pytest.mark.parametrize("depth", [0.5, 5.0, 20.0, 100.0])
def test_valve_rate_and_pump_rate(depth):
    """Over a short interval du/dt = f(d) (valve) and exactly -k_p (pump)."""
    h = 1e-3
    x = Plant().step([depth, 0.0, 0.0], 400.0, h)
    assert (x[2] - 0.0) / h == pytest.approx(P.valve_rate(depth), rel=1e-6)
    x = Plant().step([depth, 0.0, 0.0], -400.0, h)
    assert (x[2] - 0.0) / h == pytest.approx(-P.k_p, rel=1e-12)


def test_actuator_stops_exactly_at_target():
    plant = Plant()
    r = plant.advance([8.0, 0.1, 20.0], 12.0, 1.0)  # pump, reachable in 8 / k_p s
    assert r.x[2] == 12.0 and r.valve_time == 0.0
    assert r.pump_time == pytest.approx(8.0 / P.k_p, rel=1e-13)
    assert r.travel == pytest.approx(8.0, rel=1e-14)
    r = plant.advance([8.0, 0.1, 20.0], 21.0, 1.0)  # valve, f(8) ~ 2.4 unit/s
    assert r.x[2] == 21.0 and r.pump_time == 0.0
    expected, pump, valve = reference_step([8.0, 0.1, 20.0], 21.0, 1.0)
    assert r.valve_time == pytest.approx(valve, rel=1e-9)
    assert r.valve_time == pytest.approx(1.0 / P.valve_rate(8.0), rel=0.05)
    np.testing.assert_allclose(r.x, expected, atol=1e-9)
    # after the stop u is constant: the rest of the sample is closed-form motion
    r2 = plant.advance(r.x, 21.0, 5.0)
    assert r2.x[2] == 21.0 and r2.pump_time == r2.valve_time == r2.travel == 0.0


def test_target_beyond_end_stops_is_clamped():
    r = Plant().advance([10.0, 0.0, 400.0], 1e6, 60.0)
    assert r.x[2] == P.u_max
    assert r.valve_time < 60.0  # it stopped at the end stop, not ran the whole sample
    r = Plant().advance([10.0, 0.0, -400.0], -1e6, 60.0)
    assert r.x[2] == P.u_min and r.pump_time == pytest.approx(60.0 / P.k_p, rel=1e-12)


def test_random_steps_match_reference_and_complementarity():
    plant = Plant()
    for x0, u_c, dt in random_cases(60, seed=3):
        r = plant.advance(x0, u_c, dt)
        expected, pump, valve = reference_step(x0, u_c, dt)
        np.testing.assert_allclose(r.x, expected, rtol=0, atol=2e-8, err_msg=f"{x0} {u_c} {dt}")
        assert r.pump_time == pytest.approx(pump, abs=1e-9)
        assert r.valve_time == pytest.approx(valve, abs=1e-9)
        assert r.pump_time * r.valve_time == 0.0 and r.switches == 0
        assert r.first_mode == r.last_mode
        assert P.u_min <= r.x[2] <= P.u_max and r.x[0] >= 0.0


# -- surface -------------------------------------------------------------------------------------


def test_floats_at_surface_with_negative_actuator():
    r = Plant().advance([0.0, 0.0, -100.0], -100.0, 50.0)
    np.testing.assert_array_equal(r.x, [0.0, 0.0, -100.0])
    r = Plant().advance([0.0, 0.0, -100.0], -300.0, 50.0)  # pumping keeps it up
    np.testing.assert_array_equal(r.x[:2], [0.0, 0.0])


def test_rising_drifter_stops_at_surface_and_never_goes_negative():
    plant = Plant()
    x = np.array([3.0, 0.0, -460.0])
    depths = []
    for _ in range(60):
        x = plant.step(x, -460.0, 1.0)
        depths.append(x[0])
    assert min(depths) == 0.0 and x[1] == 0.0
    # the contact time from the tanh branch: cosh(lam t) = exp(c d0)
    c, lam = P.k / P.m, math.sqrt(P.k_uF * 460 / P.m * P.k / P.m)
    t_hit = math.acosh(math.exp(c * 3.0)) / lam
    assert depths[math.floor(t_hit) - 1] > 0.0 and depths[math.ceil(t_hit)] == 0.0
    # a surface arrival with force still downward is an arrival, then it sinks again
    r = plant.advance([0.2, -0.4, 30.0], 30.0, 30.0)
    expected, _, _ = reference_step([0.2, -0.4, 30.0], 30.0, 30.0)
    np.testing.assert_allclose(r.x, expected, atol=1e-9)


def test_lift_off_when_actuator_crosses_zero():
    """At the surface with u = -10 and the valve opening: rests until u = 0, then sinks."""
    plant = Plant()
    t_lift = 10.0 / P.valve_rate(0.0)
    before = plant.step([0.0, 0.0, -10.0], 50.0, 0.99 * t_lift)
    np.testing.assert_array_equal(before[:2], [0.0, 0.0])
    assert before[2] == pytest.approx(-10.0 + 0.99 * t_lift * P.valve_rate(0.0))
    after = plant.step([0.0, 0.0, -10.0], 50.0, t_lift + 5.0)
    assert after[0] > 0.0 and after[1] > 0.0
    expected, _, valve = reference_step([0.0, 0.0, -10.0], 50.0, t_lift + 5.0)
    np.testing.assert_allclose(after, expected, atol=1e-9)


# -- accuracy ------------------------------------------------------------------------------------


def test_tolerance_convergence_over_300_random_steps():
    """Default tolerance vs 100x tighter: depth within 1e-6 m over 300 s of random targets."""
    rng = np.random.default_rng(7)
    targets = rng.uniform(-460, 460, 300)
    loose, tight = Plant(), Plant(rtol=Plant().rtol / 100, atol=Plant().atol / 100)
    xa = xb = np.array([5.0, 0.0, 0.0])
    worst = 0.0
    for u_c in targets:
        xa, xb = loose.step(xa, u_c, 1.0), tight.step(xb, u_c, 1.0)
        worst = max(worst, abs(xa[0] - xb[0]))
    assert worst < 1e-6


# -- variants ------------------------------------------------------------------------------------


def test_sgn_chatters_and_follows_exact_on_average():
    sgn, exact = SgnPlant(), Plant()
    r = sgn.advance([10.0, 0.0, 0.0], 1.0, 1.0)
    assert r.switches > 10 and r.pump_time > 0.0 and r.valve_time > 0.0
    assert r.pump_time + r.valve_time <= 1.0 + 1e-12
    assert abs(r.x[2] - 1.0) < P.k_p * sgn.h  # chatter band: one pump step
    # the same ODE: an open-loop dive agrees with the exact plant to within the chatter
    xs = xe = np.array([10.0, 0.0, 0.0])
    for _ in range(60):
        xs, xe = sgn.step(xs, 50.0, 1.0), exact.step(xe, 50.0, 1.0)
    assert abs(xs[0] - xe[0]) < 1e-3 * abs(xe[0] - 10.0)


def test_sigmoid_rhs_is_eq15_with_complementary_mapping():
    """The sigmoid plant integrates model.smooth_rhs with u_v = max(u_c, x3), u_p = min(u_c, x3)."""
    ks = 100.0

    def rhs(_t, y, u_c):
        return smooth_rhs(y, max(u_c, y[2]), min(u_c, y[2]), P, ks)

    for x0, u_c in [([10.0, 0.0, 0.0], 1.0), ([3.0, 0.1, 40.0], -60.0), ([20.0, -0.2, -5.0], 5.0)]:
        sol = solve_ivp(rhs, (0, 2.0), x0, args=(u_c,), method="Radau", rtol=1e-11, atol=1e-12)
        got = SigmoidPlant(ks=ks).step(x0, u_c, 2.0)
        np.testing.assert_allclose(got, sol.y[:, -1], rtol=0, atol=1e-6)


def test_summing_both_rates_would_be_faster_than_either_device():
    """Why u_v = u_p = u_c is wrong: eq. (15) would then run at f(d) + k_p."""
    x = np.array([10.0, 0.0, 0.0])
    wrong = smooth_rhs(x, 50.0, 50.0, P, 100.0)[2]
    right = smooth_rhs(x, 50.0, x[2], P, 100.0)[2]
    assert wrong == pytest.approx(P.valve_rate(10.0) + P.k_p, rel=1e-9)
    assert right == pytest.approx(P.valve_rate(10.0), rel=1e-9)


def test_sigmoid_agrees_with_sgn_open_loop():
    """Paper Fig. 5: almost no difference between the sgn and the sigmoid model (unit step)."""
    sgn, sig = SgnPlant(), SigmoidPlant()
    xs = xg = np.array([10.0, 0.0, 0.0])
    for _ in range(40):
        xs, xg = sgn.step(xs, 1.0, 1.0), sig.step(xg, 1.0, 1.0)
    assert xs[0] > 10.0 and xg[0] > 10.0  # valve opens, the drifter dives
    # Same shape, not the same numbers: at ~1 cm/s the drag sigmoid tanh(ks v / 2) is
    # ~0.6, so the ks = 100 model has less drag and dives ~10 % further.
    assert xg[0] - 10.0 == pytest.approx(xs[0] - 10.0, rel=0.15)
    assert xg[2] == pytest.approx(1.0, abs=0.01) and xs[2] == pytest.approx(1.0, abs=0.1)


def test_sigmoid_and_sgn_converge_to_exact():
    """ks -> inf and h -> 0 both approach the exact plant (unit step, 40 s from 10 m)."""
    def dive(plant):
        x = np.array([10.0, 0.0, 0.0])
        for _ in range(40):
            x = plant.step(x, 1.0, 1.0)
        return x[0] - 10.0

    exact = dive(Plant())
    errors_sig = [abs(dive(SigmoidPlant(ks=ks)) - exact) for ks in (100.0, 1000.0)]
    errors_sgn = [abs(dive(SgnPlant(h=h)) - exact) for h in (0.01, 0.001)]
    assert errors_sig[1] < 0.1 * errors_sig[0] and errors_sig[1] < 2e-3 * exact
    assert errors_sgn[1] < 0.3 * errors_sgn[0] and errors_sgn[1] < 2e-3 * exact


def test_fig5_open_loop_facts():
    """Fig. 5 setting: the step dives; zero-mean 0.5 Hz inputs ascend because the pump is faster."""
    from drifter.experiments.model_figures import SIGNALS, open_loop_responses, sigmoid_curves

    signals = {k: SIGNALS[k] for k in ("unit step", "square +-1 0.5 Hz", "unit sine 0.5 Hz")}
    responses = open_loop_responses(plants=("sgn", "sigmoid"), signals=signals, duration=30.0)
    for plant in ("sgn", "sigmoid"):
        assert responses[("unit step", plant)]["depth"][-1] > 10.05
        assert responses[("square +-1 0.5 Hz", plant)]["depth"][-1] < 10.0
        assert responses[("unit sine 0.5 Hz", plant)]["depth"][-1] < 10.0
        # the actuator follows the 0.5 Hz sine within one valve-rate lag
        sine = responses[("unit sine 0.5 Hz", plant)]
        assert np.nanmax(np.abs(sine["actuator"][1:] - sine["u_c"][:-1])) < 0.5
    curves = sigmoid_curves()
    steep = np.abs(curves["ks=100"] - curves["sgn"])
    assert np.all(np.abs(curves["ks=1"] - curves["sgn"]) >= steep - 1e-15)  # larger ks, closer


def test_valve_stop_near_end_of_sample_matches_reference():
    """Targets whose valve stop falls just before / after the sample end (both integration paths)."""
    plant = Plant()
    # The plant predicts the stop with f at the linearly extrapolated depth; these states
    # turn round within the sample, so the prediction errs both ways near reach = 1.
    for x0 in (np.array([0.3, 0.5, -400.0]), np.array([1.0, -0.5, 400.0])):
        rate = P.valve_rate(x0[0] + x0[1] * 1.0)
        for reach in np.linspace(0.85, 1.15, 13):
            u_c = x0[2] + reach * rate
            r = plant.advance(x0, u_c, 1.0)
            expected, pump, valve = reference_step(x0, u_c, 1.0)
            np.testing.assert_allclose(r.x, expected, rtol=0, atol=1e-9, err_msg=f"{x0} {reach}")
            assert r.valve_time == pytest.approx(valve, abs=1e-9) and pump == r.pump_time == 0.0


def test_round_off_actuator_values_do_not_stall():
    # Found by hypothesis: a pump from u ~ 1e-131 to ~ -5e-127 chased the velocity's sign
    # change of a round-off force at ever smaller steps until "no progress".
    plant = Plant(DrifterParams())
    for d in (0.0, 1.0):
        x = plant.step(np.array([d, 0.0, 1.9368558538511108e-131]), -5.549864774128115e-127, 1.0)
        assert x[0] == pytest.approx(d, abs=1e-12) and abs(x[1]) < 1e-12
    x = plant.step(np.array([1.0, 0.0, 1e-131]), -1.0, 1.0)
    assert x[2] == -1.0 and x[1] < 0.0  # the pump still runs the whole way


def test_tiny_opposing_force_coasts_like_zero_force():
    # Found by hypothesis: with u_c = -8.5e-29 after a pump the tan branch lost precision
    # (cos(atan(rho)) for |rho| ~ 4e12) and two half steps disagreed with one whole step.
    p = DrifterParams()
    plant = Plant(p)
    x0 = np.array([0.0, 0.0, 5.0])
    tiny, zero = plant.step(x0, -8.5e-29, 3.0), plant.step(x0, 0.0, 3.0)
    np.testing.assert_allclose(tiny[:2], zero[:2], rtol=1e-9)
    halves = plant.step(plant.step(x0, -8.5e-29, 1.5), -8.5e-29, 1.5)
    np.testing.assert_allclose(halves[:2], tiny[:2], rtol=1e-9)
