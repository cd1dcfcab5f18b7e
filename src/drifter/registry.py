"""Named things, one registry each: controllers, estimators, plants, faults, water models, pilot presets.

A :class:`Registry` maps names to objects (a class, a factory, a preset). An entry may be
given as the string ``"module:attr"``: the module is imported when the entry is first
asked for (:meth:`Registry.get`), so a registry can name things whose dependencies
(CasADi, a user's package) stay unloaded until used. An unknown name is a ``ValueError``
(also a ``KeyError``) that names the known ones; registering a name twice is refused
unless ``replace=True``.

Every registry of drifter, and what adds to it:

=========================================  ================================================
registry                                   added to by
=========================================  ================================================
:data:`drifter.controllers.base.REGISTRY`  :func:`~drifter.controllers.register_controller`
:data:`drifter.estimators.base.REGISTRY`   :func:`~drifter.estimators.register_estimator`
:data:`drifter.plant.REGISTRY`             :func:`~drifter.plant.register_plant`
:data:`drifter.safety.faults.REGISTRY`     :func:`~drifter.safety.faults.register_fault`
:data:`drifter.sea.water.REGISTRY`         :func:`~drifter.sea.water.register_water_model`
:data:`drifter.pilot.PRESETS`              :func:`~drifter.pilot.register_pilot_preset`
=========================================  ================================================

The command line's choices are the registries' names, so an entry registered before the
parser is built (an import in one's own entry script) is offered there too.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar

__all__ = ["Registry", "UnknownName"]

T = TypeVar("T")


class UnknownName(ValueError, KeyError):
    """A name no registry entry has: a ``ValueError`` (bad input) and a ``KeyError`` (a lookup)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class Registry(Generic[T]):
    """Names and the objects they stand for (see the module docstring).

    Parameters
    ----------
    kind : str
        What an entry is (``"controller"``), as the error messages name it.
    builtins : str, optional
        A module imported before the first lookup: the one whose import registers the
        built-in entries (a registry defined in a module its package imports later).

    Notes
    -----
    :meth:`names` keeps the order of registration; a caller that wants them sorted sorts
    them. ``name in registry``, ``iter(registry)`` (the names), ``len(registry)`` and
    ``registry[name]`` (:meth:`get`) work as on a mapping.

    Examples
    --------
    >>> from drifter.registry import Registry
    >>> shapes = Registry("shape")
    >>> shapes.register("unit", dict)
    >>> shapes.register("fraction", "fractions:Fraction")    # imported when first asked for
    >>> shapes.names()
    ['unit', 'fraction']
    >>> shapes.make("fraction", 3, 4)
    Fraction(3, 4)
    >>> shapes.get("circle")
    Traceback (most recent call last):
    ...
    drifter.registry.UnknownName: unknown shape 'circle'; known: unit, fraction
    """

    def __init__(self, kind: str, builtins: str | None = None) -> None:
        self.kind = kind
        self._builtins = builtins
        self._entries: dict[str, T | str] = {}

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, names={self.names()!r})"

    def _load(self) -> None:
        if self._builtins is not None:
            module, self._builtins = self._builtins, None
            importlib.import_module(module)

    def register(self, name: str, obj: T | str | None = None, *, replace: bool = False) -> Any:
        """Add ``obj`` as ``name``; without ``obj``, a decorator that adds what it decorates.

        Parameters
        ----------
        name : str
            The name (non-empty).
        obj : object or str, optional
            The entry, or ``"module:attr"`` for one imported when first asked for.
        replace : bool
            Replace an entry of that name; otherwise a second ``name`` is a ``ValueError``.

        Returns
        -------
        None, or (without ``obj``) the decorator, which returns what it decorates.
        """
        if not (isinstance(name, str) and name):
            raise ValueError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if obj is None:
            def decorate(target: T) -> T:
                self.register(name, target, replace=replace)
                return target

            return decorate
        if isinstance(obj, str):
            module, sep, attr = obj.partition(":")
            if not (sep and module and attr):
                raise ValueError(f"{self.kind} {name!r}: a lazy entry is 'module:attr', got {obj!r}")
        self._load()  # the built-ins first, so a user's name never takes one's place unasked
        if name in self._entries and not replace:
            raise ValueError(f"{self.kind} name {name!r} is already registered (replace=True replaces it)")
        self._entries[name] = obj
        return None

    def remove(self, name: str) -> None:
        """Forget ``name`` (an unknown one is an :class:`UnknownName`)."""
        self._load()
        if name not in self._entries:
            raise self._unknown(name)
        del self._entries[name]

    def names(self) -> list[str]:
        """The registered names, in the order of registration."""
        self._load()
        return list(self._entries)

    def get(self, name: str) -> T:
        """The entry ``name``, a lazy ``"module:attr"`` imported (once) on the way.

        Raises
        ------
        UnknownName
            No entry has that name; the message names the known ones.
        """
        self._load()
        try:
            entry = self._entries[name]
        except (KeyError, TypeError):
            raise self._unknown(name) from None
        if isinstance(entry, str):
            module, _, attr = entry.partition(":")
            try:
                resolved = getattr(importlib.import_module(module), attr)
            except AttributeError:
                raise ValueError(f"{self.kind} {name!r}: module {module!r} has no {attr!r}") from None
            self._entries[name] = entry = resolved
        return entry

    def make(self, name: str, *args: Any, **kwargs: Any) -> Any:
        """``get(name)(*args, **kwargs)``: build the entry ``name``."""
        factory: Callable[..., Any] = self.get(name)  # type: ignore[assignment]
        if not callable(factory):
            raise TypeError(f"{self.kind} {name!r} is a {type(factory).__name__}, not a factory")
        return factory(*args, **kwargs)

    def name_of(self, obj: object) -> str | None:
        """The name whose entry is ``obj`` or ``obj``'s class (a lazy entry is not imported), else None."""
        self._load()
        cls = obj if isinstance(obj, type) else type(obj)
        path = f"{cls.__module__}:{cls.__qualname__}"
        for name, entry in self._entries.items():
            if entry is obj or entry is cls or (isinstance(entry, str) and entry == path):
                return name
        return None

    def _unknown(self, name: object) -> UnknownName:
        known = list(self._entries)
        close = difflib.get_close_matches(name, known, n=1) if isinstance(name, str) else []
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return UnknownName(f"unknown {self.kind} {name!r}{hint}; known: {', '.join(known) or 'none'}")

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        self._load()
        return len(self._entries)

    def __getitem__(self, name: str) -> T:
        return self.get(name)
