"""Water motion: vertical velocity fields ``w(t, z)`` the drifter moves in.

Every model gives the water's vertical velocity ``velocity(t, z)`` [m/s, positive down,
like the drifter's] and its vertical displacement from rest ``heave(t, z)`` [m, positive
down] at time ``t`` [s] and depth ``z`` [m]; the heave moves the density surfaces of a
stratified sea (:mod:`drifter.sea.profile`). Models compose by summation
(:class:`WaterMotion`). They enter the drifter's dynamics through the drag, which acts on
the velocity relative to the water (see :mod:`drifter.sea`).

Two more fields are optional, and a model without them leaves them at their still-water
values to the order considered: ``pressure_depth(t, z)``, the pressure ``p / (rho g)``
[m] at depth ``z`` (default ``z``: hydrostatic), and ``acceleration(t, z)``, the water's
own acceleration [m/s^2, positive down] in an inertial frame (default 0), which scales
the drifter's net buoyancy by ``1 - acceleration / g``. Internal waves and turbulence are
hydrostatic to that order: an internal wave's pressure perturbation is a density
anomaly's, of order ``(drho / rho) zeta`` for a heave ``zeta``; turbulence's is ``w^2 /
(2 g)``; their accelerations are ``a omega^2`` against ``g``.

Models (each a frozen dataclass, random ones seeded and reproducible; a run's seed reseeds
them on the run's streams of the sea, :meth:`WaterMotion.reseeded`, :mod:`drifter.seeding`):

- :class:`InternalWaves`: a heave mode ``a sin(2 pi t / T + phase) s(z)``, with
  ``s(z) = 1`` or, with ``decay`` set, ``s(z) = 1 - exp(-z / decay)`` (zero at the
  surface, where a rigid lid holds the water still). Periods from the buoyancy period
  (minutes) to tidal; amplitudes of metres.
- :class:`Turbulence`: mixed-layer turbulence as an Ornstein-Uhlenbeck vertical velocity
  of standard deviation ``std`` and correlation time ``correlation``, uniform over the
  mixed layer (large eddies span it) and fading below ``mixed_layer``.
- :class:`SurfaceWaves`: a deep-water wave, in the frame of the moving free surface (depth
  is measured below it and the surface stays at depth 0): the water whose rest depth is
  ``z0`` moves by ``a (exp(-k z0) - 1) sin(omega t + phase)`` relative to the surface,
  ``k = omega^2 / g``. A parcel at the surface rides it; a deep one stays put while the
  surface heaves over it by ``a``. Its pressure field is the one model here that is not
  hydrostatic in the drifter's depth: see :attr:`WaterMotion.pressure_depth`.
- :class:`Upwelling`: a steady vertical velocity (negative: upwelling).

Evaluation is on plain floats (``math``): the plant calls these inside its integrator.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from drifter.options import OptionSet
from drifter.physics import G
from drifter.registry import Registry
from drifter.seeding import generator, reseed_each

__all__ = ["G", "MAX_STEEPNESS", "REGISTRY", "InternalWaves", "SurfaceWaves", "Turbulence", "Upwelling",
           "WaterModel", "WaterMotion", "register_water_model", "water_model_names"]

# The steepest deep-water wave (amplitude x wavenumber) before it breaks; the particle map of
# SurfaceWaves stays one-to-one up to a k = 1, so this bound leaves it well inside.
MAX_STEEPNESS = 0.44
# Newton steps for a surface wave's rest depth: quadratic from a first-order start, 4 at most
# up to the breaking steepness; 8 is a bound, not a need.
_NEWTON_STEPS = 8


class WaterModel(OptionSet, ABC):
    """Base of every water motion model: a frozen dataclass of its options and its fields.

    A model of one's own subclasses it as a frozen dataclass, its options the fields (each
    with its default; checks in :meth:`~drifter.options.OptionSet.validate`), defines
    :meth:`velocity` (and, where it moves density surfaces, :meth:`heave`), and is
    registered by name (:func:`register_water_model`) so that a scenario's or a sea's
    mapping names it (``water = [{ model = "seiche", period = 3600.0 }]``). Optional:
    ``pressure_depth(t, z)`` and ``acceleration(t, z)`` (see the module docstring), and
    ``reseeded(stream)`` for a random model (:mod:`drifter.seeding`). A model must be
    defined at a module's top level: a campaign pickles its sea to worker processes.

    The pilot's estimators carry none of a user's models: the EKF's ``water`` option
    models turbulence and internal waves (:data:`drifter.estimators.ekf.WATER_OPTIONS`)
    and sees any other water as a disturbance.
    """

    kind: ClassVar[str] = "water model"

    @abstractmethod
    def velocity(self, t: float, z: float) -> float:
        """The water's vertical velocity [m/s, positive down] at time ``t`` [s] and depth ``z`` [m]."""

    def heave(self, t: float, z: float) -> float:
        """The water's vertical displacement from rest [m, positive down] at ``(t, z)``; default 0.

        The displacement of the density surfaces: a model that moves none (a steady flow
        balanced by mixing, turbulence) leaves it at 0.
        """
        return 0.0


