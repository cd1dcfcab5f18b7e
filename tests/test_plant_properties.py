"""Invariants of every plant for random states, targets and sample times (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from drifter.params import DrifterParams
from drifter.plant import make_plant

P = DrifterParams()
PLANTS = {name: make_plant(name, P) for name in ("exact", "sgn", "sigmoid")}

depths = st.one_of(st.just(0.0), st.floats(0.0, 200.0))
velocities = st.one_of(st.just(0.0), st.floats(-0.6, 0.6))
actuators = st.floats(P.u_min, P.u_max)
targets = st.one_of(st.floats(-2000.0, 2000.0), st.sampled_from([P.u_min, P.u_max, 0.0]))


def check_report(report, dt):
    d, v, u = report.x
    assert np.all(np.isfinite(report.x))
    assert d >= 0.0
    assert P.u_min <= u <= P.u_max
    assert 0.0 <= report.pump_time and 0.0 <= report.valve_time
    assert report.pump_time + report.valve_time <= dt * (1 + 1e-12)
    assert report.travel >= 0.0 and report.switches >= 0
    assert report.first_mode in (-1, 0, 1) and report.last_mode in (-1, 0, 1)


@settings(max_examples=200, deadline=None)
@given(d=depths, v=velocities, u=actuators, u_c=targets, dt=st.floats(1e-3, 60.0))
def test_exact_plant_invariants(d, v, u, u_c, dt):
    report = PLANTS["exact"].advance(np.array([d, v, u]), u_c, dt)
    check_report(report, dt)
    # complementarity: never both devices in one sample, no reversal
    assert report.pump_time * report.valve_time == 0.0 and report.switches == 0
    # the actuator moves monotonically towards the clamped target and never past it
    goal = min(max(u_c, P.u_min), P.u_max)
    lo, hi = min(u, goal), max(u, goal)
    assert lo <= report.x[2] <= hi
    assert math.isclose(report.travel, abs(report.x[2] - u), rel_tol=1e-12, abs_tol=1e-12)
    # pump rate is exact; the valve's is bounded by f at the depths visited
    if report.pump_time > 0:
        assert math.isclose(u - report.x[2], P.k_p * report.pump_time, rel_tol=1e-9, abs_tol=1e-9)


@settings(max_examples=100, deadline=None)
@given(d=depths, v=velocities, u=actuators, u_c=targets, dt=st.floats(1e-3, 3.0))
def test_variant_plant_invariants(d, v, u, u_c, dt):
    for name in ("sgn", "sigmoid"):
        check_report(PLANTS[name].advance(np.array([d, v, u]), u_c, dt), dt)


@settings(max_examples=100, deadline=None)
@given(d=depths, v=velocities, u=actuators, u_c=targets, dt=st.floats(0.01, 20.0))
def test_exact_plant_is_a_semigroup(d, v, u, u_c, dt):
    """Holding u_c for dt equals holding it for dt/2 twice (the plant has no hidden state)."""
    plant = PLANTS["exact"]
    x0 = np.array([d, v, u])
    whole = plant.step(x0, u_c, dt)
    halves = plant.step(plant.step(x0, u_c, dt / 2), u_c, dt / 2)
    assert np.allclose(whole, halves, rtol=1e-7, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(d=st.floats(0.0, 5.0), v=velocities, u=actuators, u_c=targets, dt=st.floats(1e-3, 30.0))
def test_exact_plant_with_valve_closed_near_surface(d, v, u, u_c, dt):
    """dp0 < 0: no valve flow above -dp0/k_dp ~ 1 m; invariants still hold, no hang."""
    params = P.replace(dp0=-0.01)
    report = make_plant("exact", params).advance(np.array([d, v, u]), u_c, dt)
    check_report(report, dt)
    assert report.pump_time * report.valve_time == 0.0
    if u_c > u and report.x[0] == 0.0 == d:
        assert report.x[2] == u  # floating with a dry valve: nothing flows


def test_a_negligible_force_coasts_onto_the_surface_and_stops():
    # A target a subnormal number from neutral: its force's terminal speed is ~1e-156 m/s,
    # whose closed forms once overflowed and let the drifter through the surface at -0.29 m/s.
    x = make_plant("exact", DrifterParams()).step(np.array([0.125, -0.5, 0.0]), -2.225073858507e-311, 1.0)
    assert x[0] == 0.0 and x[1] == 0.0
