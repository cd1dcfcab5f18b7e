"""The code lives in :mod:`drifter.missions.mission` now; this module re-exports its public names."""

from drifter.missions.mission import *  # noqa: F403
from drifter.missions.mission import __all__  # noqa: F401