@dataclass(frozen=True)
class InternalWaves(WaterModel):
    """One internal-wave heave mode.

    Attributes
    ----------
    amplitude : float
        Heave amplitude [m].
    period : float
        Period [s].
    phase : float
        Phase at ``t = 0`` [rad].
    decay : float or None
        Depth scale [m] of the heave's growth from zero at the surface, ``1 - exp(-z /
        decay)``; ``None``: the same heave at every depth.
    """

    amplitude: float = 3.0
    period: float = 600.0
    phase: float = 0.0
    decay: float | None = None

    def validate(self) -> None:
        self.check_positive("amplitude", allow_zero=True)
        self.check_positive("period")
        if self.decay is not None:
            self.check_positive("decay")

    def _shape(self, z: float) -> float:
        return 1.0 if self.decay is None else -math.expm1(-max(z, 0.0) / self.decay)

    def heave(self, t: float, z: float) -> float:
        return self.amplitude * math.sin(2.0 * math.pi * t / self.period + self.phase) * self._shape(z)

    def velocity(self, t: float, z: float) -> float:
        omega = 2.0 * math.pi / self.period
        return self.amplitude * omega * math.cos(omega * t + self.phase) * self._shape(z)


@dataclass(frozen=True)
class SurfaceWaves(WaterModel):
    """A deep-water surface wave, below the moving free surface, with its pressure field.

    The water's particles are labelled by their rest depth ``z0`` [m] below the mean
    level. A particle's depth below the mean level is ``z0 + a exp(-k z0) sin(omega t +
    phase)`` (positive down; ``k = omega^2 / g``), the free surface being the particle
    ``z0 = 0``. Depth ``z`` here is measured below the free surface, where the drifter's
    depth is measured, so the surface stays at ``z = 0``::

        z = z0 + a (exp(-k z0) - 1) sin(omega t + phase)

    and the water at ``z`` moves at ``a omega (exp(-k z0) - 1) cos(omega t + phase)``.
    Its pressure depth ``p / (rho g)`` is ``z0``, the rest depth of the water there: to
    first order in ``a k`` this is linear theory's ``p = rho g (z' + eta exp(-k z'))``
    (``z'`` below the mean level, ``eta`` the surface's elevation), and it is exactly
    constant along the water's paths, so the model adds no pressure signal of its own
    to a drifter that follows the water.

    Attributes
    ----------
    amplitude : float
        Amplitude at the surface [m] (half the wave height).
    period : float
        Period [s]; the wavenumber is ``omega^2 / g`` (deep water).
    phase : float
        Phase at ``t = 0`` [rad].
    """

    amplitude: float = 0.5
    period: float = 8.0
    phase: float = 0.0

    def validate(self) -> None:
        self.check_positive("amplitude", allow_zero=True)
        self.check_positive("period")
        steepness = self.amplitude * self.wavenumber
        if steepness > MAX_STEEPNESS:
            raise ValueError(f"surface waves: amplitude x wavenumber is {steepness:.3g}, steeper than "
                             f"the steepest deep-water wave (a k = {MAX_STEEPNESS}): it breaks")
        object.__setattr__(self, "_last", [math.nan, math.nan, 0.0])  # (t, z) -> z0: not an option

    @property
    def wavenumber(self) -> float:
        """``k = omega^2 / g`` [1/m]."""
        return (2.0 * math.pi / self.period) ** 2 / G

    @property
    def omega(self) -> float:
        """Angular frequency ``2 pi / period`` [rad/s]."""
        return 2.0 * math.pi / self.period

    def rest_depth(self, t: float, z: float) -> float:
        """Rest depth ``z0`` [m] below the mean level of the water at depth ``z`` [m] below the surface.

        Solves ``z0 + A (exp(-k z0) - 1) = z`` (``A = a sin(omega t + phase)``) by Newton's
        method from its first-order solution; the map is increasing for ``a k < 1``, so
        ``z0 >= 0`` for ``z >= 0``. Above the surface (``z < 0``) the water is ``z`` itself.
        """
        last = self._last
        if t == last[0] and z == last[1]:
            return last[2]  # the plant asks velocity, force and valve at one (t, z) in turn
        if z <= 0.0:
            z0 = z
        else:
            k, lift = self.wavenumber, self.amplitude * math.sin(self.omega * t + self.phase)
            z0 = z - lift * math.expm1(-k * z)
            for _ in range(_NEWTON_STEPS):
                decay = math.exp(-k * z0)
                step = (z0 + lift * (decay - 1.0) - z) / (1.0 - lift * k * decay)
                z0 -= step
                if abs(step) <= 1e-15 * (1.0 + z0):
                    break
        last[:] = (t, z, z0)
        return z0

    def pressure_depth(self, t: float, z: float) -> float:
        """Pressure depth ``p / (rho g)`` [m] at depth ``z`` [m] below the surface: the rest depth there."""
        return self.rest_depth(t, z)

    def _below(self, t: float, z: float) -> float:
        """``exp(-k z0) - 1``: the orbital motion of the water at ``z`` less the surface's."""
        return math.expm1(-self.wavenumber * max(self.rest_depth(t, z), 0.0))

    def heave(self, t: float, z: float) -> float:
        return self.amplitude * self._below(t, z) * math.sin(self.omega * t + self.phase)

    def velocity(self, t: float, z: float) -> float:
        return self.amplitude * self.omega * self._below(t, z) * math.cos(self.omega * t + self.phase)

    def acceleration(self, t: float, z: float) -> float:
        """The water's acceleration [m/s^2, positive down] at ``z``, in the mean level's (inertial) frame.

        ``-a omega^2 exp(-k z0) sin(omega t + phase)``: the orbit's, not the surface's frame.
        """
        decay = math.exp(-self.wavenumber * max(self.rest_depth(t, z), 0.0))
        return -self.amplitude * self.omega ** 2 * decay * math.sin(self.omega * t + self.phase)

    def surface(self, t: float) -> float:
        """Depth [m, positive down] of the free surface below the mean level: ``a sin(omega t + phase)``."""
        return self.amplitude * math.sin(self.omega * t + self.phase)


