"""Identifiability: what logs without excitation cannot determine is refused (kept from
the base, flagged, warned about), never reported as a confident estimate; what they do
determine is reported; rich logs still determine every parameter."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from drifter.cli import main
from drifter.experiments.protocol import run_hold, run_protocol
from drifter.identify import IdentifiabilityError, IdentificationWarning, identify
from drifter.identify.identifiability import MAX_CONDITION, Z95, determine
from drifter.logs import DrifterLog
from drifter.params import DrifterParams

BASE = DrifterParams()
NAMES = ("k", "k_uF", "k_p", "k_pq", "dp0")


def _identify_quiet(logs, base=BASE):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = identify(logs, base)
    return result, [str(w.message) for w in caught if w.category is IdentificationWarning]


def _hovering_log(seed: int) -> DrifterLog:
    """Neutral buoyancy (u = 0) at 10 m, 1 cm depth noise: no excitation at all."""
    return run_hold(BASE, 0.0, depth=10.0, duration=300.0, seed=seed)


def test_hovering_log_determines_nothing_and_says_so() -> None:
    """Constant depth at u = 0 used to give k and k_uF from the start grid with 95 %
    intervals of zero width; now no parameter is reported at all."""
    with pytest.raises(IdentifiabilityError, match="determine no parameter") as err:
        identify([_hovering_log(0)])
    message = str(err.value)
    assert "k_uF: the logs carry no information on it" in message
    assert all(f"{name}:" in message for name in NAMES)
    assert "drifter experiment" in message
    assert isinstance(err.value, ValueError)


def test_cli_exits_1_with_the_reason_on_a_log_that_determines_nothing(tmp_path: Path,
                                                                        capsys) -> None:
    assert main(["experiment", "--out", str(tmp_path), "--hold", "0", "--hold-depth", "10"]) == 0
    out = tmp_path / "id.toml"
    assert main(["identify", str(tmp_path / "hold_u000.csv"), "-o", str(out), "--no-plot"]) == 1
    assert "determine no parameter" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(("seed", "depth0"), [(0, 0.0), (1, 0.0), (2, 0.0), (3, 5.0), (4, 5.0)])
def test_terminal_velocity_log_refuses_k_and_k_uF_and_reports_their_ratio(
        seed: int, depth0: float) -> None:
    """u = 40 held at terminal velocity from the first sample (at the surface or at 5 m):
    only sqrt(k_uF u / k) is in the log. The fit
    used to end anywhere along that valley (k from the grid's 7.5 to thousands) and
    could run the RK4 beyond its stability limit; now k and k_uF are refused and the
    ratio is reported with an interval that holds the truth."""
    truth = BASE.replace(k=0.8 * BASE.k, k_uF=1.25 * BASE.k_uF)
    log = run_hold(truth, 40.0, depth=depth0, duration=240.0, seed=seed)
    assert np.ptp(log.actuator) == 0.0 and not np.any(log.pump) and not np.any(log.valve)
    result, notes = _identify_quiet([log])
    assert (result.params.k, result.params.k_uF) == (BASE.k, BASE.k_uF)
    assert {"k", "k_uF"} <= set(result.unidentified)
    assert "k" not in result.ci and "k_uF" not in result.ci  # no interval, zero-width or other
    assert result.method["k"].startswith("REFUSED")
    ratio, (lo, hi) = result.combinations["k_uF/k"]
    true_ratio = truth.k_uF / truth.k
    assert ratio == pytest.approx(true_ratio, rel=0.005)
    assert lo < true_ratio < hi and 0.0 < (hi - lo) / ratio < 0.02
    drag_note = next(n for n in notes if "k and k_uF not identified" in n)
    assert "k_uF/k" in drag_note and "drifter experiment" in drag_note


def test_rich_protocol_still_determines_every_parameter() -> None:
    """The identification protocol (five dive levels, pump and valve tests) on a drifter
    10-30 % off the defaults, 1 cm noise: nothing refused, every parameter within
    0.15 % of the truth, a well-conditioned drag fit."""
    truth = BASE.replace(**{n: getattr(BASE, n) * f
                            for n, f in zip(NAMES, (0.75, 1.3, 0.8, 1.15, 0.7), strict=True)})
    result, notes = _identify_quiet(run_protocol(truth, noise=0.01, seed=21))
    assert result.unidentified == {} and result.combinations == {} and notes == []
    for name in NAMES:
        assert getattr(result.params, name) == pytest.approx(getattr(truth, name), rel=0.0015)
    assert 1.0 <= result.conditioning["drag"] < 1e3
    assert result.conditioning["valve"] < 1e3


def test_base_config_far_from_the_drifter_is_fitted_or_reported_not_a_crash() -> None:
    """A base whose transients are 1e4 times faster than the drifter's (k, k_uF x 1e4)
    started RK4 beyond its stability limit at the capped sub-step count (SciPy:
    "Residuals are not finite in the initial point"): the search now keeps transients
    the sub-steps resolve, and finds the drifter. A base 1e4 times slower puts the
    drifter beyond the search bound: k and k_uF are refused, saying so."""
    logs = run_protocol(BASE, noise=0.01, seed=1, levels=(200.0,), flow_test=False)
    fast = BASE.replace(k=1e4 * BASE.k, k_uF=1e4 * BASE.k_uF)
    found, _ = _identify_quiet(logs, fast)
    assert found.params.k == pytest.approx(BASE.k, rel=0.01)
    assert found.params.k_uF == pytest.approx(BASE.k_uF, rel=0.01)
    slow = BASE.replace(k=1e-4 * BASE.k, k_uF=1e-4 * BASE.k_uF)
    result, notes = _identify_quiet(logs, slow)
    assert (result.params.k, result.params.k_uF) == (slow.k, slow.k_uF)
    assert "base config is far from this drifter" in result.unidentified["k"]
    assert "k_uF/k" not in result.combinations  # at this bound the ratio means nothing
    assert result.params.k_p == pytest.approx(BASE.k_p, rel=1e-3)  # the rest still fits


# -- the rule itself ---------------------------------------------------------------------


def test_zero_information_refuses_every_parameter() -> None:
    found = determine(("a", "b"), np.zeros((2, 2)), 1e-4)
    assert set(found.refused) == {"a", "b"}
    assert np.all(np.isinf(found.half_widths)) and found.directions == []
    assert math.isnan(found.condition)


def test_a_flat_direction_refuses_both_and_keeps_the_determined_ratio() -> None:
    """Information only along (1, -1): the ratio a/b is determined, a and b are not,
    however small the residual (noise-free data cannot fix a flat direction)."""
    w = np.array([1.0, -1.0]) / math.sqrt(2.0)
    jtj = 1e6 * np.outer(w, w)
    for s2 in (1e-4, 1e-30):
        found = determine(("a", "b"), jtj, s2)
        assert set(found.refused) == {"a", "b"}
        assert "no information" in found.refused["a"]
        np.testing.assert_array_equal(found.directions[0], [1.0, -1.0])
    # a/b = exp(ln a - ln b): information 1e6 / 2 per unit of (ln a - ln b) / 2.
    found = determine(("a", "b"), jtj, 1e-4)
    assert found.half_width(np.array([1.0, -1.0])) == pytest.approx(
        Z95 * math.sqrt(1e-4 / 5e5), rel=1e-12)


def test_a_parameter_off_the_flat_direction_is_kept() -> None:
    found = determine(("a", "b"), np.diag([1e6, 0.0]), 1e-4)
    assert list(found.refused) == ["b"]
    assert found.half_widths[0] == pytest.approx(Z95 * math.sqrt(1e-4 / 1e6), rel=1e-12)


def test_wide_and_ill_conditioned_directions() -> None:
    """Half-width above 50 %: refused; a condition number above MAX_CONDITION: the weak
    direction counts as absent even with a tiny residual."""
    wide = determine(("a",), np.array([[1.0]]), (0.6 / Z95) ** 2)
    assert "95% relative half-width 60%" in wide.refused["a"]
    loose = determine(("a",), np.array([[1.0]]), (0.3 / Z95) ** 2)
    assert loose.complete and loose.half_widths[0] == pytest.approx(0.3)
    ill = determine(("a", "b"), np.diag([1.0, 0.5 / MAX_CONDITION]), 1e-30)
    assert list(ill.refused) == ["b"] and ill.condition == pytest.approx(2 * MAX_CONDITION)
    good = determine(("a", "b"), np.array([[4.0, 1.0], [1.0, 2.0]]), 0.01)
    assert good.complete and good.condition < 10
    np.testing.assert_allclose(good.cov, 0.01 * np.linalg.inv([[4.0, 1.0], [1.0, 2.0]]),
                               rtol=1e-12)
