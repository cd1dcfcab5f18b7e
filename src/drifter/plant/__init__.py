"""The drifter plant: the exact hybrid pump/valve reference and two paper-style variants.

State ``x = [d, v, u]``: depth [m, positive down, ``d >= 0``], vertical velocity
[m/s, positive down] and actuator output ``u`` [unit, positive sinks]. Over one
sample of length ``dt`` the plant holds the controller's target ``u_c``::

    dd/dt = v
    dv/dt = (k_uF u - k v |v|) / m
    du/dt = +f(d)   (valve open)  while u < u_c
          = -k_p    (pump on)     while u > u_c
          = 0                     once u == u_c

Plants
------
``"exact"`` (:class:`Plant`, the reference)
    The actuator stops exactly at its target; closed-form mechanics while it is stopped,
    adaptive Dormand-Prince 5(4) with located events while it moves
    (:mod:`drifter.plant.exact`).
``"sgn"`` (:class:`SgnPlant`) and ``"sigmoid"`` (:class:`SigmoidPlant`)
    The paper's eq. (8) with literal ``sgn`` switching (fixed-step RK4) and its smoothed
    eq. (15) (:mod:`drifter.plant.variants`).

Choices where the paper is silent (see ``docs/plant.md``)
---------------------------------------------------------
- ``u_c`` outside ``[u_min, u_max]`` is clamped to the end stops: the bladder cannot
  move past them, the device runs until the stop and halts there.
- Surface: ``d >= 0``. A drifter at ``d = 0`` with ``k_uF u <= 0`` (net force up or
  zero) and ``v <= 0`` floats: it rests at ``d = 0, v = 0``. A rising drifter that
  reaches ``d = 0`` stops there inelastically (``v = 0``): the hull breaches the
  surface and the momentum is absorbed (no bounce, no flying). It leaves the surface
  as soon as ``k_uF u > 0``: the instant the valve drives ``u`` above 0 (located
  exactly inside the sample) or at once if ``u > 0`` already. An input state at the
  surface with ``v < 0`` is treated as having just arrived: ``v`` is set to 0.
- The valve rate is ``f(d)`` of :func:`drifter.physics.valve_rate`; if it is zero (``dp0 <= 0`` and a
  shallow drifter) the valve is open but passes no oil: time counts as valve time.
- The variants (sgn, sigmoid) enforce the surface by projection after every
  integrator step (``d < 0`` -> ``d = 0, v = 0``), which is accurate to one step.
"""

from __future__ import annotations

from collections.abc import Callable

from drifter.params import DrifterParams
from drifter.plant.base import IDLE, PUMP, VALVE, ActuatorState, StepReport
from drifter.plant.exact import Plant
from drifter.plant.variants import SgnPlant, SigmoidPlant
from drifter.registry import Registry
from drifter.sea import Sea

__all__ = [
    "IDLE",
    "PUMP",
    "REGISTRY",
    "VALVE",
    "ActuatorState",
    "Plant",
    "SgnPlant",
    "SigmoidPlant",
    "StepReport",
    "make_plant",
    "plant_names",
    "register_plant",
]

# The plants by name (make_plant); register_plant adds one.
REGISTRY: Registry[Callable[..., Plant]] = Registry("plant")
REGISTRY.register("exact", Plant)
REGISTRY.register("sgn", SgnPlant)
REGISTRY.register("sigmoid", SigmoidPlant)


def register_plant(name: str, target: str | Callable[..., Plant], *, replace: bool = False) -> None:
    """Make a plant available to :func:`make_plant` (and ``simulate(plant=name)``) as ``name``.

    ``target`` is a class or factory, called as ``target(params, **options)``, or
    ``"module:Class"`` (imported when first made). Its objects speak the plant's
    interface: ``name``, ``params`` and ``advance(x, u_c, dt, actuator=None, t=0.0) ->
    StepReport`` (:class:`Plant`). A name registered twice is a ``ValueError`` unless
    ``replace=True``.
    """
    REGISTRY.register(name, target, replace=replace)


def plant_names() -> list[str]:
    """Names accepted by :func:`make_plant`."""
    return REGISTRY.names()


def make_plant(name: str, params: DrifterParams | None = None, sea: Sea | None = None,
               **options: float) -> Plant:
    """A plant by name: ``"exact"`` (reference), ``"sgn"`` (eq. 8, RK4) or ``"sigmoid"`` (eq. 15).

    ``sea`` is the water the drifter moves in (:class:`drifter.sea.Sea`; the exact plant
    only, or a registered plant that takes ``sea``). ``options`` go to the constructor
    (exact: ``rtol``, ``atol``; sgn: ``h``; sigmoid: ``ks``, ``rtol``, ``atol``). An
    unknown name or option raises ``ValueError``.
    """
    cls = REGISTRY.get(name)
    if sea is not None and not sea.still:
        if cls in (SgnPlant, SigmoidPlant):
            raise ValueError(f"plant {name!r} is the paper's still water; a moving or stratified sea "
                             "needs the 'exact' plant")
        options = {**options, "sea": sea}
    try:
        return cls(params, **options)
    except TypeError as exc:
        if "sea" in options and "'sea'" in str(exc):
            raise ValueError(f"plant {name!r} takes no sea; a moving or stratified sea needs a plant "
                             "built with one (the 'exact' plant)") from None
        raise ValueError(f"bad option for plant {name!r}: {exc}") from None