@dataclass(frozen=True)
class Upwelling(WaterModel):
    """A steady vertical velocity ``w`` [m/s, positive down: downwelling; negative: upwelling].

    The density surfaces stay in place (the flow is balanced by mixing): no heave.
    """

    w: float = -1e-4

    def validate(self) -> None:
        if not math.isfinite(self.w):
            raise ValueError(f"upwelling: w must be finite, got {self.w!r}")

    def heave(self, t: float, z: float) -> float:
        return 0.0

    def velocity(self, t: float, z: float) -> float:
        return self.w


# Knots of the Ornstein-Uhlenbeck process generated at once, and how many blocks are kept:
# a forward-running simulation holds a few kB whatever its length.
_BLOCK = 4096


@dataclass(frozen=True)
class Turbulence(WaterModel):
    """Mixed-layer turbulence: an Ornstein-Uhlenbeck vertical velocity.

    ``w`` is drawn exactly on knots ``step`` s apart, ``w_{k+1} = phi w_k + std sqrt(1 -
    phi^2) xi_k`` with ``phi = exp(-step / correlation)`` and ``xi_k`` standard normal
    (the stationary process: ``w_0`` is drawn from ``N(0, std^2)``), and interpolated
    linearly between knots. Its variance is ``std^2`` and its autocorrelation
    ``exp(-|tau| / correlation)``. Below ``mixed_layer`` it fades as a logistic of width
    ``fade`` m; with ``mixed_layer`` None it is the same at every depth. No heave:
    turbulence mixes the layer rather than moving density surfaces.

    The knots are drawn from ``default_rng(seed)``, or, reseeded on a run's stream
    (:meth:`reseeded`), from ``default_rng(child(stream, seed))``
    (:func:`drifter.seeding.generator`).

    Attributes
    ----------
    std : float
        Standard deviation of the vertical velocity [m/s].
    correlation : float
        Correlation time [s].
    seed : int
        Seed of the realization (its base on a run's stream).
    step : float
        Knot spacing [s] (well below ``correlation``).
    mixed_layer : float or None
        Depth of the mixed layer [m].
    fade : float
        Width [m] of the fade below the mixed layer.
    """

    std: float = 0.02
    correlation: float = 120.0
    seed: int = 0
    step: float = 1.0
    mixed_layer: float | None = None
    fade: float = 2.0

    def validate(self) -> None:
        self.check_positive("std", allow_zero=True)
        self.check_positive("correlation", "step", "fade")
        self.check_time_step("step")  # knots closer than that make a run's work unbounded
        if self.mixed_layer is not None:
            self.check_positive("mixed_layer")
        object.__setattr__(self, "_cache", {})  # the generated knots: not an option
        object.__setattr__(self, "_stream", None)  # a run's stream (reseeded): not an option

    def reseeded(self, stream: np.random.SeedSequence | None) -> Turbulence:
        """The same turbulence drawing its knots from a run's ``stream`` (``seed`` as its base).

        ``None``: the seed's own realization again. See :mod:`drifter.seeding`.
        """
        new = dataclasses.replace(self)
        object.__setattr__(new, "_stream", stream)
        return new

    def _block(self, b: int) -> list[float]:
        """Knots ``b * _BLOCK`` to ``(b + 1) * _BLOCK`` (inclusive): generated in order from the seed."""
        cache = self._cache
        if b in cache:
            return cache[b]
        start, last = cache.get("next", (0, None))
        if b < start:  # asked back in time: regenerate from the start, as deterministic
            cache.clear()
            start, last = 0, None
        rng = cache.get("rng") if start else generator(self.seed, self._stream)
        phi = math.exp(-self.step / self.correlation)
        scale = self.std * math.sqrt(1.0 - phi * phi)
        for k in range(start, b + 1):
            noise = (scale * rng.standard_normal(_BLOCK)).tolist()
            value = self.std * rng.standard_normal() if last is None else last
            knots = [value]
            for xi in noise:  # the AR(1) recursion: a few ms a block, an hour of knots
                value = phi * value + xi
                knots.append(value)
            last = value
            cache[k] = knots
            cache.pop(k - 2, None)
        cache["rng"], cache["next"] = rng, (b + 1, last)
        return cache[b]

    def _shape(self, z: float) -> float:
        if self.mixed_layer is None:
            return 1.0
        x = (z - self.mixed_layer) / self.fade
        return 0.0 if x > 700.0 else 1.0 / (1.0 + math.exp(x))

    def velocity(self, t: float, z: float) -> float:
        if t < 0.0:
            raise ValueError(f"turbulence: time must be >= 0, got {t!r}")
        s = t / self.step
        k = int(s)
        b, i = divmod(k, _BLOCK)
        knots = self._block(b)
        frac = s - k
        return (knots[i] + frac * (knots[i + 1] - knots[i])) * self._shape(z)

    def heave(self, t: float, z: float) -> float:
        return 0.0


