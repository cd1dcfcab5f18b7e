"""Faults a drifter meets at sea, injectable in :func:`drifter.simulate` and the simulated drifter.

``simulate(..., faults=[make_fault("pump-dead", onset=300)])`` runs the loop on a
drifter whose pump dies 300 s in; ``drifter sim-server --fault pump-dead`` serves one.
The models are in :mod:`drifter.faults.models`, how they act on the plant and the
sensors in :mod:`drifter.faults.hardware`; each named preset below is one model with
its documented magnitude (``docs/hardware.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from drifter.faults.hardware import FaultySensors, Hardware, attach
from drifter.faults.models import (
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
    "Actuation",
    "Fault",
    "FaultySensors",
    "Hardware",
    "PlantFault",
    "SensorFault",
    "attach",
    "fault_names",
    "make_fault",
]

# name: (what it is, the model, its options)
PRESETS: dict[str, tuple[str, Callable[..., Fault], dict[str, Any]]] = {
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
}


def fault_names() -> list[str]:
    """Names accepted by :func:`make_fault`."""
    return list(PRESETS)


def make_fault(name: str, onset: float = 0.0, **options: Any) -> Fault:
    """The preset fault ``name`` from ``onset`` [s]; ``options`` override the preset's magnitudes."""
    try:
        _, model, preset = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown fault {name!r}; known faults: {', '.join(fault_names())}") from None
    try:
        return model(onset=onset, **{**preset, **options})
    except TypeError as exc:
        raise ValueError(f"bad option for fault {name!r}: {exc}") from None
