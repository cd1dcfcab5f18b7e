"""The code lives in :mod:`drifter.safety.faults` now; this module re-exports its public names."""

from drifter.safety.faults import *  # noqa: F403
from drifter.safety.faults import __all__  # noqa: F401