# The water models by name, as a scenario's or a sea's mapping names them.
REGISTRY: Registry[type[WaterModel]] = Registry("water model")
REGISTRY.register("internal_waves", InternalWaves)
REGISTRY.register("turbulence", Turbulence)
REGISTRY.register("surface_waves", SurfaceWaves)
REGISTRY.register("upwelling", Upwelling)


def register_water_model(name: str, cls: type[WaterModel] | str, *, replace: bool = False) -> None:
    """Make the water model ``cls`` known as ``name`` in mappings (:meth:`WaterMotion.from_mapping`).

    Parameters
    ----------
    name : str
        The ``model`` key of its entries (``water = [{ model = "seiche", ... }]``).
    cls : type or str
        A subclass of :class:`WaterModel` (a frozen dataclass), or ``"module:Class"``
        (imported when first used).
    replace : bool
        Replace a model of that name; otherwise a name registered twice is a ``ValueError``.

    Examples
    --------
    >>> import math
    >>> from dataclasses import dataclass
    >>> from drifter.sea.water import REGISTRY, WaterModel, WaterMotion, register_water_model
    >>> @dataclass(frozen=True)
    ... class Seiche(WaterModel):
    ...     amplitude: float = 0.5    # heave [m]
    ...     period: float = 3600.0    # [s]
    ...     def heave(self, t, z):
    ...         return self.amplitude * math.sin(2 * math.pi * t / self.period)
    ...     def velocity(self, t, z):
    ...         omega = 2 * math.pi / self.period
    ...         return self.amplitude * omega * math.cos(omega * t)
    >>> register_water_model("seiche-example", Seiche)
    >>> WaterMotion.from_mapping([{"model": "seiche-example", "period": 1800.0}]).to_list()
    [{'model': 'seiche-example', 'amplitude': 0.5, 'period': 1800.0}]
    >>> REGISTRY.remove("seiche-example")  # (the example leaves the registry as it was)
    """
    if not isinstance(cls, str) and not (isinstance(cls, type) and issubclass(cls, WaterModel)
                                         and dataclasses.is_dataclass(cls)):
        raise TypeError(f"water model {name!r}: {cls!r} is not a WaterModel dataclass "
                        "(subclass drifter.sea.water.WaterModel as a frozen dataclass)")
    REGISTRY.register(name, cls, replace=replace)


