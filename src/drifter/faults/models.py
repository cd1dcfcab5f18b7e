"""The code lives in :mod:`drifter.safety.faults.models` now; this module re-exports its public names."""

from drifter.safety.faults.models import *  # noqa: F403
from drifter.safety.faults.models import __all__  # noqa: F401
