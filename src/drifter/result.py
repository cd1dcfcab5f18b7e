"""A closed-loop run as data: its series at the samples, its metadata, its files and its plot."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drifter import cf
from drifter.io import atomic_path, atomic_write, read_toml, write_toml

if TYPE_CHECKING:
    import pandas
    import xarray

__all__ = ["INTERVAL_COLUMNS", "STATE_COLUMNS", "Result", "result_paths"]

# Columns of a saved result: states at every sample, and what happened over the
# interval that starts there (NaN on the final row, which starts no interval).
STATE_COLUMNS = ("t", "setpoint", "depth", "velocity", "actuator")
INTERVAL_COLUMNS = ("u_c", "pump_time", "valve_time", "travel", "switches", "starts", "mode",
                    "solver_failures")


def result_paths(path: str | Path) -> tuple[Path, Path]:
    """The CSV and TOML files of a result saved under ``path``.

    ``path`` names the pair without a suffix; a trailing ``.csv`` or ``.toml`` is
    dropped, any other dot is part of the name (``out/r3.5m`` -> ``out/r3.5m.csv``).
    """
    path = Path(path)
    if path.suffix in (".csv", ".toml"):
        path = path.with_suffix("")
    return path.with_name(path.name + ".csv"), path.with_name(path.name + ".toml")


@dataclass
class Result:
    """A closed-loop run: time series at the samples plus metadata.

    Arrays have length ``N + 1`` (samples ``t_0 .. t_N``), reachable as attributes
    (``result.depth``). Interval quantities describe ``[t_k, t_{k+1})`` and are NaN at
    ``k = N``: ``u_c`` [unit], ``pump_time`` [s], ``valve_time`` [s], ``travel`` [unit],
    ``switches`` (pump/valve reversals), ``starts`` (devices started: a device beginning
    to move while it was stopped or the other one ran), ``mode`` (+1 valve, -1 pump, 0
    idle, the last device active), ``solver_failures`` (failed solves of the controller's step).

    ``meta`` holds the plant (name, parameters), the controller (``name``, ``params``
    and every effective option: ``make_controller(**meta["controller"])`` rebuilds it),
    ``dt``, ``duration``, ``x0``, the failure count and the drifter version.
    """

    series: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["series"][name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def x(self) -> np.ndarray:
        """States, shape (N + 1, 3): depth m, velocity m/s, actuator unit."""
        return np.column_stack([self.depth, self.velocity, self.actuator])

    # -- persistence -------------------------------------------------------------------

    def save(self, path: str | Path) -> list[Path]:
        """Write ``path.csv`` (every series) and ``path.toml`` (the metadata); return both paths.

        Each file is written atomically (:func:`drifter.io.atomic_write`). The state and
        interval columns come first, then the others (readings, estimates, the sea's).
        """
        csv_path, toml_path = result_paths(path)
        first = [c for c in (*STATE_COLUMNS, *INTERVAL_COLUMNS) if c in self.series]
        columns = first + [c for c in self.series if c not in first]
        rows = np.column_stack([self.series[c] for c in columns])
        atomic_write(csv_path, _csv_text(columns, rows))
        write_toml(toml_path, self.meta)
        return [csv_path, toml_path]

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a result written by :meth:`save`."""
        csv_path, toml_path = result_paths(path)
        data = np.genfromtxt(csv_path, delimiter=",", names=True)
        series = {name: np.atleast_1d(np.asarray(data[name], dtype=float)) for name in data.dtype.names}
        meta = read_toml(toml_path) if toml_path.exists() else {}
        return cls(series, meta)

    # -- labelled data: pandas, xarray, NetCDF ----------------------------------------

    def to_pandas(self) -> pandas.DataFrame:
        """The series as a DataFrame indexed by time ``t`` [s]; units and long names in ``df.attrs``.

        See :func:`drifter.cf.to_dataframe` (needs pandas: ``pip install 'drifter[data]'``).

        Examples
        --------
        >>> from drifter import make_controller, simulate
        >>> res = simulate(make_controller("pid"), setpoint=3.0, duration=10)
        >>> df = res.to_pandas()
        >>> df.index.name, df.attrs["units"]["depth"], df.attrs["positive"]["depth"]
        ('t', 'm', 'down')
        """
        return cf.to_dataframe(self.series, self.meta)

    @classmethod
    def from_pandas(cls, df: pandas.DataFrame) -> Result:
        """The run of a DataFrame made by :meth:`to_pandas`."""
        return cls(*cf.from_dataframe(df))

    def to_xarray(self) -> xarray.Dataset:
        """The series as an ``xarray.Dataset`` on the coordinate ``t`` with CF attributes.

        Units, long names and ``positive = "down"`` on the depths come from
        :data:`drifter.cf.SERIES_ATTRS`; the metadata is the JSON attribute ``drifter_meta``
        (needs xarray: ``pip install 'drifter[data]'``).

        Examples
        --------
        >>> from drifter import make_controller, simulate
        >>> ds = simulate(make_controller("pid"), setpoint=3.0, duration=10).to_xarray()
        >>> ds.depth.attrs["units"], ds.depth.attrs["positive"], ds.velocity.attrs["units"]
        ('m', 'down', 'm s-1')
        >>> ds.sizes["t"]
        11
        """
        return cf.to_dataset(self.series, self.meta)

    @classmethod
    def from_xarray(cls, ds: xarray.Dataset) -> Result:
        """The run of a Dataset made by :meth:`to_xarray`, or of its NetCDF file opened by xarray."""
        return cls(*cf.from_dataset(ds))

    def to_netcdf(self, path: str | Path) -> Path:
        """Write :meth:`to_xarray` to the NetCDF file ``path`` (atomically); return ``path``.

        The file opens in any NetCDF reader with its units (``xarray.open_dataset(path)``);
        :meth:`from_xarray` of the opened dataset gives this run back.
        """
        path = Path(path)
        with atomic_path(path) as tmp:
            self.to_xarray().to_netcdf(tmp)
        return path

    # -- plotting ----------------------------------------------------------------------

    def plot(self, ax: Any = None, label: str | None = None) -> Any:
        """Plot depth and setpoint; with a sequence of 3 axes also actuator and activity.

        Returns the axes used.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
        axes = list(np.atleast_1d(ax))
        label = label or self.meta.get("controller", {}).get("name", "depth")
        axes[0].plot(self.t, self.depth, label=label)
        axes[0].step(self.t, self.setpoint, "k--", where="post", lw=0.8, label="setpoint")
        axes[0].set_ylabel("depth [m]")
        if not axes[0].yaxis_inverted():
            axes[0].invert_yaxis()
        axes[0].legend(loc="best", fontsize="small")
        if len(axes) > 1:
            axes[1].plot(self.t, self.actuator, label="actuator u")
            axes[1].step(self.t, self.u_c, where="post", lw=0.8, label="target u_c")
            axes[1].set_ylabel("actuator [unit]")
            axes[1].legend(loc="best", fontsize="small")
        if len(axes) > 2:
            dt = np.diff(self.t, append=np.nan)
            axes[2].step(self.t, self.valve_time / dt, where="post", label="valve open")
            axes[2].step(self.t, -self.pump_time / dt, where="post", label="pump on (neg.)")
            axes[2].set_ylabel("duty per sample")
            axes[2].set_ylim(-1.1, 1.1)
            axes[2].legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("time [s]")
        return ax


def _csv_text(columns: Sequence[str], rows: np.ndarray) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([[repr(float(v)) for v in row] for row in rows])
    return buffer.getvalue()
