"""Validated, frozen option sets: the one style of defaults, every options object of drifter.

Controllers, estimators, the pilot (:class:`~drifter.pilot.PilotOptions`), the
supervisor, the planner, the runtime and the simulated drifter's server, the energy
model, the environment's reward and the water models all take their options this way.
An options class is a frozen dataclass whose fields are the options, each with its
default. Values are converted to the annotated type (an ``int`` option given ``3.0``
becomes ``3``, a ``float`` option given ``2`` becomes ``2.0``) and checked; a value that
is not of that kind, or an unknown option, is a ``ValueError`` naming it and the known
ones. :meth:`Options.to_dict` gives every effective value, so an object rebuilt from it
behaves the same.

Every sample time ``dt`` lies in ``[MIN_TIME_STEP, MAX_DT]``; :meth:`OptionSet.check_time_step`
holds any other time step (a knot spacing) to :data:`MIN_TIME_STEP` too.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, Self

import numpy as np

__all__ = ["MAX_DT", "MIN_TIME_STEP", "OptionSet", "Options"]

# The shortest time step [s] of anything stepped in time (a sample time, a knot spacing):
# the work of a simulated second grows as its inverse, and 1e-9 s steps hang a run. No
# depth loop of a drifter samples faster than 100 Hz.
MIN_TIME_STEP = 0.01
# The longest sample time [s]. The controllers' and estimators' models are resolved in
# substeps of at most 0.5 s, so a step's work grows with dt; a drifter moves through its
# whole speed range in seconds, and a loop that samples less than once a minute does not
# control its depth.
MAX_DT = 60.0


@dataclasses.dataclass(frozen=True)
class OptionSet:
    """Base of every option set: type conversion, validation, a mapping in and out."""

    kind: ClassVar[str] = "object"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _coerce(type(self), f.name, getattr(self, f.name)))
        self._check_shared()
        self.validate()

    def _check_shared(self) -> None:
        """Checks every option set of a kind makes before its own :meth:`validate`."""

    def validate(self) -> None:
        """Checks of the subclass (ranges, relations); raise ``ValueError``."""

    def check_positive(self, *names: str, allow_zero: bool = False) -> None:
        """Each option in ``names`` must be finite and > 0 (>= 0 with ``allow_zero``)."""
        for name in names:
            value = getattr(self, name)
            ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
            if not ok:
                bound = ">= 0" if allow_zero else "> 0"
                raise ValueError(f"option {name!r} must be finite and {bound}, got {value!r}")

    def check_time_step(self, *names: str) -> None:
        """Each option in ``names`` is a finite time step [s] of at least :data:`MIN_TIME_STEP`."""
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= MIN_TIME_STEP):
                raise ValueError(f"option {name!r} must be a finite time step of at least "
                                 f"{MIN_TIME_STEP:g} s (drifter.options.MIN_TIME_STEP), got {value!r}")

    @classmethod
    def known(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_mapping(cls, owner: str, values: Mapping[str, Any]) -> Self:
        """Build from a mapping; an unknown key is a ``ValueError`` naming the known ones."""
        unknown = sorted(set(values) - set(cls.known()))
        if unknown:
            raise ValueError(f"unknown option(s) {unknown} for {cls.kind} {owner!r}; "
                             f"known: {', '.join(cls.known())}")
        return cls(**values)

    @classmethod
    def of(cls, value: OptionSet | Mapping[str, Any] | None = None, owner: str | None = None) -> Self:
        """``value`` as options of this class: an instance as it is, a mapping through
        :meth:`from_mapping` (an unknown key named), None the defaults."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            return cls.from_mapping(owner or cls.kind, value)
        raise TypeError(f"{cls.kind} options must be a {cls.__name__} or a mapping, "
                        f"got {type(value).__name__}")

    def to_dict(self) -> dict[str, Any]:
        """Every option with its effective value."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Options(OptionSet):
    """The options of an object that runs at a sample time (a controller, an estimator).

    Attributes
    ----------
    dt : float
        Sample time [s] the object is designed for.
    """

    dt: float = 1.0

    def _check_shared(self) -> None:
        # before the subclass's validate, which may derive sizes from dt
        self.check_time_step("dt")
        if self.dt > MAX_DT:
            raise ValueError(f"option 'dt' must be at most {MAX_DT:g} s (drifter.options.MAX_DT), "
                             f"got {self.dt!r}")


def _coerce(cls: type, name: str, value: Any) -> Any:
    kinds = _field_kinds(cls)[name]
    if value is None and type(None) in kinds:
        return None
    for kind in kinds:
        if kind is bool and isinstance(value, (bool, np.bool_)):
            return bool(value)
        if kind is int and isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
            if float(value).is_integer():
                return int(value)
        if kind is float and isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
            return float(value)
        if kind is str and isinstance(value, str):
            return value
        if typing.get_origin(kind) is tuple and isinstance(value, (list, tuple)):
            if all(isinstance(item, str) for item in value):  # tuple[str, ...]: names
                return tuple(value)
    expected = " or ".join(getattr(k, "__name__", str(k)) for k in kinds)
    raise ValueError(f"option {name!r} must be {expected}, got {value!r}")


def _field_kinds(cls: type) -> dict[str, tuple[type, ...]]:
    cache = cls.__dict__.get("_kinds_cache")
    if cache is None:
        hints = typing.get_type_hints(cls)
        cache = {}
        for name, hint in hints.items():
            if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
                cache[name] = typing.get_args(hint)
            else:
                cache[name] = (hint,)
        type.__setattr__(cls, "_kinds_cache", cache)
    return cache
