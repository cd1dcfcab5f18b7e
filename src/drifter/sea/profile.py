"""Stratification: a seawater profile and its density by TEOS-10.

A :class:`Profile` gives the water's temperature [deg C, in situ, ITS-90] and practical
salinity [PSS-78] by depth [m]. Its density comes from TEOS-10 through the ``gsw``
package: absolute salinity ``SA = gsw.SA_from_SP(SP, p, lon, lat)``, conservative
temperature ``CT = gsw.CT_from_t(SA, t, p)``, in-situ density ``gsw.rho(SA, CT, p)``
with the sea pressure ``p = gsw.p_from_z(-z, lat)`` [dbar]. The in-situ density grows
with depth through the water's compressibility (about 0.0045 kg/m^3 per m) as well as
through the stratification, so a rigid drifter gains buoyancy with depth.

:class:`Density` tabulates it once on a fine grid and evaluates it on plain floats, and
also tabulates the potential density (referred to the surface), which is what moves
with the water: water heaved by ``eta`` from its rest depth ``z - eta`` keeps its
potential density and takes the compression of its new depth.

Named profiles (:data:`PROFILES`, shapes typical of each water, assumptions to replace
by a measured cast): ``"uniform"`` (15 deg C, 35), ``"fresh-lake"`` (a summer lake:
22 deg C over a thermocline at 5-10 m to 6 deg C, 0.2), ``"coastal-summer"`` (18 deg C,
32 over a sharp thermocline at 6-12 m to 10 deg C, 33.5), ``"open-ocean"`` (a 5 m mixed
layer at 20 deg C, 36.0, then a gentle gradient to 12 deg C, 35.6 at 150 m: a buoyancy
frequency of about 0.011 rad/s at 10 m, a buoyancy period of about 10 min). A user's own cast is
read by :meth:`Profile.from_csv` or :meth:`Profile.from_netcdf`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drifter.physics import G

__all__ = ["PROFILES", "Density", "Profile", "profile_names"]

_CSV_COLUMNS = ("depth_m", "temperature_c", "salinity_psu")


@dataclass(frozen=True)
class Profile:
    """A water column's temperature and salinity by depth.

    Attributes
    ----------
    depth : tuple of float
        Depths [m], strictly increasing from the first (at or near the surface).
    temperature : tuple of float
        In-situ temperature [deg C] at those depths.
    salinity : tuple of float
        Practical salinity [PSS-78] at those depths.
    latitude, longitude : float
        Position [deg] (TEOS-10's salinity anomaly and gravity depend on it).
    name : str
        A label.

    Between the depths the profile is linear; above the first and below the last it is
    constant.
    """

    depth: tuple[float, ...]
    temperature: tuple[float, ...]
    salinity: tuple[float, ...]
    latitude: float = 45.0
    longitude: float = 0.0
    name: str = "custom"

    def __post_init__(self) -> None:
        for key in ("depth", "temperature", "salinity"):
            object.__setattr__(self, key, tuple(float(v) for v in getattr(self, key)))
        z, t, s = (np.array(getattr(self, k)) for k in ("depth", "temperature", "salinity"))
        if not (len(z) == len(t) == len(s) >= 1):
            raise ValueError(f"profile {self.name!r}: depth, temperature and salinity need the same "
                             f"length >= 1, got {len(z)}, {len(t)}, {len(s)}")
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(t)) and np.all(np.isfinite(s))):
            raise ValueError(f"profile {self.name!r}: every value must be finite")
        if z[0] < 0 or np.any(np.diff(z) <= 0):
            raise ValueError(f"profile {self.name!r}: depths must be >= 0 and strictly increasing")
        if np.any(s < 0) or np.any(s > 42) or np.any(t < -2.5) or np.any(t > 40):
            raise ValueError(f"profile {self.name!r}: salinity must be in [0, 42] and temperature in "
                             "[-2.5, 40] deg C (TEOS-10's range for natural waters)")
        if not (-90 <= self.latitude <= 90 and -360 <= self.longitude <= 360):
            raise ValueError(f"profile {self.name!r}: latitude/longitude out of range")

    def at(self, z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Temperature [deg C] and practical salinity at depths ``z`` [m]."""
        return np.interp(z, self.depth, self.temperature), np.interp(z, self.depth, self.salinity)

    def density(self, z: np.ndarray | float, potential: bool = False) -> np.ndarray:
        """In-situ density [kg/m^3] at depths ``z`` [m] (TEOS-10); potential (surface) with ``potential``."""
        import gsw

        z = np.asarray(z, dtype=float)
        temp, sp = self.at(z)
        p = gsw.p_from_z(-z, self.latitude)
        sa = gsw.SA_from_SP(sp, p, self.longitude, self.latitude)
        ct = gsw.CT_from_t(sa, temp, p)
        return np.asarray(gsw.rho(sa, ct, 0.0 if potential else p))

    def buoyancy_frequency(self, z: np.ndarray | float) -> np.ndarray:
        """Buoyancy frequency N [rad/s] at depths ``z`` (from the potential density's gradient)."""
        z = np.asarray(z, dtype=float)
        lo, hi = np.maximum(z - 0.5, 0.0), z + 0.5
        drho = self.density(hi, potential=True) - self.density(lo, potential=True)
        return np.sqrt(np.maximum(G * drho / (hi - lo) / self.density(z), 0.0))

    @classmethod
    def from_csv(cls, path: str | Path, latitude: float = 45.0, longitude: float = 0.0) -> Profile:
        """A cast from a CSV with columns ``depth_m, temperature_c, salinity_psu`` (a header row)."""
        path = Path(path)
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in _CSV_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ValueError(f"{path}: missing column(s) {missing}; a profile CSV has "
                                 f"{list(_CSV_COLUMNS)}")
            try:
                rows = [[float(row[c]) for c in _CSV_COLUMNS] for row in reader]
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}: a value is not a number ({exc})") from None
        if not rows:
            raise ValueError(f"{path}: no rows")
        z, t, s = zip(*rows, strict=True)
        return cls(z, t, s, latitude, longitude, name=path.stem)

    @classmethod
    def from_netcdf(cls, path: str | Path, depth: str = "depth", temperature: str = "temperature",
                    salinity: str = "salinity", latitude: float | None = None,
                    longitude: float | None = None) -> Profile:
        """A cast from a NetCDF file through xarray (variables named by the arguments).

        The depth may be a coordinate or a variable [m, positive down]; latitude and
        longitude default to the file's ``latitude``/``longitude`` (or ``lat``/``lon``)
        variables or attributes, else 45 and 0. Needs ``xarray`` and a NetCDF engine.
        """
        try:
            import xarray as xr
        except ImportError as exc:
            raise ValueError("reading a NetCDF profile needs xarray and netCDF4 (pip install xarray "
                             "netCDF4)") from exc
        with xr.open_dataset(path) as ds:
            try:
                z, t, s = (np.asarray(ds[name].values, dtype=float).ravel()
                           for name in (depth, temperature, salinity))
            except KeyError as exc:
                raise ValueError(f"{path}: no variable {exc}; found {sorted(ds.variables)}") from None
            lat = latitude if latitude is not None else _position(ds, ("latitude", "lat"), 45.0)
            lon = longitude if longitude is not None else _position(ds, ("longitude", "lon"), 0.0)
        order = np.argsort(z)
        keep = np.isfinite(z[order]) & np.isfinite(t[order]) & np.isfinite(s[order])
        return cls(z[order][keep], t[order][keep], s[order][keep], lat, lon, name=Path(path).stem)


