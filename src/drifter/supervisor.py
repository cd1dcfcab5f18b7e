"""The code lives in :mod:`drifter.safety.supervisor` now; this module re-exports its public names."""

from drifter.safety.supervisor import *  # noqa: F403
from drifter.safety.supervisor import __all__  # noqa: F401
