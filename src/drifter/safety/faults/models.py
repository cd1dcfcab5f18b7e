"""The fault models: what goes wrong with a drifter's actuator, buoyancy and sensors.

Every fault starts at its ``onset`` [s] (the drifter's clock) and lasts to the end of
the run. Plant faults change what the devices do with the target and the force on
the drifter (:class:`Actuation`, applied by :class:`drifter.safety.faults.Hardware`); sensor
faults change the readings after the sensor models of :mod:`drifter.sensors`
(applied by :class:`drifter.safety.faults.FaultySensors`). Random faults are seeded; a run's seed
reseeds them on the run's streams of its faults (:mod:`drifter.seeding`).

Plant faults
------------
:class:`PumpFault`
    The pump's rate times ``factor`` (0: dead, the pump moves no oil; 0.5: weak).
:class:`ValveStuck`
    ``"closed"``: the valve never opens. ``"open"``: it never closes: oil flows back
    into the bladder at the valve's rate ``f(d)`` whenever the pump is off, and against
    the pump while it runs (the pump nets ``k_p - f(d)``; where that is not positive
    the valve wins). Applied sample by sample: the valve's rate is taken at the depth at
    the start of the sample, and a pump that reached its target lets the valve leak
    from the next sample on.
:class:`OilLeak`
    Buoyancy lost at ``rate`` [N/h], unseen by the flow sensor (oil weeping past a
    seal): a downward force growing linearly from the onset, a neutral point drifting
    by ``rate / k_uF`` units an hour.
:class:`BatteryDrain`
    The pump slows as the battery runs down: its rate falls linearly from full at the
    onset to ``floor`` of it after ``life`` s, and stays there.

Sensor faults
-------------
:class:`PressureStuck`
    The depth reading stays at its value at the onset (the first finite one from then).
:class:`PressureDrift`
    The depth reading drifts by ``rate`` [m/h] from the onset (positive reads deeper).
:class:`PressureSpikes`
    A spike of ``+-size`` [m] with probability ``rate`` per reading (seeded; reseeded by
    a run's seed).
:class:`PressureSilent`
    No depth reading at all (NaN).
:class:`FlowDead`
    The flow sensor stops counting: the actuator reading stays at its value at the onset.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from drifter.seeding import generator
from drifter.sensors import Readings

__all__ = [
    "Actuation",
    "BatteryDrain",
    "Fault",
    "FlowDead",
    "OilLeak",
    "PlantFault",
    "PressureDrift",
    "PressureSilent",
    "PressureSpikes",
    "PressureStuck",
    "PumpFault",
    "SensorFault",
    "ValveStuck",
]


def _check(name: str, value: float, low: float = 0.0, high: float = math.inf) -> float:
    value = float(value)
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"fault option {name!r} must be finite and within [{low:g}, {high:g}], "
                         f"got {value!r}")
    return value


@dataclass(frozen=True)
class Actuation:
    """What the plant faults make of the devices and the force at one time.

    Attributes
    ----------
    pump : float
        Pump rate as a fraction of ``k_p`` (1 healthy, 0 dead).
    valve : str
        ``"ok"``, ``"open"`` (stuck open) or ``"closed"`` (stuck closed).
    load : float
        Extra downward force [N] (buoyancy lost).
    """

    pump: float = 1.0
    valve: str = "ok"
    load: float = 0.0


@dataclass
class Fault:
    """Base of every fault: its onset and how it describes itself.

    Attributes
    ----------
    onset : float
        Time [s] from which the fault acts.
    """

    name: ClassVar[str] = "fault"
    onset: float = 0.0

    def __post_init__(self) -> None:
        self.onset = _check("onset", self.onset)

    def settings(self) -> dict[str, Any]:
        """The fault's name and every option (its run-time state left out)."""
        options = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        return {"name": self.name, **options}


@dataclass
class PlantFault(Fault, ABC):
    """A fault of the actuator or the buoyancy: :meth:`apply` changes the :class:`Actuation`."""

    @abstractmethod
    def apply(self, t: float, actuation: Actuation) -> Actuation:
        """The actuation at ``t`` [s] (at or after the onset) with this fault."""


@dataclass
class SensorFault(Fault, ABC):
    """A fault of a sensor: :meth:`corrupt` changes the readings; :meth:`reset` before a run."""

    def reset(self) -> None:  # noqa: B027 - most sensor faults keep no state
        """Forget the state of the last run (held values, random sequence)."""

    @abstractmethod
    def corrupt(self, t: float, readings: Readings) -> Readings:
        """The readings at ``t`` [s] (at or after the onset) with this fault."""


