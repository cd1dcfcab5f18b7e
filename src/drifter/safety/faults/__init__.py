"""Faults a drifter meets at sea, injectable in :func:`drifter.simulate` and the simulated drifter.

``simulate(..., faults=[make_fault("pump-dead", onset=300)])`` runs the loop on a
drifter whose pump dies 300 s in; ``drifter sim-server --fault pump-dead`` serves one.
The models are in :mod:`drifter.safety.faults.models`, how they act on the plant and the
sensors in :mod:`drifter.safety.faults.hardware`; each named preset below is one model with
its documented magnitude (``docs/hardware.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from drifter.registry import Registry
from drifter.safety.faults.hardware import FaultySensors, Hardware, attach
from drifter.safety.faults.models import (
    Actuation,
    BatteryDrain,
    Fault,
    FlowDead,
    OilLeak,
    PlantFault,
    PressureDrift,
    PressureSilent,
    PressureSpikes,
    PressureStuck,
    PumpFault,
    SensorFault,
    ValveStuck,
)

__all__ = [
    "PRESETS",
    "REGISTRY",
    "Actuation",
    "Fault",
    "FaultPreset",
    "FaultySensors",
    "Hardware",
    "PlantFault",
    "SensorFault",
    "attach",
    "fault_names",
    "make_fault",
    "register_fault",
]


class FaultPreset(NamedTuple):
    """A named fault: a model and its documented magnitudes.

    Attributes
    ----------
    description : str
        What the fault is, in words.
    model : callable
        The fault's class (or factory), called as ``model(onset=..., **options)``.
    options : dict
        Its magnitudes (each in the model's units).
    """

    description: str
    model: Callable[..., Fault]
    options: dict[str, Any]

    def __call__(self, onset: float = 0.0, **options: Any) -> Fault:
        """The fault from ``onset`` [s], ``options`` over the preset's magnitudes."""
        return self.model(onset=onset, **{**self.options, **options})


# The presets by name (make_fault); register_fault adds one.
REGISTRY: Registry[FaultPreset] = Registry("fault")
PRESETS = REGISTRY  # PRESETS[name] is a FaultPreset: (description, model, options)

for _name, _preset in {
    "pump-dead": ("the pump moves no oil", PumpFault, {"factor": 0.0}),
    "pump-weak": ("the pump at half its rate (-50 % flow)", PumpFault, {"factor": 0.5}),
    "valve-stuck-open": ("the valve never closes: oil flows back into the bladder", ValveStuck,
                         {"state": "open"}),
    "valve-stuck-closed": ("the valve never opens", ValveStuck, {"state": "closed"}),
    "oil-leak": ("buoyancy lost at 1 N/h (the neutral point drifts by 119 units/h)", OilLeak,
                 {"rate": 1.0}),
    "battery": ("the pump slows to a stop over 600 s as the battery runs down", BatteryDrain,
                {"life": 600.0, "floor": 0.0}),
    "pressure-stuck": ("the depth reading stays at its value at the onset", PressureStuck, {}),
    "pressure-drift": ("the depth reading drifts by +2 m/h (reads deeper)", PressureDrift, {"rate": 2.0}),
    "pressure-spikes": ("a +-2 m spike in 5 % of the depth readings", PressureSpikes,
                        {"rate": 0.05, "size": 2.0}),
    "pressure-silent": ("no depth reading at all", PressureSilent, {}),
    "flow-dead": ("the flow sensor stops: the actuator reading stays at its value at the onset",
                  FlowDead, {}),
}.items():
    REGISTRY.register(_name, FaultPreset(*_preset))
del _name, _preset


def register_fault(name: str, model: Callable[..., Fault], description: str = "", *,
                   replace: bool = False, **options: Any) -> None:
    """Make ``model`` with the magnitudes ``options`` available to :func:`make_fault` as ``name``.

    ``model`` is a fault class (a :class:`PlantFault` or a :class:`SensorFault`) or a
    factory, called as ``model(onset=..., **options)``. A name registered twice is a
    ``ValueError`` unless ``replace=True``.
    """
    REGISTRY.register(name, FaultPreset(description, model, dict(options)), replace=replace)


def fault_names() -> list[str]:
    """Names accepted by :func:`make_fault`."""
    return REGISTRY.names()


def make_fault(name: str, onset: float = 0.0, **options: Any) -> Fault:
    """The preset fault ``name`` from ``onset`` [s]; ``options`` override the preset's magnitudes."""
    preset = REGISTRY.get(name)
    try:
        return preset(onset=onset, **options)
    except TypeError as exc:
        raise ValueError(f"bad option for fault {name!r}: {exc}") from None