def _position(ds: object, names: Sequence[str], default: float) -> float:
    for name in names:
        if name in ds.variables:
            return float(np.asarray(ds[name].values).ravel()[0])
        if name in ds.attrs:
            return float(ds.attrs[name])
    return default


PROFILES: dict[str, Profile] = {
    "uniform": Profile((0.0,), (15.0,), (35.0,), name="uniform"),
    "fresh-lake": Profile((0.0, 5.0, 10.0, 20.0, 200.0), (22.0, 22.0, 8.0, 6.0, 5.0),
                          (0.2, 0.2, 0.2, 0.2, 0.2), name="fresh-lake"),
    "coastal-summer": Profile((0.0, 6.0, 12.0, 40.0, 200.0), (18.0, 17.5, 10.5, 9.5, 8.5),
                              (32.0, 32.1, 33.4, 33.7, 34.0), name="coastal-summer"),
    "open-ocean": Profile((0.0, 5.0, 150.0, 1000.0), (20.0, 20.0, 12.0, 5.0),
                          (36.0, 36.0, 35.6, 34.6), name="open-ocean"),
}


def profile_names() -> list[str]:
    """Names of the built-in profiles."""
    return list(PROFILES)


@dataclass(frozen=True)
class Density:
    """A profile's densities tabulated for fast evaluation on plain floats.

    Parameters
    ----------
    profile : Profile
    max_depth : float
        Deepest tabulated depth [m]; deeper queries extrapolate the last gradient.
    step : float
        Grid step [m].
    """

    profile: Profile
    max_depth: float = 200.0
    step: float = 0.05
    _tables: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (self.max_depth > 0 and self.step > 0):
            raise ValueError("Density: max_depth and step must be > 0")
        n = int(math.ceil(self.max_depth / self.step)) + 1
        z = np.arange(n) * self.step
        tables = (self.profile.density(z).tolist(), self.profile.density(z, potential=True).tolist())
        object.__setattr__(self, "_tables", tables)

    def _lookup(self, table: list, z: float) -> float:
        s = max(z, 0.0) / self.step
        i = min(int(s), len(table) - 2)
        return table[i] + (s - i) * (table[i + 1] - table[i])

    def in_situ(self, z: float) -> float:
        """In-situ density [kg/m^3] of the water at rest at depth ``z`` [m]."""
        return self._lookup(self._tables[0], z)

    def potential(self, z: float) -> float:
        """Potential density [kg/m^3] (referred to the surface) at rest depth ``z`` [m]."""
        return self._lookup(self._tables[1], z)

    def rest_depth(self, potential: float) -> float:
        """Shallowest rest depth [m] with the potential density ``potential`` [kg/m^3].

        Raises ``ValueError`` when the column does not hold that density.
        """
        table = np.asarray(self._tables[1])
        above = np.nonzero(table >= potential)[0]
        if not (table[0] <= potential <= table.max()) or above.size == 0:
            raise ValueError(f"potential density {potential:.3f} kg/m^3 is not in the column "
                             f"({table[0]:.3f} to {table.max():.3f} kg/m^3 down to {self.max_depth:g} m)")
        i = int(above[0])
        if i == 0:
            return 0.0
        lo, hi = table[i - 1], table[i]
        return float((i - 1 + (potential - lo) / (hi - lo)) * self.step)

    def heaved(self, z: float, eta: float) -> float:
        """In-situ density [kg/m^3] at depth ``z`` of water heaved by ``eta`` [m] from ``z - eta``."""
        table_in, table_pot = self._tables
        return self._lookup(table_in, z) + self._lookup(table_pot, z - eta) - self._lookup(table_pot, z)
