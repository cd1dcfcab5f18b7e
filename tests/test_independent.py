"""Our plant and controllers against an independent implementation of MODEL.md.

``tests/independent_plant.py`` re-implements the plant from MODEL.md without importing
``drifter.plant`` (``solve_ivp`` with events; a literal fixed-step ``sgn`` variant) and
has its own closed loop. Here: the exact plant agrees with it, and every controller,
driven by it, does what its documentation promises. Bounds:

- dives stay within ``[0, 1.25 r]`` (the model-based controllers document at most 2.0 %
  overshoot at 1-10 m, ``drifter table``; PID is held to ``[0, 1.5 r]``: docs 32 %);
- settled in the 2 % band by 300 s (the paper's slowest model-based settling time in
  Table 1 is DOBC's 275 s at 10 m; our docs list at most 118 s);
- ascents from rest at 10 m to 5 and 2 m stay below the surface (the tuning's criterion).

The whole study (all setpoints, +-10/20 % plants, noise, sgn plants) is
``python tests/independent_plant.py``; its table is in ``docs/independent_checks.md``.
``rate-nlp`` (IPOPT every step, ~0.1 s a sample) is left to the study for time.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import independent_plant as ip  # noqa: E402  (test helper next to this file)
from drifter.controllers import controller_names, make_controller  # noqa: E402
from drifter.params import DrifterParams  # noqa: E402

PAPER = DrifterParams()
MODEL_BASED = [n for n in controller_names() if n not in ("pid", "rate-nlp")]
SETTLE_BY = 300.0  # s


# -- the plants agree -------------------------------------------------------------------


@pytest.mark.parametrize("changes", [{}, {"k": 0.2, "k_p": 0.2, "k_pq": -0.2}])
def test_exact_plant_agrees_with_independent_plant(changes):
    worst, surface_samples = ip.crosscheck(ip.perturbed(changes), seed=7, sequences=12,
                                           steps=30)
    assert surface_samples > 50  # the surface rules were exercised
    assert worst < 1e-6


def test_independent_plant_known_solutions():
    p = PAPER
    plant = ip.IvpPlant(p)
    # Terminal velocity at constant u: sqrt(k_uF u / k).
    x = np.array([5.0, 0.0, 30.0])
    for _ in range(100):
        x = plant(x, 30.0, 1.0)
    assert x[1] == pytest.approx(math.sqrt(p.k_uF * 30.0 / p.k), rel=1e-9)
    # The pump stops exactly at a reachable target, runs the whole sample otherwise.
    assert plant(np.array([5.0, 0.0, 0.0]), -3.0, 1.0)[2] == -3.0
    assert plant(np.array([5.0, 0.0, 0.0]), -30.0, 1.0)[2] == pytest.approx(-p.k_p, abs=1e-9)
    # Floating with net buoyancy up: nothing moves but the actuator.
    assert np.array_equal(plant(np.array([0.0, 0.0, -5.0]), -5.0, 3.0), [0.0, 0.0, -5.0])
    # Rising into the surface: stops there and floats.
    y = plant(np.array([0.2, -0.2, -50.0]), -50.0, 5.0)
    assert y[0] == 0.0 and y[1] == 0.0


def test_literal_sgn_plant_chatters_near_the_target():
    p = PAPER
    y = ip.SgnRK4Plant(p)(np.array([5.0, 0.0, 0.0]), 3.0, 5.0)
    assert abs(y[2] - 3.0) <= p.k_p * 0.01 + 1e-12  # within one step's pump flow


# -- every controller on the independent plant ---------------------------------------


def _assert_dive(res: ip.CaseResult, r: float, top: float = 1.25) -> None:
    assert not any(f.startswith("raised") or f == "non-finite" for f in res.failures), res
    assert "u_c outside limits" not in res.failures
    assert 0.0 <= res.d_min and res.d_max <= top * r, res


@pytest.mark.parametrize("r", [3.0, 10.0])
@pytest.mark.parametrize("name", MODEL_BASED)
def test_controller_dives_on_independent_plant(name, r):
    res = ip.check_run(make_controller(name, PAPER), 0.0, r, 400.0, ip.IvpPlant(PAPER))
    _assert_dive(res, r)
    assert res.settled <= SETTLE_BY, res
    if name == "rate-mpc":
        assert res.overshoot <= 0.5, res  # docs/rate_mpc.md: goal <= 0.5 %, met everywhere


@pytest.mark.parametrize("name", MODEL_BASED)
def test_controller_dives_on_literal_sgn_plant(name):
    # The paper's own simulation: chattering actuator, fixed-step RK4 at 0.01 s. Before
    # the fix of rate-mpc's rate learning this plant made it learn a dead valve.
    res = ip.check_run(make_controller(name, PAPER), 0.0, 3.0, 300.0, ip.SgnRK4Plant(PAPER))
    _assert_dive(res, 3.0)
    assert res.settled <= SETTLE_BY, res


# Slow plant: more drag, less buoyancy, 20 % slower pump and valve than the controller's
# model (the paper's defaults).
SLOW = ip.perturbed({"k": 0.2, "k_uF": -0.2, "k_p": -0.2, "k_pq": -0.2})


@pytest.mark.parametrize("name", MODEL_BASED)
def test_controller_with_model_error(name):
    # Only rate-mpc documents robustness (docs/rate_mpc.md: +-20 % corners settle with
    # <= 2 % overshoot); for the others: it converges and stays in the dive's bounds.
    res = ip.check_run(make_controller(name, PAPER), 0.0, 10.0, 600.0, ip.IvpPlant(SLOW))
    _assert_dive(res, 10.0, top=1.5 if name == "mpc-conservative" else 1.25)
    assert math.isfinite(res.settled), res
    if name == "rate-mpc":
        assert res.overshoot <= 2.0 and res.settled <= SETTLE_BY, res


@pytest.mark.parametrize("name", [*MODEL_BASED, "pid"])
def test_controller_survives_measurement_noise(name):
    # 1 cm depth, 5 mm/s velocity, 1 unit flow-sensor noise (1 sigma): nothing raises,
    # targets stay within the end stops, the dive stays in its bounds.
    r = 10.0
    res = ip.check_run(make_controller(name, PAPER), 0.0, r, 400.0, ip.IvpPlant(PAPER),
                       noise=ip.NOISE, seed=3)
    _assert_dive(res, r, top=1.5 if name in ("pid", "mpc-conservative") else 1.25)
    if name != "pid":  # PID settles only after ~600 s (docs)
        assert res.rmse < 0.1 * r, res  # it dives and holds near r (not stuck at the top)


def test_pid_paper_gains_on_independent_plant():
    r = 10.0
    rec = ip.run(make_controller("pid", PAPER), r, 1000.0, ip.IvpPlant(PAPER))
    assert np.all(np.isfinite(rec.d))
    assert rec.d.min() >= 0.0 and rec.d.max() <= 1.5 * r
    assert ip.settle_time(rec.t, rec.d, r, 0.05 * r) <= 1000.0 - 100.0  # docs: 619 s


def test_rate_mpc_ascent_does_not_surface():
    # 10 -> 2 m from rest with a neutral actuator: braking an ascent needs the slow valve.
    res = ip.check_run(make_controller("rate-mpc", PAPER), 10.0, 2.0, 300.0,
                       ip.IvpPlant(PAPER))
    assert res.failures == [], res
    assert res.d_min >= 2.0 - 0.25 * 8.0 and res.d_min > 0.0


@pytest.mark.parametrize("name", ["mccmpc", "mpc", "mpc-conservative", "dobc"])
@pytest.mark.parametrize("r", [5.0, 2.0])
def test_ascent_does_not_surface(name, r):
    # Finding 3 of docs/independent_checks.md: with 20-30 s horizons (and DOBC at
    # omega_c = 0.1 rad/s) these rose through r to the surface; the tuning now judges
    # ascents too (2 % overshoot bound, docs/controllers.md). Checked here on the
    # independent plant: below the surface, within [r - 0.25 step, 10] m, settled.
    res = ip.check_run(make_controller(name, PAPER), 10.0, r, 300.0, ip.IvpPlant(PAPER))
    assert res.failures == [], res
    assert res.d_min > 0.0 and res.overshoot <= 2.0 + 0.5, res


@pytest.mark.parametrize("name", MODEL_BASED)
@pytest.mark.parametrize(("x", "r", "dt"), [((60.0, 0.2, 50.0), 60.0, 1.0),
                                            ((5.0, 0.1, 30.0), 3.0, 2.0)])
def test_controller_steps_deep_and_at_other_sample_times(name, x, r, dt):
    # Found by these checks: the closed-form ZOH overflowed (OverflowError) once
    # (a + g) dt > 709, below ~58 m or at dt = 2 s.
    ctl = make_controller(name, PAPER, dt=dt)
    for k in range(3):
        u_c = ctl.step(k * dt, np.array(x), r)
        assert PAPER.u_min <= u_c <= PAPER.u_max