@dataclass
class _Held(SensorFault):
    """A reading of ``channel`` held at its first finite value from the onset."""

    channel: ClassVar[str] = "depth"
    _held: float = field(default=math.nan, init=False, repr=False)

    def reset(self) -> None:
        self._held = math.nan

    def corrupt(self, t: float, readings: Readings) -> Readings:
        if math.isnan(self._held):
            self._held = getattr(readings, self.channel)
        return dataclasses.replace(readings, **{self.channel: self._held})


@dataclass
class PumpFault(PlantFault):
    """The pump at ``factor`` of its rate (0: dead)."""

    name: ClassVar[str] = "pump"
    factor: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.factor = _check("factor", self.factor, high=1.0)

    def apply(self, t: float, actuation: Actuation) -> Actuation:
        return dataclasses.replace(actuation, pump=actuation.pump * self.factor)


@dataclass
class ValveStuck(PlantFault):
    """The valve stuck ``"open"`` or ``"closed"``."""

    name: ClassVar[str] = "valve"
    state: str = "closed"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.state not in ("open", "closed"):
            raise ValueError(f"fault option 'state' must be 'open' or 'closed', got {self.state!r}")

    def apply(self, t: float, actuation: Actuation) -> Actuation:
        return dataclasses.replace(actuation, valve=self.state)


@dataclass
class OilLeak(PlantFault):
    """Buoyancy lost at ``rate`` [N/h] from the onset."""

    name: ClassVar[str] = "leak"
    rate: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.rate = _check("rate", self.rate, low=-math.inf)

    def apply(self, t: float, actuation: Actuation) -> Actuation:
        return dataclasses.replace(actuation, load=actuation.load + self.rate * (t - self.onset) / 3600.0)


@dataclass
class BatteryDrain(PlantFault):
    """The pump's rate falling linearly to ``floor`` of it over ``life`` [s] from the onset."""

    name: ClassVar[str] = "battery"
    life: float = 600.0
    floor: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.life = _check("life", self.life, low=1e-9)
        self.floor = _check("floor", self.floor, high=1.0)

    def apply(self, t: float, actuation: Actuation) -> Actuation:
        left = max(self.floor, 1.0 - (t - self.onset) / self.life)
        return dataclasses.replace(actuation, pump=actuation.pump * left)


@dataclass
class PressureStuck(_Held):
    """The depth reading held at its first finite value from the onset."""

    name: ClassVar[str] = "pressure-stuck"
    channel: ClassVar[str] = "depth"


@dataclass
class PressureDrift(SensorFault):
    """The depth reading drifting by ``rate`` [m/h] from the onset."""

    name: ClassVar[str] = "pressure-drift"
    rate: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.rate = _check("rate", self.rate, low=-math.inf)

    def corrupt(self, t: float, readings: Readings) -> Readings:
        return Readings(readings.depth + self.rate * (t - self.onset) / 3600.0, readings.actuator)


@dataclass
class PressureSpikes(SensorFault):
    """Spikes of ``+-size`` [m] with probability ``rate`` per reading, seeded by ``seed``.

    Drawn from ``default_rng(seed)``, or, reseeded on a run's stream (:meth:`reseeded`),
    from ``default_rng(child(stream, seed))`` (:func:`drifter.seeding.generator`).

    Attributes
    ----------
    rate : float
        Probability of a spike, per reading.
    size : float
        Magnitude of a spike [m], sign random.
    seed : int
        Seed of the spikes (their base on a run's stream).
    """

    name: ClassVar[str] = "pressure-spikes"
    rate: float = 0.05
    size: float = 2.0
    seed: int = 0
    _rng: Any = field(default=None, init=False, repr=False)
    _stream: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.rate = _check("rate", self.rate, high=1.0)
        self.size = _check("size", self.size)
        self.reset()

    def reseeded(self, stream: np.random.SeedSequence | None) -> PressureSpikes:
        """The same fault drawing from a run's ``stream`` (``seed`` as its base); ``None``: its own."""
        new = dataclasses.replace(self)
        new._stream = stream
        new.reset()
        return new

    def reset(self) -> None:
        self._rng = generator(self.seed, self._stream)

    def corrupt(self, t: float, readings: Readings) -> Readings:
        if self._rng.random() >= self.rate:
            return readings
        sign = 1.0 if self._rng.random() < 0.5 else -1.0
        return Readings(readings.depth + sign * self.size, readings.actuator)


@dataclass
class PressureSilent(SensorFault):
    """No depth reading (NaN) from the onset."""

    name: ClassVar[str] = "pressure-silent"

    def corrupt(self, t: float, readings: Readings) -> Readings:
        return Readings(math.nan, readings.actuator)


@dataclass
class FlowDead(_Held):
    """The actuator reading held at its first finite value from the onset."""

    name: ClassVar[str] = "flow-dead"
    channel: ClassVar[str] = "actuator"
