"""The code lives in :mod:`drifter.tuning.grid` now; this module re-exports its public names."""

from drifter.tuning.grid import *  # noqa: F403
from drifter.tuning.grid import __all__  # noqa: F401
