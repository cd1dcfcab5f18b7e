"""Trajectories of a campaign as xarray Datasets in NetCDF files with CF attributes.

One file a committed batch (``DIR/trajectories/part-NNNNNN.nc``, NetCDF-3 through
SciPy: ncdump, Panoply, xarray, MATLAB and Ferret read it). Dimensions ``run`` (the
batch's runs that ended ok) and ``time`` [s since the start of the run]; coordinates
``run_id``, ``controller`` and ``seed`` along ``run``; every series of the run along
``(run, time)`` (:class:`drifter.result.Result`), each with ``units`` and ``long_name``;
depths carry ``positive = "down"``. Open them all at once with
``xarray.open_mfdataset("DIR/trajectories/*.nc", combine="nested", concat_dim="run")``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from drifter._version import __version__
from drifter.campaign.spec import CampaignSpec
from drifter.io import atomic_path

__all__ = ["ATTRIBUTES", "dataset", "write_trajectories"]

_DOWN = {"positive": "down"}
# Series name -> its CF attributes. Actuator quantities are in the bladder's own units,
# dimensionless ("1"), positive sinking.
ATTRIBUTES: dict[str, dict[str, str]] = {
    "setpoint": {"units": "m", "long_name": "depth setpoint", **_DOWN},
    "depth": {"units": "m", "long_name": "depth", "standard_name": "depth", **_DOWN},
    "velocity": {"units": "m s-1", "long_name": "vertical velocity, positive down"},
    "actuator": {"units": "1", "long_name": "actuator setting (bladder units, positive sinks)"},
    "u_c": {"units": "1", "long_name": "actuator target held over the sample interval"},
    "pump_time": {"units": "s", "long_name": "pump running time in the sample interval"},
    "valve_time": {"units": "s", "long_name": "valve open time in the sample interval"},
    "travel": {"units": "1", "long_name": "actuator path length in the sample interval"},
    "switches": {"units": "1", "long_name": "pump/valve reversals in the sample interval"},
    "starts": {"units": "1", "long_name": "device starts in the sample interval"},
    "mode": {"units": "1", "long_name": "last active device in the sample interval",
             "flag_values": "-1 0 1", "flag_meanings": "pump idle valve"},
    "solver_failures": {"units": "1", "long_name": "failed controller solves in the sample interval"},
    "depth_reading": {"units": "m", "long_name": "depth read by the pressure sensor", **_DOWN},
    "actuator_reading": {"units": "1", "long_name": "actuator setting read by the flow sensor"},
    "est_depth": {"units": "m", "long_name": "estimated depth", **_DOWN},
    "est_velocity": {"units": "m s-1", "long_name": "estimated vertical velocity, positive down"},
    "est_actuator": {"units": "1", "long_name": "estimated net actuator setting"},
    "est_neutral": {"units": "1", "long_name": "estimated neutral actuator setting"},
}


def dataset(spec: CampaignSpec, rows: Sequence[Mapping[str, Any]],
            series: Mapping[str, Mapping[str, np.ndarray]]) -> xr.Dataset:
    """The series of the runs of ``rows`` found in ``series`` (run_id -> columns) as one Dataset."""
    kept = [row for row in rows if row["run_id"] in series]
    if not kept:
        raise ValueError("no trajectories to write: no run of the batch ended ok")
    first = series[kept[0]["run_id"]]
    names = [name for name in first if name != "t"]
    data = {name: (("run", "time"), np.stack([series[row["run_id"]][name] for row in kept]),
                   ATTRIBUTES.get(name, {})) for name in names}
    coords = {
        "time": ("time", first["t"], {"units": "s", "long_name": "time since the start of the run",
                                      "axis": "T"}),
        "run_id": ("run", [row["run_id"] for row in kept], {"long_name": "campaign run id"}),
        "controller": ("run", [row["controller"] for row in kept], {"long_name": "controller"}),
        "seed": ("run", np.array([row["seed"] for row in kept], dtype=np.int32),
                 {"long_name": "seed of the drifter's draws and its sensors' noise"}),
    }
    attrs = {"Conventions": "CF-1.8", "title": "drifter campaign trajectories",
             "source": f"drifter {__version__}, plant {spec.settings.plant!r}",
             "featureType": "trajectory"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def write_trajectories(path: str | Path, spec: CampaignSpec, rows: Sequence[Mapping[str, Any]],
                       series: Mapping[str, Mapping[str, np.ndarray]]) -> Path:
    """Write :func:`dataset` to a NetCDF file, atomically; return its path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        dataset(spec, rows, series).to_netcdf(tmp, engine="scipy")
    return path
