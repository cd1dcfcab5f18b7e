"""The sea a drifter moves in: water motion and stratification.

A :class:`Sea` composes a water motion (:mod:`drifter.sea.water`: internal waves,
turbulence, surface waves, upwelling, and any model of one's own registered with
:func:`~drifter.sea.water.register_water_model`) and a density profile (:mod:`drifter.sea.profile`,
TEOS-10). It enters the plant (:class:`drifter.plant.Plant`, ``sea=``) in two ways:

- **drag on the relative velocity.** The drag acts on the drifter's velocity relative to
  the water, ``v_r = v - w(t, d)``. The water's acceleration ``a(t, d)`` acts on the
  drifter through the pressure gradient that accelerates the water, ``rho (g - a)``, and
  through the added mass; for a drifter close to neutral both are carried by its
  effective mass ``m`` (the params' ``m`` includes the added mass), so in the frame of the
  water the mechanics are those of still water, the net buoyancy scaled by ``1 - a / g``::

      dd/dt   = v_r + w(t, d)
      dv_r/dt = ((k_uF (u - neutral_offset) + F_depth(p) + F_sea(t, d)) (1 - a / g) - k v_r |v_r|) / m

  with ``p = pressure_depth(t, d)``. A neutral passive drifter therefore follows the
  water exactly (a Lagrangian float); the term neglected is ``v_r dw/dz``, the difference
  between the water's acceleration along the drifter's path and along the water's.
- **buoyancy from density.** ``F_sea(t, d) = -(rho(t, d) - rho_ref) g V_hull`` [N,
  positive down], with ``rho(t, d)`` the in-situ density of the water at the drifter,
  heaved by the water's motion (:meth:`drifter.sea.profile.Density.heaved`), and
  ``rho_ref`` the density in which the params' neutral point holds (by default that of
  the surface water at rest). Denser water pushes the drifter up.
- **pressure.** :meth:`Sea.pressure_depth` is the pressure at the drifter as a depth,
  ``p / (rho g)``: the depth itself in hydrostatic water, the wave's pressure field under
  :class:`~drifter.sea.water.SurfaceWaves`. It is what the pressure sensor reads, what
  squeezes the trapped air and the hull (``F_depth``) and what the valve works against.

Depth ``d`` is measured below the free surface, so the surface is at ``d = 0`` whatever the
swell does (under surface waves the free surface heaves over the mean level by
:meth:`~drifter.sea.water.SurfaceWaves.surface`). The surface is a lid for the vertical
velocity: ``w`` is tapered to zero over the top ``surface_layer`` m (``1 - exp(-d /
surface_layer)``), so a floating drifter stays afloat until its own buoyancy sinks it.

The water's random motion (turbulence) is seeded in its model; :meth:`Sea.reseeded` gives
the same sea on a run's stream, so another run's seed draws other water
(:mod:`drifter.seeding`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drifter.sea.profile import PROFILES, Density, Profile, profile_names
from drifter.sea.water import (
    G,
    InternalWaves,
    SurfaceWaves,
    Turbulence,
    Upwelling,
    WaterModel,
    WaterMotion,
    register_water_model,
    water_model_names,
)

__all__ = [
    "PROFILES",
    "Density",
    "InternalWaves",
    "Profile",
    "Sea",
    "SurfaceWaves",
    "Turbulence",
    "Upwelling",
    "WaterModel",
    "WaterMotion",
    "profile_names",
    "register_water_model",
    "water_model_names",
]

_KEYS = ("water", "profile", "reference_density", "surface_layer", "max_depth")


class Sea:
    """Water motion and a density profile (see the module docstring).

    Parameters
    ----------
    water : WaterMotion or sequence of models, optional
        The water's motion (none: still water).
    profile : Profile, str or None
        A profile, the name of one in :data:`PROFILES`, or None (uniform density: no
        buoyancy from the water).
    reference_density : float, optional
        Density [kg/m^3] in which the drifter's params hold (its neutral point); default
        the profile's surface water at rest.
    surface_layer : float
        Depth scale [m] over which the water's vertical velocity vanishes at the surface.
    max_depth : float
        Deepest depth [m] the density is tabulated to.
    """

    def __init__(self, water: WaterMotion | Sequence = (), profile: Profile | str | None = None,
                 reference_density: float | None = None, surface_layer: float = 0.2,
                 max_depth: float = 200.0) -> None:
        self.water = water if isinstance(water, WaterMotion) else WaterMotion(water)
        if isinstance(profile, str):
            if profile not in PROFILES:
                raise ValueError(f"unknown profile {profile!r}; known: {profile_names()}")
            profile = PROFILES[profile]
        self.profile = profile
        if not (math.isfinite(surface_layer) and surface_layer > 0):
            raise ValueError(f"surface_layer must be > 0 m, got {surface_layer!r}")
        self.surface_layer = float(surface_layer)
        self.max_depth = float(max_depth)
        self._density = Density(profile, max_depth) if profile is not None else None
        if reference_density is None:
            reference_density = self._density.in_situ(0.0) if self._density else 1025.0
        if not (math.isfinite(reference_density) and 900.0 < reference_density < 1100.0):
            raise ValueError(f"reference_density must be a water density [kg/m^3], got {reference_density!r}")
        self.reference_density = float(reference_density)
        self._bind()

    def _bind(self) -> None:
        """The water's fields, looked up once (the plant calls them inside its integrator)."""
        self._w, self._eta = self.water.velocity, self.water.heave
        self._pressure, self._acceleration = self.water.pressure_depth, self.water.acceleration

    def reseeded(self, stream: np.random.SeedSequence) -> Sea:
        """The same sea, its random water models on their streams of ``stream``.

        :meth:`WaterMotion.reseeded`: each random model on ``child(stream, name, rank)``,
        its own seed the base. A sea that draws nothing is returned as it is (``self``).
        """
        water = self.water.reseeded(stream)
        if water is self.water:
            return self
        sea = copy.copy(self)  # the profile and its tabulated density are shared
        sea.water = water
        sea._bind()
        return sea

    @property
    def still(self) -> bool:
        """Still water of uniform density: the plant's still-water path applies."""
        return self.water.still and self.profile is None

    def _taper(self, z: float) -> float:
        return -math.expm1(-max(z, 0.0) / self.surface_layer)

    def velocity(self, t: float, z: float) -> float:
        """The water's vertical velocity [m/s, positive down] at time ``t`` [s], depth ``z`` [m]."""
        return self._w(t, z) * self._taper(z)

    def heave(self, t: float, z: float) -> float:
        """The water's vertical displacement from rest [m, positive down]."""
        return self._eta(t, z) * self._taper(z)

    def pressure_depth(self, t: float, z: float) -> float:
        """The pressure at depth ``z`` [m] at time ``t`` [s] as a depth, ``p / (rho g)`` [m].

        What a pressure sensor reads and what the drifter's trapped air, hull and valve
        feel: ``z`` itself in hydrostatic water, the wave's field under surface waves
        (:class:`~drifter.sea.water.SurfaceWaves`).
        """
        return self._pressure(t, z)

    def depth_of_pressure(self, t: float, pressure: float) -> float:
        """The depth [m] below the surface at which the pressure depth is ``pressure`` [m] at ``t`` [s].

        The inverse of :meth:`pressure_depth` in ``z``, found by fixed-point iteration
        (``d p / d z`` is within ``a k`` of 1 under surface waves).
        """
        z = pressure
        for _ in range(100):
            step = pressure - self.pressure_depth(t, z)
            z += step
            if abs(step) <= 1e-13 * (1.0 + abs(z)):
                return max(z, 0.0)
        raise ValueError(f"no depth has the pressure depth {pressure!r} m at t = {t!r} s")

    def acceleration(self, t: float, z: float) -> float:
        """The water's acceleration [m/s^2, positive down] at depth ``z``, in an inertial frame.

        The pressure gradient is ``rho (g - a)``: the drifter's net buoyancy scales by
        ``1 - a / g``. Only models that give one (surface waves) count; no lid applies, the
        free surface itself accelerating.
        """
        return self._acceleration(t, z)

    def density(self, t: float, z: float) -> float:
        """In-situ density [kg/m^3] of the water at depth ``z`` at time ``t``.

        The water there keeps the potential density of its rest depth ``z - heave`` and
        is compressed to its pressure depth.
        """
        if self._density is None:
            return self.reference_density
        heave = self.heave(t, z)
        if self.water.hydrostatic:
            return self._density.heaved(z, heave)
        pressure = self.pressure_depth(t, z)
        return self._density.heaved(pressure, pressure - z + heave)

    def buoyancy_force(self, t: float, z: float, hull_volume: float) -> float:
        """Downward force [N] of the water's density on a hull of ``hull_volume`` [L]."""
        if self._density is None:
            return 0.0
        return -(self.density(t, z) - self.reference_density) * G * 1e-3 * hull_volume

    def isopycnal_depth(self, t: float, potential_density: float) -> float:
        """Depth [m] at time ``t`` of the surface of ``potential_density`` [kg/m^3] (heaved).

        Raises ``ValueError`` without a profile or when the density is not in the column.
        """
        if self._density is None:
            raise ValueError("isopycnal depth: this sea has no density profile")
        rest = self._density.rest_depth(potential_density)
        z = rest
        for _ in range(20):  # z = rest + eta(t, z): a contraction for |d eta / dz| < 1
            z_new = max(rest + self.heave(t, z), 0.0)
            if abs(z_new - z) < 1e-9:
                break
            z = z_new
        return z

    # -- as data ------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The sea as a mapping (the inverse of :meth:`from_mapping`; a custom profile inline)."""
        out: dict[str, Any] = {"water": self.water.to_list(), "surface_layer": self.surface_layer,
                               "reference_density": self.reference_density, "max_depth": self.max_depth}
        if self.profile is not None:
            p = self.profile
            out["profile"] = p.name if PROFILES.get(p.name) == p else {
                "depth": list(p.depth), "temperature": list(p.temperature), "salinity": list(p.salinity),
                "latitude": p.latitude, "longitude": p.longitude, "name": p.name}
        return out

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: Path | None = None) -> Sea:
        """A sea from a mapping (a scenario's ``[sea]`` table).

        Keys: ``water`` (an array of tables, each with ``model`` = ``"internal_waves"``,
        ``"turbulence"``, ``"surface_waves"`` or ``"upwelling"`` and that model's
        options), ``profile`` (a name, a table ``{csv = "cast.csv"}`` or ``{netcdf =
        "cast.nc", ...}`` resolved against ``base``, or inline ``{depth = [...],
        temperature = [...], salinity = [...]}``), ``reference_density``,
        ``surface_layer``, ``max_depth``. An unknown key is a ``ValueError``.
        """
        unknown = sorted(set(values) - set(_KEYS))
        if unknown:
            raise ValueError(f"sea: unknown key(s) {unknown}; known: {list(_KEYS)}")
        profile = values.get("profile")
        if isinstance(profile, Mapping):
            profile = _profile_from_mapping(profile, base)
        return cls(WaterMotion.from_mapping(values.get("water", [])), profile,
                   values.get("reference_density"), values.get("surface_layer", 0.2),
                   values.get("max_depth", 200.0))

    def __repr__(self) -> str:
        name = None if self.profile is None else self.profile.name
        return f"Sea(water={self.water!r}, profile={name!r})"


def _profile_from_mapping(values: Mapping[str, Any], base: Path | None) -> Profile:
    values = dict(values)
    position = {k: float(values.pop(k)) for k in ("latitude", "longitude") if k in values}
    for kind in ("csv", "netcdf"):
        if kind in values:
            path = Path(values.pop(kind))
            path = path if path.is_absolute() or base is None else base / path
            if kind == "csv":
                if values:
                    raise ValueError(f"sea profile: unknown key(s) {sorted(values)} beside 'csv'")
                return Profile.from_csv(path, **position)
            return Profile.from_netcdf(path, **values, **position)
    try:
        return Profile(**values, **position)
    except TypeError as exc:
        raise ValueError(f"sea profile: {exc}; give a name, {{csv = ...}}, {{netcdf = ...}} or "
                         "{depth, temperature, salinity}") from None
