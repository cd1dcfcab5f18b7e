import math

import pytest

from drifter.params import DrifterParams, ParameterError


def test_paper_defaults_and_valve_rate():
    p = DrifterParams()
    # f(0) = 7.72 sqrt(0.0213) ~ 1.13 unit/s, f(10) ~ 2.67 unit/s (MODEL.md)
    assert p.valve_rate(0.0) == pytest.approx(7.72 * math.sqrt(0.0213))
    assert p.valve_rate(0.0) == pytest.approx(1.127, abs=1e-3)
    assert p.valve_rate(10.0) == pytest.approx(2.67, abs=1e-2)
    # the pump is about 8x faster than the valve at the surface (paper Sec. II-D)
    assert 7.0 < p.k_p / p.valve_rate(0.0) < 8.0


def test_negative_offset_closes_valve_near_surface():
    p = DrifterParams(dp0=-0.01)
    assert p.valve_rate(0.5) == 0.0
    assert p.valve_rate(2.0) > 0.0


def test_terminal_velocity_sign():
    p = DrifterParams()
    assert p.terminal_velocity(460) == pytest.approx(math.sqrt(0.0084 * 460 / 30))
    assert p.terminal_velocity(-100) < 0


def test_toml_roundtrip(tmp_path):
    p = DrifterParams(m=25.0, k_p=9.1)
    path = tmp_path / "d.toml"
    p.to_toml(path)
    assert DrifterParams.from_toml(path) == p


def test_unknown_key_named(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text("[drifter]\nmass = 3.0\n")
    with pytest.raises(ParameterError, match="mass"):
        DrifterParams.from_toml(path)


def test_unknown_table_named(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text("[drifterr]\nm = 3.0\n")
    with pytest.raises(ParameterError, match="drifterr"):
        DrifterParams.from_toml(path)


@pytest.mark.parametrize("key", ["m", "k", "k_uF", "k_p", "k_pq", "k_dp"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_impossible_values_named(key, value):
    with pytest.raises(ParameterError, match=key):
        DrifterParams(**{key: value})


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_named(value):
    with pytest.raises(ParameterError, match="dp0"):
        DrifterParams(dp0=value)


def test_limits_order():
    with pytest.raises(ParameterError, match="u_min"):
        DrifterParams(u_min=10.0, u_max=10.0)


def test_non_number_refused():
    with pytest.raises(ParameterError, match="'m'"):
        DrifterParams(m="20")


def test_the_corners_of_a_spread_are_every_combination_once():
    from drifter.params import MECHANICS, corners

    plants = corners(0.2)
    assert len(plants) == 2 ** len(MECHANICS)
    assert len({tuple(sorted(c.items())) for c in plants}) == len(plants)
    assert all(set(c.values()) <= {0.8, 1.2} for c in plants)
    base = DrifterParams()
    hot = base.scaled(plants[-1])
    assert hot.k == base.k * 1.2 and hot.k_uF == base.k_uF * 1.2 and hot.m == base.m
