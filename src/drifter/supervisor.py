"""The code lives in :mod:`drifter.safety.supervisor` now; this module re-exports its public names."""

from drifter.safety.supervisor import (
    MODES,
    Event,
    Supervisor,
    SupervisorLimits,
    envelope,
    make_supervisor,
    reading_range,
)

__all__ = [
    "Event",
    "MODES",
    "Supervisor",
    "SupervisorLimits",
    "envelope",
    "make_supervisor",
    "reading_range",
]
