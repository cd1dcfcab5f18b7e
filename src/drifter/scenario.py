"""The code lives in :mod:`drifter.missions.scenario` now; this module re-exports its public names."""

from drifter.missions.scenario import *  # noqa: F403
from drifter.missions.scenario import __all__  # noqa: F401
