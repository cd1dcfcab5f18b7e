"""Trajectories of a campaign as xarray Datasets in NetCDF files with CF attributes.

One file a committed batch (``DIR/trajectories/part-NNNNNN.nc``, NetCDF-3 through
SciPy: ncdump, Panoply, xarray, MATLAB and Ferret read it). Dimensions ``run`` (the
batch's runs that ended ok) and ``time`` [s since the start of the run]; coordinates
``run_id``, ``controller`` and ``seed`` along ``run``; every series of the run along
``(run, time)`` (:class:`drifter.result.Result`), each with ``units`` and ``long_name``
(:data:`drifter.cf.SERIES_ATTRS`; runs shorter than the batch's longest, or without a
column, are NaN there);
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
from drifter.cf import SERIES_ATTRS
from drifter.io import atomic_path

__all__ = ["dataset", "write_trajectories"]

def dataset(spec: CampaignSpec, rows: Sequence[Mapping[str, Any]],
            series: Mapping[str, Mapping[str, np.ndarray]]) -> xr.Dataset:
    """The series of the runs of ``rows`` found in ``series`` (run_id -> columns) as one Dataset."""
    kept = [row for row in rows if row["run_id"] in series]
    if not kept:
        raise ValueError("no trajectories to write: no run of the batch ended ok")
    runs = [series[row["run_id"]] for row in kept]
    # Scenario runs differ in length and in columns (a sea's): the longest time axis, every
    # column, NaN where a run has none.
    longest = max(runs, key=lambda run: len(run["t"]))
    names = list(dict.fromkeys(name for run in runs for name in run if name != "t"))
    data = {name: (("run", "time"), np.stack([_padded(run.get(name), len(longest["t"])) for run in runs]),
                   SERIES_ATTRS.get(name, {})) for name in names}
    coords = {
        "time": ("time", longest["t"], SERIES_ATTRS["t"]),
        "run_id": ("run", [row["run_id"] for row in kept], {"long_name": "campaign run id"}),
        "controller": ("run", [row["controller"] for row in kept], {"long_name": "controller"}),
        "seed": ("run", np.array([row["seed"] for row in kept], dtype=np.int32),
                 {"long_name": "seed of the run's draws: drifter, sensors' noise, sea"}),
    }
    if spec.scenarios:
        coords["scenario"] = ("run", [row["scenario"] for row in kept],
                              {"long_name": "scenario (empty: a dive to the setpoint)"})
    attrs = {"Conventions": "CF-1.8", "title": "drifter campaign trajectories",
             "source": f"drifter {__version__}, plant {spec.settings.plant!r}",
             "featureType": "trajectory"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _padded(values: np.ndarray | None, n: int) -> np.ndarray:
    out = np.full(n, np.nan)
    if values is not None:
        out[: len(values)] = values
    return out


def write_trajectories(path: str | Path, spec: CampaignSpec, rows: Sequence[Mapping[str, Any]],
                       series: Mapping[str, Mapping[str, np.ndarray]]) -> Path:
    """Write :func:`dataset` to a NetCDF file, atomically; return its path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        dataset(spec, rows, series).to_netcdf(tmp, engine="scipy")
    return path
