"""The code lives in :mod:`drifter.missions.mission` now; this module re-exports its public names."""

from drifter.missions.mission import (
    MAX_MISSION_SEGMENTS,
    MISSIONS,
    Mission,
    Segment,
    load_mission,
    mission_names,
)

__all__ = [
    "MAX_MISSION_SEGMENTS",
    "MISSIONS",
    "Mission",
    "Segment",
    "load_mission",
    "mission_names",
]
