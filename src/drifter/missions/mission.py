"""Missions as data: a setpoint profile of holds and ramps, and isopycnal keeping.

A mission is a list of segments run in order. Each segment holds a target for
``duration`` s, reached from the previous one either at once (a step) or along a linear
ramp of ``ramp`` s. A target is a depth [m] (``depth``), or a density surface
(``isopycnal``: a potential density [kg/m^3], whose depth heaves with the water: the
pilot is told its current depth, as a CTD reading through a known profile would give it).
``repeat`` repeats the whole list. A segment may give its ``start`` time [s] (on the first
pass); a start earlier than the previous segment's end is an overlap and refused.
``timeout`` [s], optional, is the mission's time limit on a real drifter (``drifter run``
hands it to the safety supervisor as its ``mission_time``).

TOML::

    [mission]
    name = "staircase"
    repeat = 1                         # optional
    timeout = 7200.0                   # optional: the supervisor ends the mission then [s]
    segments = [
      {depth = 1.0, duration = 300.0},
      {depth = 10.0, duration = 600.0, ramp = 60.0},
      {isopycnal = 1025.63, duration = 1800.0},
    ]

:func:`named_missions` lists the built-in missions (``drifter scenario --list`` shows
them within scenarios).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drifter.io import read_toml
from drifter.params import DrifterParams

__all__ = ["MAX_MISSION_SEGMENTS", "MISSIONS", "Mission", "Segment", "load_mission", "mission_names"]

# The most segments a mission may run, over all its repeats: its schedule is a list of
# them. 100,000 is a 10 min yoyo leg for two years; a billion repeats grew memory at 50 MB/s.
MAX_MISSION_SEGMENTS = 100_000

_SEGMENT_KEYS = ("depth", "isopycnal", "duration", "ramp", "start")
_MISSION_KEYS = ("name", "segments", "repeat", "description", "timeout")


@dataclass(frozen=True)
class Segment:
    """One segment of a mission.

    Attributes
    ----------
    duration : float
        Time [s] from the segment's start to the next segment's.
    depth : float or None
        Target depth [m].
    isopycnal : float or None
        Target potential density [kg/m^3] (exactly one of ``depth``, ``isopycnal``).
    ramp : float
        Time [s] over which the target moves linearly from the previous one (0: a step).
    start : float or None
        Start time [s]; None: at the previous segment's end.
    """

    duration: float
    depth: float | None = None
    isopycnal: float | None = None
    ramp: float = 0.0
    start: float | None = None

    def __post_init__(self) -> None:
        if (self.depth is None) == (self.isopycnal is None):
            raise ValueError("a mission segment needs exactly one of 'depth' and 'isopycnal'")
        for key in ("duration", "depth", "isopycnal", "ramp", "start"):
            value = getattr(self, key)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"mission segment: {key!r} must be a finite number, got {value!r}")
            object.__setattr__(self, key, float(value))
        if self.duration <= 0:
            raise ValueError(f"mission segment: 'duration' must be > 0 s, got {self.duration!r}")
        if self.depth is not None and self.depth < 0:
            raise ValueError(f"mission segment: 'depth' must be >= 0 m (positive down), got {self.depth!r}")
        if not 0 <= self.ramp <= self.duration:
            raise ValueError(f"mission segment: 'ramp' must be in [0, duration], got {self.ramp!r}")
        if self.start is not None and self.start < 0:
            raise ValueError(f"mission segment: 'start' must be >= 0 s, got {self.start!r}")


@dataclass(frozen=True)
class Mission:
    """A named list of segments (see the module docstring).

    Attributes
    ----------
    segments : tuple of Segment
    name : str
    repeat : int
        How many times the segments run.
    description : str
    timeout : float or None
        The mission's time limit [s] on a real drifter (None: the supervisor's default).
    """

    segments: tuple[Segment, ...]
    name: str = "mission"
    repeat: int = 1
    description: str = ""
    timeout: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "segments", tuple(self.segments))
        if not self.segments:
            raise ValueError(f"mission {self.name!r} has no segments")
        if isinstance(self.repeat, bool) or not isinstance(self.repeat, int) or self.repeat < 1:
            raise ValueError(f"mission {self.name!r}: 'repeat' must be an integer >= 1, got {self.repeat!r}")
        if self.repeat * len(self.segments) > MAX_MISSION_SEGMENTS:
            raise ValueError(f"mission {self.name!r}: 'repeat' = {self.repeat:,} of {len(self.segments)} "
                             f"segment(s) runs more than {MAX_MISSION_SEGMENTS:,} segments "
                             "(drifter.missions.mission.MAX_MISSION_SEGMENTS)")
        if self.timeout is not None:
            if isinstance(self.timeout, bool) or not (isinstance(self.timeout, (int, float))
                                                      and math.isfinite(self.timeout) and self.timeout > 0):
                raise ValueError(f"mission {self.name!r}: 'timeout' must be a positive number of seconds, "
                                 f"got {self.timeout!r}")
            object.__setattr__(self, "timeout", float(self.timeout))
        self.schedule()  # refuses overlaps

    def schedule(self) -> list[tuple[float, Segment]]:
        """Every segment run, with its start time [s], over all repeats."""
        out, end = [], 0.0
        for n in range(self.repeat):
            for i, seg in enumerate(self.segments):
                if seg.start is not None and n == 0:
                    if seg.start < end - 1e-9:
                        raise ValueError(f"mission {self.name!r}: segment {i} starts at {seg.start:g} s, "
                                         f"before the previous one ends ({end:g} s): overlapping times")
                    start = seg.start
                else:
                    start = end
                out.append((start, seg))
                end = start + seg.duration
        return out

    @property
    def duration(self) -> float:
        """Total time [s]."""
        start, seg = self.schedule()[-1]
        return start + seg.duration

    @property
    def deepest(self) -> float | None:
        """The deepest depth target [m] (None if every target is a density surface)."""
        depths = [s.depth for s in self.segments if s.depth is not None]
        return max(depths) if depths else None

    @property
    def needs_sea(self) -> bool:
        """Some target is a density surface (the setpoint needs a sea with a profile)."""
        return any(s.isopycnal is not None for s in self.segments)

    def setpoint(self, sea: object | None = None, d0: float = 0.0,
                 params: DrifterParams | None = None) -> Callable[[float], float]:
        """The setpoint ``r(t)`` [m] for :func:`drifter.simulate`.

        ``sea`` (a :class:`drifter.sea.Sea` with a profile) resolves isopycnal targets;
        ``d0`` [m] is where the first ramp starts; ``params.max_depth`` bounds the depths.
        """
        if self.needs_sea and getattr(sea, "profile", None) is None:
            raise ValueError(f"mission {self.name!r} keeps an isopycnal: it needs a sea with a density "
                             "profile")
        limit = (params or DrifterParams()).max_depth
        for _, seg in self.schedule():
            if seg.depth is not None and seg.depth > limit:
                raise ValueError(f"mission {self.name!r}: depth {seg.depth:g} m is beyond the drifter's "
                                 f"rated depth (max_depth = {limit:g} m)")
        schedule = self.schedule()
        starts = np.array([s for s, _ in schedule])

        def target(seg: Segment, t: float) -> float:
            return seg.depth if seg.depth is not None else sea.isopycnal_depth(t, seg.isopycnal)

        def r(t: float) -> float:
            i = max(int(np.searchsorted(starts, t, side="right")) - 1, 0)
            start, seg = schedule[i]
            goal = target(seg, t)
            if seg.ramp > 0.0 and t < start + seg.ramp:
                before = d0 if i == 0 else target(schedule[i - 1][1], start)
                return before + (goal - before) * (t - start) / seg.ramp
            return goal

        return r

    def to_dict(self) -> dict[str, Any]:
        """The mission as a ``[mission]`` table (the inverse of :meth:`from_mapping`)."""
        segments = [{k: v for k, v in vars(s).items() if v is not None and not (k == "ramp" and v == 0)}
                    for s in self.segments]
        out = {"name": self.name, "repeat": self.repeat, "description": self.description,
               "segments": segments}
        return out if self.timeout is None else {**out, "timeout": self.timeout}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], name: str | None = None) -> Mission:
        """A mission from a ``[mission]`` table; unknown keys are a ``ValueError``."""
        unknown = sorted(set(values) - set(_MISSION_KEYS))
        if unknown:
            raise ValueError(f"mission: unknown key(s) {unknown}; known: {list(_MISSION_KEYS)}")
        raw = values.get("segments")
        if not isinstance(raw, Sequence) or isinstance(raw, (str, bytes)):
            raise ValueError("mission: 'segments' must be an array of tables "
                             "(e.g. segments = [{depth = 10.0, duration = 600.0}])")
        segments = []
        for i, seg in enumerate(raw):
            if not isinstance(seg, Mapping):
                raise ValueError(f"mission: segment {i} must be a table, got {seg!r}")
            bad = sorted(set(seg) - set(_SEGMENT_KEYS))
            if bad:
                raise ValueError(f"mission: segment {i} has unknown key(s) {bad}; "
                                 f"known: {list(_SEGMENT_KEYS)}")
            if "duration" not in seg:
                raise ValueError(f"mission: segment {i} needs a 'duration' [s]")
            try:
                segments.append(Segment(**seg))
            except ValueError as exc:
                raise ValueError(f"mission: segment {i}: {exc}") from None
        return cls(tuple(segments), str(values.get("name", name or "mission")), values.get("repeat", 1),
                   str(values.get("description", "")), values.get("timeout"))


def _hold(depth: float, duration: float, ramp: float = 0.0) -> Segment:
    return Segment(duration, depth=depth, ramp=ramp)


MISSIONS: dict[str, Mission] = {
    "staircase": Mission((_hold(1.0, 300.0), _hold(10.0, 600.0), _hold(15.0, 600.0), _hold(1.0, 600.0),
                          _hold(0.0, 300.0)), "staircase",
                         description="1 -> 10 -> 15 -> 1 -> 0 m, steps held 5-10 min"),
    "yoyo": Mission((_hold(30.0, 600.0), _hold(5.0, 600.0)), "yoyo", repeat=6,
                    description="6 x [30 m for 600 s, 5 m for 600 s]"),
    "hold-10m-5h": Mission((_hold(10.0, 18000.0),), "hold-10m-5h", description="5 h at 10 m"),
    "hold-10m-1h": Mission((_hold(10.0, 4200.0),), "hold-10m-1h",
                           description="10 m for 70 min (10 min to arrive and settle, an hour of hold)"),
    "hold-10m-24h": Mission((_hold(10.0, 86400.0),), "hold-10m-24h", description="24 h at 10 m"),
}


def mission_names() -> list[str]:
    """Names of the built-in missions."""
    return list(MISSIONS)


def load_mission(source: str | Path | Mapping[str, Any]) -> Mission:
    """A mission by name (:data:`MISSIONS`), from a TOML file with a ``[mission]`` table, or a mapping."""
    if isinstance(source, Mapping):
        return Mission.from_mapping(source)
    if isinstance(source, str) and source in MISSIONS:
        return MISSIONS[source]
    path = Path(source)
    if not path.exists():
        raise ValueError(f"unknown mission {str(source)!r}: not a built-in ({mission_names()}) nor a file")
    data = read_toml(path)
    if "mission" not in data:
        raise ValueError(f"{path}: no [mission] table")
    try:
        return Mission.from_mapping(data["mission"], name=path.stem)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
