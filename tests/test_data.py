"""A run as labelled data: CF attributes on every column, pandas and NetCDF round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from drifter import make_pilot, simulate
from drifter.cf import SERIES_ATTRS
from drifter.result import INTERVAL_COLUMNS, STATE_COLUMNS, Result
from drifter.sensors import Sensors
from drifter.simulate import SEA_COLUMNS, _Sensed


@pytest.fixture(scope="module")
def sensed_run() -> Result:
    """A pilot on noisy sensors: every column simulate writes, NaN on the last interval row."""
    return simulate(make_pilot("pid"), setpoint=3.0, duration=60, sensors=Sensors.default(seed=4))


def _assert_same_series(a: Result, b: Result) -> None:
    assert a.series.keys() == b.series.keys()
    for name, values in a.series.items():
        np.testing.assert_array_equal(values, b.series[name], err_msg=name)


def test_every_column_simulate_writes_has_units_and_a_long_name():
    for name in (*STATE_COLUMNS, *INTERVAL_COLUMNS, *_Sensed.columns, *SEA_COLUMNS):
        assert {"units", "long_name"} <= SERIES_ATTRS[name].keys(), name
    depths = [k for k, a in SERIES_ATTRS.items() if a.get("positive") == "down"]
    assert sorted(depths) == ["depth", "depth_reading", "est_depth", "pressure_depth", "setpoint"]


def test_netcdf_round_trip_keeps_values_units_and_meta(sensed_run, tmp_path):
    path = sensed_run.to_netcdf(tmp_path / "run.nc")
    with xr.open_dataset(path) as ds:
        assert ds.depth.attrs["units"] == "m" and ds.depth.attrs["positive"] == "down"
        assert ds.velocity.attrs["units"] == "m s-1" and ds.t.attrs["units"] == "s"
        assert ds.attrs["Conventions"].startswith("CF-")
        assert ds.t.dtype == np.float64  # seconds since the start, not decoded into dates
        back = Result.from_xarray(ds.load())
    _assert_same_series(sensed_run, back)
    assert np.isnan(back.u_c[-1])  # the last sample starts no interval
    assert back.meta == json.loads(json.dumps(sensed_run.meta))
    assert back.meta["sensors"]["pressure"]["noise"] == 0.01


def test_pandas_round_trip_keeps_values_and_units(sensed_run):
    df = sensed_run.to_pandas()
    assert df.index.name == "t" and len(df) == 61
    assert df.attrs["units"]["depth"] == "m" and df.attrs["units"]["pump_time"] == "s"
    assert df.attrs["positive"] == {"setpoint": "down", "depth": "down", "depth_reading": "down",
                                    "est_depth": "down"}
    np.testing.assert_array_equal(df["depth"].to_numpy(), sensed_run.depth)
    back = Result.from_pandas(df)
    _assert_same_series(sensed_run, back)
    assert back.meta == sensed_run.meta


def test_a_column_without_units_is_refused():
    res = Result({"t": np.arange(3.0), "salinity": np.ones(3)})
    with pytest.raises(ValueError, match="'salinity' has no CF attributes"):
        res.to_xarray()
