"""Water motion: vertical velocity fields ``w(t, z)`` the drifter moves in.

Every model gives the water's vertical velocity ``velocity(t, z)`` [m/s, positive down,
like the drifter's] and its vertical displacement from rest ``heave(t, z)`` [m, positive
down] at time ``t`` [s] and depth ``z`` [m]; the heave moves the density surfaces of a
stratified sea (:mod:`drifter.sea.profile`). Models compose by summation
(:class:`WaterMotion`). They enter the drifter's dynamics through the drag, which acts on
the velocity relative to the water (see :mod:`drifter.sea`).

Models (each a frozen dataclass, random ones seeded and reproducible):

- :class:`InternalWaves`: a heave mode ``a sin(2 pi t / T + phase) s(z)``, with
  ``s(z) = 1`` or, with ``decay`` set, ``s(z) = 1 - exp(-z / decay)`` (zero at the
  surface, where a rigid lid holds the water still). Periods from the buoyancy period
  (minutes) to tidal; amplitudes of metres.
- :class:`Turbulence`: mixed-layer turbulence as an Ornstein-Uhlenbeck vertical velocity
  of standard deviation ``std`` and correlation time ``correlation``, uniform over the
  mixed layer (large eddies span it) and fading below ``mixed_layer``.
- :class:`SurfaceWaves`: a deep-water wave's orbital vertical motion in the frame of the
  moving free surface (depth is measured below it, as a pressure sensor reads it to first
  order, and the surface stays at depth 0): ``a omega (exp(-k z) - 1) cos(omega t +
  phase)`` with ``k = omega^2 / g``. A parcel at the surface rides it; a deep one stays
  put while the surface heaves over it by ``a``.
- :class:`Upwelling`: a steady vertical velocity (negative: upwelling).

Evaluation is on plain floats (``math``): the plant calls these inside its integrator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from drifter.options import OptionSet

__all__ = ["G", "InternalWaves", "SurfaceWaves", "Turbulence", "Upwelling", "WaterMotion"]

G = 9.81  # gravitational acceleration [m/s^2]


class _Model(OptionSet):
    """A water motion model: ``velocity(t, z)`` and ``heave(t, z)``."""

    def velocity(self, t: float, z: float) -> float:
        raise NotImplementedError

    def heave(self, t: float, z: float) -> float:
        raise NotImplementedError


@dataclass(frozen=True)
class InternalWaves(_Model):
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
class SurfaceWaves(_Model):
    """A deep-water surface wave's orbital vertical motion, below the moving free surface.

    The orbital motion decays as ``exp(-k z)``; measured from the free surface, which moves
    as ``a sin(omega t + phase)``, the water at depth ``z`` moves by ``a (exp(-k z) - 1)
    sin(omega t + phase)``.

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

    @property
    def wavenumber(self) -> float:
        """``k = omega^2 / g`` [1/m]."""
        return (2.0 * math.pi / self.period) ** 2 / G

    def _below(self, z: float) -> float:
        """``exp(-k z) - 1``: the orbital motion less the surface's."""
        return math.expm1(-self.wavenumber * max(z, 0.0))

    def heave(self, t: float, z: float) -> float:
        omega = 2.0 * math.pi / self.period
        return self.amplitude * self._below(z) * math.sin(omega * t + self.phase)

    def velocity(self, t: float, z: float) -> float:
        omega = 2.0 * math.pi / self.period
        return self.amplitude * omega * self._below(z) * math.cos(omega * t + self.phase)


@dataclass(frozen=True)
class Upwelling(_Model):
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
class Turbulence(_Model):
    """Mixed-layer turbulence: an Ornstein-Uhlenbeck vertical velocity.

    ``w`` is drawn exactly on knots ``step`` s apart, ``w_{k+1} = phi w_k + std sqrt(1 -
    phi^2) xi_k`` with ``phi = exp(-step / correlation)`` and ``xi_k`` standard normal
    (the stationary process: ``w_0`` is drawn from ``N(0, std^2)``), and interpolated
    linearly between knots. Its variance is ``std^2`` and its autocorrelation
    ``exp(-|tau| / correlation)``. Below ``mixed_layer`` it fades as a logistic of width
    ``fade`` m; with ``mixed_layer`` None it is the same at every depth. No heave:
    turbulence mixes the layer rather than moving density surfaces.

    Attributes
    ----------
    std : float
        Standard deviation of the vertical velocity [m/s].
    correlation : float
        Correlation time [s].
    seed : int
        Seed of the realization.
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

    def _block(self, b: int) -> list[float]:
        """Knots ``b * _BLOCK`` to ``(b + 1) * _BLOCK`` (inclusive): generated in order from the seed."""
        cache = self._cache
        if b in cache:
            return cache[b]
        start, last = cache.get("next", (0, None))
        if b < start:  # asked back in time: regenerate from the start, as deterministic
            cache.clear()
            start, last = 0, None
        rng = cache.get("rng") if start else np.random.default_rng(self.seed)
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


_MODELS: dict[str, type[_Model]] = {
    "internal_waves": InternalWaves,
    "turbulence": Turbulence,
    "surface_waves": SurfaceWaves,
    "upwelling": Upwelling,
}


class WaterMotion:
    """The sum of water motion models (none: still water).

    Parameters
    ----------
    models : sequence of models
        :class:`InternalWaves`, :class:`Turbulence`, :class:`SurfaceWaves`,
        :class:`Upwelling`, or any object with ``velocity(t, z)`` and ``heave(t, z)``.
    """

    def __init__(self, models: Sequence[_Model] = ()) -> None:
        self.models = tuple(models)
        for model in self.models:
            if not (callable(getattr(model, "velocity", None)) and callable(getattr(model, "heave", None))):
                raise TypeError(f"{type(model).__name__} is not a water motion model "
                                "(it needs velocity(t, z) and heave(t, z))")
        self.velocity: Callable[[float, float], float] = self._sum("velocity")
        self.heave: Callable[[float, float], float] = self._sum("heave")

    def _sum(self, name: str) -> Callable[[float, float], float]:
        parts = [getattr(m, name) for m in self.models]
        if not parts:
            return lambda t, z: 0.0
        if len(parts) == 1:
            return parts[0]
        return lambda t, z: sum(f(t, z) for f in parts)

    @property
    def still(self) -> bool:
        """No motion at all."""
        return not self.models

    @classmethod
    def from_mapping(cls, entries: Sequence[dict]) -> WaterMotion:
        """Models from ``[{"model": "internal_waves", "amplitude": 3.0, ...}, ...]`` (a TOML array)."""
        models = []
        for entry in entries:
            entry = dict(entry)
            name = entry.pop("model", None)
            if name not in _MODELS:
                raise ValueError(f"water motion: unknown model {name!r}; known: {sorted(_MODELS)}")
            models.append(_MODELS[name].from_mapping(name, entry))
        return cls(models)

    def to_list(self) -> list[dict]:
        """The inverse of :meth:`from_mapping`."""
        names = {cls: name for name, cls in _MODELS.items()}
        return [{"model": names.get(type(m), type(m).__name__), **m.to_dict()} for m in self.models]

    def __repr__(self) -> str:
        return f"WaterMotion({list(self.models)!r})"
