"""The sea: each water model against its definition, TEOS-10 density at a known point, a
passive neutral drifter following the water, the plant in moving and stratified water."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drifter import DrifterParams, make_controller, simulate
from drifter.plant import Plant, make_plant
from drifter.sea import PROFILES, Density, InternalWaves, Profile, Sea, SurfaceWaves, Turbulence, Upwelling
from drifter.sea.water import G, WaterMotion

P = DrifterParams()


def test_ou_turbulence_has_its_variance_and_correlation():
    model = Turbulence(std=0.02, correlation=120.0, seed=3)
    t = np.arange(0.0, 400_000.0, 5.0)
    w = np.array([model.velocity(s, 5.0) for s in t])
    assert np.std(w) == pytest.approx(0.02, rel=0.05)
    assert abs(np.mean(w)) < 0.002
    for lag in (60.0, 120.0, 240.0):
        k = int(lag / 5.0)
        rho = np.corrcoef(w[:-k], w[k:])[0, 1]
        assert rho == pytest.approx(math.exp(-lag / 120.0), abs=0.03)


def test_ou_turbulence_is_reproducible_and_fades_below_the_mixed_layer():
    a, b = Turbulence(seed=7), Turbulence(seed=7)
    times = [0.0, 10.5, 5000.0, 20000.0, 3.0]  # back in time too: regenerated identically
    assert [a.velocity(t, 1.0) for t in times] == [b.velocity(t, 1.0) for t in times]
    deep = Turbulence(seed=7, mixed_layer=20.0, fade=2.0)
    assert abs(deep.velocity(100.0, 40.0)) < 1e-4 * max(abs(deep.velocity(100.0, 5.0)), 1e-12) + 1e-9


def test_surface_waves_decay_as_exp_minus_kz_below_the_moving_surface():
    waves = SurfaceWaves(amplitude=0.5, period=8.0)
    k = (2 * math.pi / 8.0) ** 2 / G
    assert waves.wavenumber == pytest.approx(k)
    assert waves.velocity(0.0, 0.0) == 0.0  # the free surface is depth 0
    deep = waves.velocity(0.0, 1e4)  # the surface's own motion, seen from still water
    assert deep == pytest.approx(-0.5 * 2 * math.pi / 8.0)
    orbital = 1.0 - waves.velocity(0.0, 3.0) / deep  # the orbital motion's share at 3 m
    assert orbital == pytest.approx(math.exp(-3.0 * k))
    assert orbital == pytest.approx(0.83, abs=0.01)  # 8 s swell at 3 m


def test_internal_wave_velocity_is_the_heave_rate_and_decays_to_the_surface():
    iw = InternalWaves(amplitude=3.0, period=600.0, decay=10.0)
    for t in (0.0, 100.0, 333.0):
        h = 1e-3
        rate = (iw.heave(t + h, 7.0) - iw.heave(t - h, 7.0)) / (2 * h)
        assert iw.velocity(t, 7.0) == pytest.approx(rate, rel=1e-6)
    assert iw.heave(150.0, 0.0) == 0.0
    assert iw.heave(150.0, 1000.0) == pytest.approx(3.0)


def test_teos10_density_at_a_known_point():
    # gsw's check value: SA 35.16504 g/kg, CT 15 degC... here from practical salinity
    # 35 and 15 degC in situ at 0 dbar: 1025.97 kg/m^3 (UNESCO EOS-80 gives 1025.97).
    profile = Profile((0.0,), (15.0,), (35.0,), latitude=0.0, longitude=0.0)
    assert float(profile.density(0.0)) == pytest.approx(1025.97, abs=0.02)
    # seawater's compressibility, about 4.4e-6 per dbar: 0.0045 kg/m^3 per metre
    slope = float(profile.density(100.0) - profile.density(0.0)) / 100.0
    assert 0.0040 < slope < 0.0050
    fresh = Profile((0.0,), (4.0,), (0.0,))
    assert float(fresh.density(0.0)) == pytest.approx(999.97, abs=0.05)


def test_density_table_matches_gsw_and_heaves_with_the_water():
    profile = PROFILES["coastal-summer"]
    table = Density(profile, 50.0)
    for z in (0.0, 3.3, 9.0, 17.25, 49.0):
        assert table.in_situ(z) == pytest.approx(float(profile.density(z)), abs=2e-3)
    # water heaved down by 2 m carries the potential density of its rest depth
    expected = table.in_situ(10.0) + table.potential(8.0) - table.potential(10.0)
    assert table.heaved(10.0, 2.0) == pytest.approx(expected)
    assert table.rest_depth(table.potential(9.0)) == pytest.approx(9.0, abs=0.01)


def test_profile_refuses_bad_casts(tmp_path):
    with pytest.raises(ValueError, match="strictly increasing"):
        Profile((0.0, 5.0, 5.0), (10.0, 9.0, 8.0), (35.0, 35.0, 35.0))
    with pytest.raises(ValueError, match="same length"):
        Profile((0.0, 5.0), (10.0,), (35.0, 35.0))
    path = tmp_path / "cast.csv"
    path.write_text("depth_m,temperature_c\n0,10\n")
    with pytest.raises(ValueError, match="salinity_psu"):
        Profile.from_csv(path)
    path.write_text("depth_m,temperature_c,salinity_psu\n0,20,35\n10,12,35.2\n")
    cast = Profile.from_csv(path)
    assert cast.depth == (0.0, 10.0) and cast.name == "cast"


def test_a_passive_neutral_drifter_follows_the_water():
    # No stratification: a neutral drifter is a Lagrangian float (drag acts on the
    # relative velocity, the water's acceleration on the effective mass).
    sea = Sea([InternalWaves(3.0, 600.0)])
    plant = Plant(P, sea=sea)
    x, worst = np.array([20.0, sea.velocity(0.0, 20.0), 0.0]), 0.0
    for k in range(900):
        x = plant.step(x, 0.0, 1.0, t=float(k))
        worst = max(worst, abs(x[0] - (20.0 + sea.heave(k + 1.0, 20.0))))
    assert worst < 1e-6  # m: the stated error of the Lagrangian follow


def test_a_passive_neutral_float_heaves_with_the_waves_amplitude():
    sea = Sea([InternalWaves(2.0, 600.0)])
    plant = Plant(P, sea=sea)
    x, depths = np.array([20.0, sea.velocity(0.0, 20.0), 0.0]), []
    for k in range(1200):
        x = plant.step(x, 0.0, 1.0, t=float(k))
        depths.append(x[0])
    assert (max(depths) - min(depths)) / 2.0 == pytest.approx(2.0, abs=1e-3)


def test_stratification_pushes_a_rigid_drifter_back_to_its_density():
    # Neutral at the surface water's density, a rigid 20 L hull is lighter than the
    # deeper (denser, compressed) water: released at rest at 10 m, it rises.
    sea = Sea(profile="coastal-summer")
    plant = Plant(P, sea=sea)
    force = sea.buoyancy_force(0.0, 10.0, P.hull_volume)
    assert force < 0.0  # up
    assert force == pytest.approx(-(sea.density(0.0, 10.0) - sea.reference_density) * G * 0.02)
    x = plant.step(np.array([10.0, 0.0, 0.0]), 0.0, 20.0)
    assert x[0] < 10.0 and x[1] < 0.0


def test_upwelling_carries_a_neutral_drifter_up_at_its_speed():
    sea = Sea([Upwelling(-0.001)])
    plant = Plant(P, sea=sea)
    x = plant.step(np.array([10.0, -0.001, 0.0]), 0.0, 100.0)
    assert x[0] == pytest.approx(10.0 - 0.1, abs=1e-6)


def test_still_sea_is_the_paper_plant_and_variants_refuse_a_moving_sea():
    still = simulate(make_controller("pid", P), 3.0, 200.0, params=P)
    again = simulate(make_controller("pid", P), 3.0, 200.0, params=P, sea=Sea())
    assert np.array_equal(still.depth, again.depth)
    with pytest.raises(ValueError, match="exact"):
        make_plant("sgn", P, sea=Sea([Upwelling(-0.001)]))


def test_simulate_records_the_water_and_a_hold_in_waves():
    sea = Sea([InternalWaves(1.0, 600.0)], "open-ocean")
    res = simulate(make_controller("rate-mpc", P), 10.0, 900.0, params=P, sea=sea)
    assert {"water_velocity", "heave", "water_density"} <= set(res.series)
    assert res.water_density[-1] > sea.reference_density  # 10 m is denser than the surface
    err = np.abs(res.depth - 10.0)[res.t > 300]
    assert err.max() < 0.05  # the true state in 1 m waves: within 5 cm
    assert res.meta["sea"]["profile"] == "open-ocean"


def test_sea_from_mapping_refuses_unknown_keys_and_models():
    with pytest.raises(ValueError, match="unknown key"):
        Sea.from_mapping({"waves": []})
    with pytest.raises(ValueError, match="unknown water model"):
        WaterMotion.from_mapping([{"model": "tsunami"}])
    with pytest.raises(ValueError, match="unknown option"):
        WaterMotion.from_mapping([{"model": "turbulence", "sigma": 0.1}])
    with pytest.raises(ValueError, match="unknown profile"):
        Sea(profile="baltic")
    sea = Sea.from_mapping({"profile": "open-ocean", "water": [{"model": "upwelling", "w": -1e-4}]})
    again = Sea.from_mapping(sea.to_dict())
    assert again.velocity(5.0, 10.0) == sea.velocity(5.0, 10.0)
    assert again.reference_density == sea.reference_density
