"""The code lives in :mod:`drifter.safety.faults.hardware` now; this module re-exports its public names."""

from drifter.safety.faults.hardware import (
    FaultySensors,
    Hardware,
    attach,
)

__all__ = [
    "FaultySensors",
    "Hardware",
    "attach",
]
