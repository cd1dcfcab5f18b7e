"""The code lives in :mod:`drifter.safety.faults.models` now; this module re-exports its public names."""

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
    "Actuation",
    "BatteryDrain",
    "Fault",
    "FlowDead",
    "OilLeak",
    "PlantFault",
    "PressureDrift",
    "PressureSilent",
    "PressureSpikes",
    "PressureStuck",
    "PumpFault",
    "SensorFault",
    "ValveStuck",
]
