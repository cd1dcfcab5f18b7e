"""The one interface every controller speaks, its options, its failure policy, and the registry.

A controller sees only what a real drifter's computer sees: the time ``t`` [s], the
measured state ``x = [depth m, velocity m/s, actuator unit]`` and the setpoint ``r`` [m].
It returns ``u_c``, the actuator target [unit] to hold until the next call. It never
touches a plant object, so the same controller runs against any simulator or hardware.

- :class:`ControllerLike` is what the closed loop (:func:`drifter.simulate`) needs: a
  ``typing.Protocol``, so any object with ``reset``, ``step``, ``name``, ``params`` and
  ``dt`` runs in the loop.
- :class:`ControllerOptions` is the base of every controller's options: a frozen,
  validated dataclass with the defaults in one place. An unknown option is a
  ``ValueError`` naming the known ones; :meth:`Controller.settings` gives every
  effective option (defaults included), enough to rebuild the controller with
  :func:`make_controller`.
- The failure policy (:meth:`Controller.solver_failed`): when a controller's solver
  fails (an exception, infeasible, an iteration limit, a "solved" answer with NaN), the
  step holds the actuator (``u_c`` = the measured actuator), the controller drops its
  warm start, warns once per run with :class:`SolverFailureWarning`, and counts the
  failure in :attr:`Controller.solver_failures` (which the closed loop records).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from drifter.options import Options
from drifter.params import DrifterParams
from drifter.registry import Registry

__all__ = [
    "REGISTRY",
    "Controller",
    "ControllerLike",
    "ControllerOptions",
    "SolverFailureWarning",
    "controller_class",
    "controller_names",
    "make_controller",
    "register_controller",
]


class SolverFailureWarning(RuntimeWarning):
    """A controller's solver failed; the step held the actuator (warned once per run)."""


@runtime_checkable
class ControllerLike(Protocol):
    """What the closed loop needs from a controller.

    Attributes
    ----------
    name : str
        Registry name (or any label for a controller of one's own).
    params : DrifterParams
        The controller's model of the drifter.
    dt : float
        Sample time [s] the controller is designed for; the loop must run at it.
    """

    name: str
    params: DrifterParams
    dt: float

    def reset(self) -> None:
        """Forget all internal state before a run."""

    def step(self, t: float, x: Any, r: float) -> float:
        """Actuator target ``u_c`` [unit] for time ``t`` [s], measured state ``x``, setpoint ``r`` [m]."""


@dataclasses.dataclass(frozen=True)
class ControllerOptions(Options):
    """Options every controller has; subclasses add theirs, each with its default.

    Values are converted to the annotated type and checked (:class:`drifter.options.Options`).

    Attributes
    ----------
    dt : float
        Sample time [s] the controller is designed for. Paper: 1.
    """

    kind: ClassVar[str] = "controller"


