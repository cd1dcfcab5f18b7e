"""The one interface every controller speaks, and the registry behind ``make_controller``.

A controller sees only what a real drifter's computer sees: the time ``t`` [s], the
measured state ``x = [depth m, velocity m/s, actuator unit]`` and the setpoint ``r`` [m].
It returns ``u_c``, the actuator target [unit] to hold until the next call. It never
touches a plant object, so the same controller runs against any simulator or hardware.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from drifter.params import DrifterParams

__all__ = [
    "Controller",
    "controller_names",
    "make_controller",
    "register_controller",
]


class Controller(ABC):
    """Base class: validates the measurement and setpoint, then calls :meth:`_step`.

    Parameters
    ----------
    params : DrifterParams
        The controller's model of the drifter (may differ from the plant's truth).
    dt : float
        Sample time [s] the controller is designed for.
    """

    name: str = "controller"
    options: dict[str, Any] = {}

    def __init__(self, params: DrifterParams, dt: float = 1.0) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"sample time dt must be a positive finite number, got {dt!r}")
        self.params = params
        self.dt = float(dt)
        self.reset()

    def reset(self) -> None:  # noqa: B027 - a stateless controller need not override it
        """Forget all internal state (integrators, warm starts, previous inputs)."""

    def step(self, t: float, x: Any, r: float) -> float:
        """One control step.

        Parameters
        ----------
        t : float
            Time [s].
        x : array_like, shape (3,)
            Measured ``[depth m, velocity m/s, actuator unit]``.
        r : float
            Depth setpoint [m], ``r >= 0``.

        Returns
        -------
        float
            Actuator target ``u_c`` [unit] within ``[u_min, u_max]``.
        """
        x = np.asarray(x, dtype=float)
        if x.shape != (3,):
            raise ValueError(f"measured state must have shape (3,), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"measured state must be finite, got {x.tolist()}")
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t!r}")
        if not math.isfinite(r) or r < 0:
            raise ValueError(f"depth setpoint must be finite and >= 0 m, got {r!r}")
        u_c = float(self._step(float(t), x, float(r)))
        if not math.isfinite(u_c):
            raise RuntimeError(f"{self.name}: produced a non-finite u_c ({u_c!r}) at t={t}")
        return min(max(u_c, self.params.u_min), self.params.u_max)

    @abstractmethod
    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        """Controller law on validated input; return u_c [unit]."""


_REGISTRY: dict[str, Callable[..., Controller]] = {}


def register_controller(name: str) -> Callable[[Callable[..., Controller]], Callable[..., Controller]]:
    """Decorator: make a controller class or factory available to :func:`make_controller`."""

    def decorate(factory: Callable[..., Controller]) -> Callable[..., Controller]:
        if name in _REGISTRY:
            raise ValueError(f"controller name {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return decorate


def controller_names() -> list[str]:
    """Names accepted by :func:`make_controller`, sorted."""
    _load_builtin()
    return sorted(_REGISTRY)


def make_controller(name: str, params: DrifterParams | None = None, **options: Any) -> Controller:
    """Build a controller by name, e.g. ``make_controller("pid", params, dt=1.0)``."""
    _load_builtin()
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown controller {name!r}; available: {', '.join(sorted(_REGISTRY))}"
        ) from None
    controller = factory(params if params is not None else DrifterParams(), **options)
    controller.options = dict(options)  # recorded with every Result for reproducibility
    return controller


def _load_builtin() -> None:
    # Importing the package registers the built-in controllers exactly once.
    import drifter.controllers  # noqa: F401
