"""A run's series as labelled data: the CF metadata of every column, pandas and xarray forms.

:data:`SERIES_ATTRS` is the one place that says what each series column of a
:class:`~drifter.result.Result` is: its units (UDUNITS strings, as the CF conventions ask),
long name and, for the depths, ``positive = "down"``. :func:`to_dataset` and
:func:`to_dataframe` attach them; :func:`from_dataset` and :func:`from_dataframe` read
a run back, metadata included (kept as JSON in the ``drifter_meta`` attribute).

The actuator's units are the bladder's own scale (``|u| <= 460`` for the paper's
drifter): dimensionless, ``units = "1"``, with the scale named in ``comment``. Time is
the time since the start of the run (``units = "s"``), not a calendar time.

pandas and xarray are imported when first used (the ``data`` extra: ``pip install
'drifter[data]'``).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import numpy as np

from drifter._version import __version__
from drifter.io import jsonable

if TYPE_CHECKING:
    import pandas
    import xarray

__all__ = ["SERIES_ATTRS", "TIME", "from_dataframe", "from_dataset", "series_attrs", "to_dataframe",
           "to_dataset"]

TIME = "t"  # the series column that is the time coordinate
_META = "drifter_meta"  # the attribute holding the Result's metadata as JSON
_ACTUATOR = "bladder units: the actuator's own scale, positive sinks, 0 is neutral"


def _depth(long_name: str) -> dict[str, str]:
    return {"units": "m", "long_name": long_name, "positive": "down"}


def _actuator(long_name: str) -> dict[str, str]:
    return {"units": "1", "long_name": long_name, "comment": _ACTUATOR}


def _count(long_name: str) -> dict[str, str]:
    return {"units": "1", "long_name": long_name, "comment": "over the sample interval starting here; "
            "NaN on the last sample, which starts none"}


SERIES_ATTRS: dict[str, dict[str, str]] = {
    "t": {"units": "s", "long_name": "time since the start of the run", "axis": "T"},
    "setpoint": _depth("depth setpoint"),
    "depth": {**_depth("depth of the drifter"), "standard_name": "depth"},
    "velocity": {"units": "m s-1", "long_name": "vertical velocity of the drifter",
                 "comment": "positive down"},
    "actuator": _actuator("actuator output"),
    "u_c": _actuator("actuator target held over the sample"),
    "pump_time": {"units": "s", "long_name": "time the pump ran in the sample"},
    "valve_time": {"units": "s", "long_name": "time the valve was open in the sample"},
    "travel": _actuator("actuator path length in the sample"),
    "switches": _count("pump-valve reversals in the sample"),
    "starts": _count("devices started in the sample"),
    "mode": _count("last device active in the sample: +1 valve, -1 pump, 0 none"),
    "solver_failures": _count("failed solves of the controller's step in the sample"),
    "depth_reading": _depth("depth read by the pressure sensor"),
    "actuator_reading": _actuator("actuator setting read by the flow sensor"),
    "est_depth": _depth("estimated depth"),
    "est_velocity": {"units": "m s-1", "long_name": "estimated vertical velocity",
                     "comment": "positive down"},
    "est_actuator": _actuator("estimated actuator output from the neutral point"),
    "est_neutral": _actuator("estimated neutral actuator setting"),
    "water_velocity": {"units": "m s-1", "long_name": "vertical velocity of the water at the drifter",
                       "comment": "positive down"},
    "heave": {"units": "m", "long_name": "vertical displacement of the water from rest at the drifter",
              "comment": "positive down"},
    "water_density": {"units": "kg m-3", "long_name": "in-situ density of the water at the drifter",
                      "standard_name": "sea_water_density"},
    "pressure_depth": {**_depth("pressure at the drifter as a depth, p / (rho g)"),
                       "comment": "what the pressure sensor reads before its faults"},
}


def series_attrs(name: str) -> dict[str, str]:
    """The CF attributes of the series column ``name``; ``ValueError`` for a column without them."""
    try:
        return dict(SERIES_ATTRS[name])
    except KeyError:
        raise ValueError(f"series column {name!r} has no CF attributes: add its units and long name "
                         "to drifter.cf.SERIES_ATTRS") from None


def _split(series: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if TIME not in series:
        raise ValueError(f"a result's series need the time column {TIME!r}")
    return series[TIME], {k: v for k, v in series.items() if k != TIME}


def to_dataset(series: dict[str, np.ndarray], meta: dict[str, Any]) -> xarray.Dataset:
    """The series as an ``xarray.Dataset`` on the time coordinate ``t``, with CF attributes.

    Every column becomes a variable along ``t`` with the attributes of :data:`SERIES_ATTRS`;
    the global attributes name the conventions, the drifter version and the sample time,
    and hold ``meta`` as JSON (``drifter_meta``).
    """
    import xarray as xr

    t, columns = _split(series)
    data = {k: ("t", np.asarray(v, dtype=float), series_attrs(k)) for k, v in columns.items()}
    attrs = {"Conventions": "CF-1.8", "title": "drifter closed-loop run",
             "source": f"drifter {meta.get('drifter_version', __version__)}",
             _META: json.dumps(jsonable(meta), allow_nan=False)}
    if "dt" in meta:
        attrs["sample_time_s"] = float(meta["dt"])
    coords = {TIME: (TIME, np.asarray(t, dtype=float), series_attrs(TIME))}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def from_dataset(ds: xarray.Dataset) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Series and metadata of a dataset made by :func:`to_dataset` (or opened from its NetCDF file)."""
    series = {TIME: np.asarray(ds[TIME].values, dtype=float)}
    series.update({str(k): np.asarray(v.values, dtype=float) for k, v in ds.data_vars.items()})
    return series, json.loads(ds.attrs.get(_META, "{}"))


def to_dataframe(series: dict[str, np.ndarray], meta: dict[str, Any]) -> pandas.DataFrame:
    """The series as a ``pandas.DataFrame`` indexed by ``t``.

    ``df.attrs`` holds the CF attributes per column (``df.attrs["units"]["depth"] == "m"``,
    likewise ``long_name`` and ``positive``) and the metadata (``df.attrs["meta"]``).
    """
    import pandas as pd

    t, columns = _split(series)
    df = pd.DataFrame({k: np.asarray(v, dtype=float) for k, v in columns.items()},
                      index=pd.Index(np.asarray(t, dtype=float), name=TIME))
    every = {k: series_attrs(k) for k in series}
    for key in ("units", "long_name", "positive"):
        df.attrs[key] = {k: a[key] for k, a in every.items() if key in a}
    df.attrs["meta"] = meta
    return df


def from_dataframe(df: pandas.DataFrame) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Series and metadata of a frame made by :func:`to_dataframe`."""
    series = {TIME: np.asarray(df.index, dtype=float)}
    series.update({str(k): np.asarray(df[k], dtype=float) for k in df.columns})
    return series, dict(df.attrs.get("meta", {}))