def water_model_names() -> list[str]:
    """Names of the known water models (built-in first, then those registered)."""
    return REGISTRY.names()


def _model_name(model: object) -> str:
    """A model's name in a scenario file (``"turbulence"``), or its class's name."""
    return REGISTRY.name_of(model) or type(model).__name__


# The fields of WaterMotion are module-level callables, not closures: a sea is pickled to
# the worker processes of a campaign.
def _zero(t: float, z: float) -> float:
    return 0.0


def _hydrostatic(t: float, z: float) -> float:
    return z


@dataclass(frozen=True)
class _Sum:
    """``(t, z) -> sum of parts(t, z)``."""

    parts: tuple[Callable[[float, float], float], ...]

    def __call__(self, t: float, z: float) -> float:
        return sum(f(t, z) for f in self.parts)


@dataclass(frozen=True)
class _Departures:
    """``(t, z) -> z + sum of (part(t, z) - z)``: pressure fields composed to first order."""

    parts: tuple[Callable[[float, float], float], ...]

    def __call__(self, t: float, z: float) -> float:
        return z + sum(f(t, z) - z for f in self.parts)


class WaterMotion:
    """The sum of water motion models (none: still water).

    Parameters
    ----------
    models : sequence of models
        :class:`InternalWaves`, :class:`Turbulence`, :class:`SurfaceWaves`,
        :class:`Upwelling`, or any object with ``velocity(t, z)`` and ``heave(t, z)``
        (and, optionally, ``pressure_depth(t, z)`` and ``acceleration(t, z)``).

    Attributes
    ----------
    velocity, heave, acceleration : callable
        ``(t, z) -> float``: the models' sums (``acceleration``: of those that have one).
    pressure_depth : callable
        ``(t, z) -> p / (rho g)`` [m]: ``z`` plus the sum of each model's departure from
        ``z``, which composes the models' pressure fields to first order.
    """

    def __init__(self, models: Sequence[WaterModel] = ()) -> None:
        self.models = tuple(models)
        for model in self.models:
            if not (callable(getattr(model, "velocity", None)) and callable(getattr(model, "heave", None))):
                raise TypeError(f"{type(model).__name__} is not a water motion model "
                                "(it needs velocity(t, z) and heave(t, z))")
        self.velocity: Callable[[float, float], float] = self._sum("velocity")
        self.heave: Callable[[float, float], float] = self._sum("heave")
        self.acceleration: Callable[[float, float], float] = self._sum("acceleration")
        self.pressure_depth: Callable[[float, float], float] = self._pressure()

    def _parts(self, name: str) -> list[Callable[[float, float], float]]:
        """The models' ``name`` fields, those that have one (the optional fields: see the module)."""
        return [getattr(m, name) for m in self.models if callable(getattr(m, name, None))]

    def _sum(self, name: str) -> Callable[[float, float], float]:
        parts = self._parts(name)
        if not parts:
            return _zero
        if len(parts) == 1:
            return parts[0]
        return _Sum(tuple(parts))

    def _pressure(self) -> Callable[[float, float], float]:
        """``p / (rho g)`` [m] at ``(t, z)``: ``z`` plus each model's departure from it (first order)."""
        parts = self._parts("pressure_depth")
        if not parts:
            return _hydrostatic
        if len(parts) == 1:
            return parts[0]
        return _Departures(tuple(parts))

    @property
    def still(self) -> bool:
        """No motion at all."""
        return not self.models

    @property
    def accelerates(self) -> bool:
        """Some model gives its own acceleration (the drifter's net buoyancy then varies with it)."""
        return bool(self._parts("acceleration"))

    @property
    def hydrostatic(self) -> bool:
        """The pressure depth is the depth: no model has a pressure field of its own."""
        return not self._parts("pressure_depth")

    def reseeded(self, stream: np.random.SeedSequence) -> WaterMotion:
        """The same motion, each random model on its stream ``child(stream, name, rank)``.

        ``name`` is the model's name (``"turbulence"``), ``rank`` its place among the
        models of that name; a model that draws nothing is kept, and so is the whole motion
        (``self``) when none does. See :mod:`drifter.seeding`.
        """
        models = reseed_each(self.models, stream, _model_name)
        if all(a is b for a, b in zip(models, self.models, strict=True)):
            return self
        return WaterMotion(models)

    @classmethod
    def from_mapping(cls, entries: Sequence[dict]) -> WaterMotion:
        """Models from ``[{"model": "internal_waves", "amplitude": 3.0, ...}, ...]`` (a TOML array)."""
        models = []
        for entry in entries:
            entry = dict(entry)
            name = entry.pop("model", None)
            models.append(REGISTRY.get(name).from_mapping(name, entry))
        return cls(models)

    def to_list(self) -> list[dict]:
        """The inverse of :meth:`from_mapping`."""
        return [{"model": _model_name(m), **m.to_dict()} for m in self.models]

    def __repr__(self) -> str:
        return f"WaterMotion({list(self.models)!r})"
