"""rate-mpc: prediction exact against the plant, rate bounds, settling near the limit, robustness."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import quad

from drifter.controllers import make_controller
from drifter.controllers.base import Controller
from drifter.controllers.rate_model import (
    MechanicsModel,
    actuator_forcing,
    interval_coefficients,
    predict,
)
from drifter.controllers.rate_mpc import RateMPC
from drifter.limits import minimum_time
from drifter.metrics import overshoot, settling_time
from drifter.params import DrifterParams
from drifter.plant import Plant
from drifter.simulate import simulate

P = DrifterParams()
MODEL = MechanicsModel.from_params(P)


class Recorder(Controller):
    """Wraps a controller and keeps every (x, u_c) it saw and issued."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.log: list[tuple[np.ndarray, float]] = []
        super().__init__(inner.params, inner.dt)

    def reset(self) -> None:
        if hasattr(self, "inner"):
            self.inner.reset()
            self.log = []

    def _step(self, t, x, r):
        u_c = self.inner.step(t, x, r)
        self.log.append((x.copy(), u_c))
        return u_c


def _plant_path(x0, w, h):
    """Exact plant under targets u_c = u + w_j h_j (each reached within its interval)."""
    plant, x, xs = Plant(P), np.asarray(x0, float), [np.asarray(x0, float)]
    for wj, hj in zip(w, h, strict=True):
        x = plant.step(x, x[2] + wj * hj, hj)
        xs.append(x)
    return np.array(xs)


def test_interval_coefficients_match_quadrature_on_both_branches():
    # Small alpha h uses a series, larger the closed form: both must equal the integrals
    # psi0 = int_0^h exp(-a s) ds and chi0 = int_0^h psi0(s) ds.
    h = 1.0
    alphas = np.array([0.0, 1e-7, 0.999e-3, 1.001e-3, 0.5, 1.2])
    E, psi0, chi0 = interval_coefficients(alphas, h)
    for a, e, p0, c0 in zip(alphas, E, psi0, chi0, strict=True):
        ref_p = quad(lambda s, a=a: np.exp(-a * s), 0, h, epsabs=0, epsrel=1e-13)[0]
        ref_c = quad(lambda t, a=a: quad(lambda s: np.exp(-a * s), 0, t, epsrel=1e-13)[0],
                     0, h, epsabs=0, epsrel=1e-12)[0]
        assert e == pytest.approx(np.exp(-a * h), rel=1e-14)
        assert p0 == pytest.approx(ref_p, rel=1e-11)
        assert c0 == pytest.approx(ref_c, rel=1e-10)


def test_actuator_forcing_matches_quadrature():
    alpha, h, R = 0.7, 1.0, 2.0
    for w in (0.3, 1.5, 2.0):
        tau = w * h / R
        u = lambda t, w=w, tau=tau: w * h * min(t, tau) / tau  # noqa: E731
        fv = quad(lambda t, u=u: np.exp(-alpha * (h - t)) * u(t), 0, h, points=[tau])[0]
        fd = quad(lambda t, u=u: (1 - np.exp(-alpha * (h - t))) / alpha * u(t), 0, h,
                  points=[tau])[0]
        Fv, Fd, sv, sd = actuator_forcing(np.array([alpha]), h, np.array([w]), np.array([R]), R)
        assert Fv[0] == pytest.approx(fv, rel=1e-9) and Fd[0] == pytest.approx(fd, rel=1e-9)
    # At w -> 0 the move is a step at t = 0: slope h psi0(h).
    _, _, sv, _ = actuator_forcing(np.array([alpha]), h, np.array([0.0]), np.array([R]), R)
    assert sv[0] == pytest.approx(h * (1 - np.exp(-alpha * h)) / alpha)


