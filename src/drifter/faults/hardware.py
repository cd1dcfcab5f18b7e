"""The code lives in :mod:`drifter.safety.faults.hardware` now; this module re-exports its public names."""

from drifter.safety.faults.hardware import *  # noqa: F403
from drifter.safety.faults.hardware import __all__  # noqa: F401
