"""rate-mpc's online learning of its devices' rates (drifter.controllers.rate_learning)."""

from __future__ import annotations

import numpy as np
import pytest

from drifter import DrifterParams, make_pilot, simulate
from drifter.controllers.rate_learning import RATE_MEMORY, OnlineEstimator
from drifter.sensors import Sensors

P = DrifterParams()


def _full_rate_samples(estimator: OnlineEstimator, rate: float, noise: float, n: int, seed: int = 0) -> None:
    """``n`` samples of the pump asked for twice its model's full-sample move, running at
    ``rate`` [unit/s], its measured move off by ``noise`` [unit] (std)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x0 = np.array([5.0, 0.0, 10.0])
        du = -rate + noise * rng.standard_normal()
        estimator.update(x0, 10.0 - 2.0 * P.k_p, x0 + np.array([0.0, 0.0, du]), 1.0)


def test_a_device_as_modelled_is_learned_at_its_rate_despite_a_noisy_measured_move():
    # Each short move alone, taken as the rate, ratcheted it down to the lowest noisy sample.
    est = OnlineEstimator(P, mechanics=False)
    _full_rate_samples(est, P.k_p, noise=0.3, n=RATE_MEMORY)
    learned = []
    for seed in range(200):
        _full_rate_samples(est, P.k_p, noise=0.3, n=1, seed=seed)
        learned.append(est.scale["pump"])
    assert est.verified["pump"]
    # A clipped mean of 8 samples of 3.6 % noise: 0.986 +- 0.008 (the last short sample alone,
    # as before: down to 0.9 in 200).
    assert min(learned) >= 0.95


@pytest.mark.parametrize("factor", [0.6, 0.8])
def test_a_slower_device_is_learned_at_its_rate(factor):
    est = OnlineEstimator(P, mechanics=False)
    _full_rate_samples(est, factor * P.k_p, noise=0.0, n=RATE_MEMORY)
    assert est.scale["pump"] == pytest.approx(factor, abs=1e-9)
    # The mean of the samples so far (up to RATE_MEMORY): the first is the rate, a second one
    # at the model's rate halves the way back.
    est = OnlineEstimator(P, mechanics=False)
    _full_rate_samples(est, factor * P.k_p, noise=0.0, n=1)
    assert est.scale["pump"] == pytest.approx(factor)
    _full_rate_samples(est, P.k_p, noise=0.0, n=1)
    assert est.scale["pump"] == pytest.approx((1.0 + factor) / 2.0)


def test_the_pilot_learns_the_true_rates_whatever_the_unknown_neutral_offset():
    # The controller's state is measured from the estimated neutral point; a revised estimate
    # (tens of units in the first seconds of a dive) is no motion of the device. The plant's
    # devices are the model's: every learned rate is within 10 % of it (the noisy readings'
    # own scatter is a few %; the two dives part where their offsets' first estimates differ).
    for offset in (5.0, 60.0):
        pilot = make_pilot("rate-mpc", P)
        plant = P.replace(neutral_offset=offset)
        simulate(pilot, 3.0, 150.0, params=plant, x0=[0.0, 0.0, offset], sensors=Sensors.default(0))
        for device, scale in pilot.controller._estimator.scale.items():
            assert 0.9 <= scale <= 1.02, (offset, device, scale)