@pytest.mark.parametrize("h", [np.ones(20), np.array([1.0] * 10 + [5.0] * 4)])
def test_prediction_matches_exact_plant(h):
    rng = np.random.default_rng(1)
    x0 = np.array([3.0, 0.12, 40.0])
    w = rng.uniform(-0.3 * P.k_p, 0.3, h.size)
    X = _plant_path(x0, w, h)
    v_lin = 0.5 * (X[:-1, 1] + X[1:, 1])
    up = np.array([P.valve_rate(min(a, b)) for a, b in zip(X[:-1, 0], X[1:, 0], strict=True)])
    pred = predict(x0, v_lin, w, up, MODEL, h)
    # Linearised at the true path, the prediction is the plant up to the drag curvature
    # within an interval: 0.1 mm over the 1 s samples, 1 mm over the 5 s coarse ones.
    err = np.abs(pred.d_c + pred.d_G @ w - X[1:, 0])
    assert err[h == 1.0].max() < 1e-4 and err.max() < 1e-3
    assert np.abs(pred.u_c + pred.u_G @ w - X[1:, 2]).max() < 1e-9
    # The sensitivities are the plant's (finite differences on the plant).
    i, eps = 3, 1e-4
    w2 = w.copy()
    w2[i] += eps
    fd = (_plant_path(x0, w2, h)[1:, 0] - X[1:, 0]) / eps
    assert np.abs(fd - pred.d_G[:, i]).max() < 5e-3 * np.abs(pred.d_G[:, i]).max()


def test_issued_targets_respect_rate_bounds():
    rec = Recorder(make_controller("rate-mpc", P))
    profile = [(0.0, 3.0), (90.0, 1.0), (200.0, 4.0)]
    simulate(rec, profile, 300)
    tol = 1e-9
    for x, u_c in rec.log:
        move = u_c - x[2]
        assert move >= -P.k_p * rec.dt - tol
        assert move <= P.valve_rate(x[0]) * rec.dt + tol


@pytest.mark.slow
@pytest.mark.parametrize("r", [3.0, 10.0])
def test_dive_settles_within_two_seconds_of_the_limit(r):
    """Settling (2 % band) within T* + 2 s, read at the 1 Hz samples.

    Settling is measured at the samples, so a response can only be certified settled at
    a sample: the bound checked is the first sample at or after T* + 2 s. (At 10 m,
    T* + 2 = 91.86 s and rate-mpc, like rate-nlp, settles at 92 s; see docs/rate_mpc.md.)
    """
    res = simulate(make_controller("rate-mpc", P), r, 300)
    t_star = minimum_time(r, 0.02, P).T
    ts = settling_time(res.t, res.depth, r, 0.02)
    assert ts <= np.ceil(t_star + 2.0)
    assert overshoot(res.depth, r) <= 0.5
    # Zero steady error on the exact plant: the last 50 s within 0.1 mm.
    assert np.abs(res.depth[-50:] - r).max() < 1e-4


@pytest.mark.slow
def test_robust_to_twenty_percent_model_error():
    keys = ("k", "k_uF", "k_p", "k_pq")
    for signs in itertools.product((-1, 1), repeat=4):
        truth = P.replace(**{k: getattr(P, k) * (1 + 0.2 * s) for k, s in zip(keys, signs,
                                                                               strict=True)})
        res = simulate(make_controller("rate-mpc", P), 3.0, 300, params=truth)
        assert np.isfinite(settling_time(res.t, res.depth, 3.0, 0.02)), signs
        assert overshoot(res.depth, 3.0) <= 2.0, signs


@pytest.mark.slow
def test_nlp_reference_settles_alike():
    r = 3.0
    qp = simulate(make_controller("rate-mpc", P), r, 100)
    nlp = simulate(make_controller("rate-nlp", P), r, 100)
    ts_qp = settling_time(qp.t, qp.depth, r, 0.02)
    ts_nlp = settling_time(nlp.t, nlp.depth, r, 0.02)
    assert abs(ts_qp - ts_nlp) <= 1.0
    assert overshoot(nlp.depth, r) <= 0.5


def test_ascent_lands_without_large_overshoot():
    res = simulate(make_controller("rate-mpc", P), 1.0, 200, x0=[10.0, 0.0, 0.0])
    assert np.isfinite(settling_time(res.t, res.depth, 1.0, 0.02))
    assert overshoot(res.depth, 1.0) <= 2.0


@pytest.mark.parametrize(
    ("opts", "match"),
    [({"horizon": 1}, "horizon"), ({"q": -1.0}, "q"), ({"rate_margin": 1.0}, "rate_margin")],
)
def test_bad_options(opts, match):
    with pytest.raises(ValueError, match=match):
        RateMPC(P, **opts)
