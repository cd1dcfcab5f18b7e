"""Safety: what goes wrong at sea, and what keeps the drifter out of harm when it does.

- :mod:`drifter.safety.faults`: the faults a drifter meets (the models, the hardware
  they act through, the named presets of :func:`make_fault`), injectable in
  :func:`drifter.simulate` and the simulated drifter;
- :mod:`drifter.safety.supervisor`: the safety supervisor, a pilot around any pilot
  (:func:`make_supervisor`): its rules, safe actions and events.

The faults act on the plant and the sensors; the supervisor sees only the readings.
"""

from __future__ import annotations

from drifter.safety.faults import Fault, fault_names, make_fault, register_fault
from drifter.safety.supervisor import Supervisor, SupervisorLimits, make_supervisor

__all__ = ["Fault", "Supervisor", "SupervisorLimits", "fault_names", "make_fault", "make_supervisor",
           "register_fault"]