class Controller(ABC):
    """Base class: options, input handling, the failure policy; subclasses write :meth:`_step`.

    Parameters
    ----------
    params : DrifterParams, optional
        The controller's model of the drifter (may differ from the plant's truth); the
        paper's drifter by default.
    options : ControllerOptions or float, optional
        A complete options object of the class's :attr:`Options` type (a number is taken
        as the sample time ``dt`` [s]).
    **values
        Single options, on top of ``options`` (or of the defaults).

    Readings are measurements, not commands: a depth above the surface is taken as the
    surface and an actuator reading beyond the end stops as the end stop (noise of a
    pressure or flow sensor), never an error. A NaN or infinite reading, a NaN time or
    a setpoint outside ``[0, params.max_depth]`` is a ``ValueError``.
    """

    name: ClassVar[str] = "controller"
    Options: ClassVar[type[ControllerOptions]] = ControllerOptions
    # Options a pilot (estimator + controller, :func:`drifter.make_pilot`) sets unless told.
    pilot_defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, params: DrifterParams | None = None,
                 options: ControllerOptions | float | None = None, **values: Any) -> None:
        self.params = params if params is not None else DrifterParams()
        if isinstance(options, (int, float)) and not isinstance(options, bool):
            options, values = None, {"dt": options, **values}
        if options is None:
            options = self.Options.from_mapping(self.name, values)
        elif values:
            options = self.Options.from_mapping(self.name, {**options.to_dict(), **values})
        if not isinstance(options, self.Options):
            raise TypeError(f"{self.name}: options must be {self.Options.__name__}, got "
                            f"{type(options).__name__}")
        self.options = options
        self.dt = options.dt
        self.solver_failures = 0
        self._warned = False
        self._setup()
        self.reset()

    def _setup(self) -> None:  # noqa: B027 - most controllers derive nothing
        """Derive fixed quantities from ``self.options`` and ``self.params`` (once)."""

    def settings(self) -> dict[str, Any]:
        """Every effective option: ``make_controller(name, params, **settings())`` rebuilds it."""
        return self.options.to_dict()

    def reset(self) -> None:
        """Forget all internal state (integrators, warm starts, previous inputs, failure count)."""
        self.solver_failures = 0
        self._warned = False
        self._reset()
        self._drop_warm_start()  # a solver's warm start too: a run must not depend on the one before

    def _reset(self) -> None:  # noqa: B027 - a stateless controller need not override it
        """Subclass part of :meth:`reset`."""

    def step(self, t: float, x: Any, r: float) -> float:
        """One control step.

        Parameters
        ----------
        t : float
            Time [s].
        x : array_like, shape (3,)
            Measured ``[depth m, velocity m/s, actuator unit]``.
        r : float
            Depth setpoint [m], ``0 <= r <= params.max_depth``.

        Returns
        -------
        float
            Actuator target ``u_c`` [unit] within ``[u_min, u_max]``.
        """
        p = self.params
        x = np.array(x, dtype=float)
        if x.shape != (3,):
            raise ValueError(f"measured state must have shape (3,), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"measured state must be finite, got {x.tolist()}")
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t!r}")
        r = p.check_setpoint(r)
        x[0] = max(x[0], 0.0)
        x[2] = min(max(x[2], p.u_min), p.u_max)
        u_c = float(self._step(float(t), x, r))
        if not math.isfinite(u_c):
            u_c = self.solver_failed(f"non-finite u_c ({u_c!r}) at t = {t:g} s", x)
        return min(max(u_c, p.u_min), p.u_max)

    @abstractmethod
    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        """Controller law on validated input; return u_c [unit]."""

    def solver_failed(self, reason: str, x: np.ndarray) -> float:
        """The failure policy: count, warn once per run, drop the warm start; return the hold ``u_c``."""
        self.solver_failures += 1
        if not self._warned:
            self._warned = True
            warnings.warn(f"{self.name}: {reason}; the step holds the actuator (u_c = "
                          f"{float(x[2]):.6g}). Later failures in this run are counted, not warned.",
                          SolverFailureWarning, stacklevel=3)
        self._drop_warm_start()
        return float(x[2])

    def restart(self) -> None:
        """Forget what the next step would build on (a plan, a warm start, a previous
        sample), keeping what was learned: after a pause in which others held the actuator."""
        self._drop_warm_start()

    def reframe(self, shift: float) -> None:  # noqa: B027 - controllers without memory have none
        """The neutral point the state is measured from moved by ``shift`` [unit] since the
        last step: the actuator values the controller remembers move by ``-shift`` with it,
        so that a revised estimate of the neutral point is not taken for the device's motion."""

    def _drop_warm_start(self) -> None:  # noqa: B027 - controllers without memory have none
        """Forget what the next solve would start from (a failed answer must not seed it)."""


# The controllers by name; importing drifter.controllers registers the built-in ones.
REGISTRY: Registry[Callable[..., Controller]] = Registry("controller", builtins="drifter.controllers")


def register_controller(name: str, target: str | None = None, *,
                        replace: bool = False) -> Callable[[Any], Any]:
    """Register a controller class or factory for :func:`make_controller` (:data:`REGISTRY`).

    As a decorator: ``@register_controller("pid")``. With ``target="module:attr"`` the
    module is imported only when the controller is first made (heavy dependencies such
    as CasADi stay unloaded until then). A name registered twice is a ``ValueError``
    unless ``replace=True``.

    The factory is called as ``factory(params, **options)`` (``params`` a
    :class:`~drifter.params.DrifterParams`) and returns a controller
    (:class:`ControllerLike`).
    """
    if target is not None:
        REGISTRY.register(name, target, replace=replace)
        return lambda factory: factory
    return REGISTRY.register(name, replace=replace)


def controller_names() -> list[str]:
    """Names accepted by :func:`make_controller`, sorted."""
    return sorted(REGISTRY.names())


def controller_class(name: str) -> Callable[..., Controller]:
    """The class (or factory) registered as ``name``."""
    return REGISTRY.get(name)


def make_controller(name: str, params: DrifterParams | Mapping[str, float] | None = None,
                    **options: Any) -> Controller:
    """Build a controller by name, e.g. ``make_controller("pid", params, dt=1.0, kp=2.0)``.

    ``params`` may be a :class:`DrifterParams` or its dict (as a Result's sidecar holds it),
    so ``make_controller(**result.meta["controller"])`` rebuilds the controller of a run.
    An unknown name or option is a ``ValueError`` naming the known ones.
    """
    factory = controller_class(name)
    if isinstance(params, Mapping):
        params = DrifterParams.from_dict(dict(params))
    return factory(params if params is not None else DrifterParams(), **options)

