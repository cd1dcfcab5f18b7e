"""What a drifter measures: a pressure sensor for depth and a flow sensor for the bladder.

A real drifter has no velocity sensor. Its computer reads a depth (from pressure) and an
actuator setting (from a flow sensor or the bladder's volume), each with the faults of a
real instrument. A :class:`Sensors` object turns the true state into those readings,
sample by sample, seeded and reproducible; :func:`drifter.simulate` applies it between the
plant and the pilot. Its ``seed`` alone fixes its draws; a run's seed reseeds it on the run's
stream of the sensors (:meth:`Sensors.reseeded`, :mod:`drifter.seeding`).

Pressure sensor (:class:`PressureSensor`), applied in this order to the true depth ``d``
(the state's ``x[0]``; :func:`drifter.simulate` gives it the pressure depth ``p / (rho g)``
at the drifter, :meth:`drifter.sea.Sea.pressure_depth`, which under surface waves is not
the depth below the moving surface):

1. bias ``bias`` [m] and a slow drift ``drift`` [m/h] (zero offset, ageing);
2. a spike with probability ``spike_rate`` per reading, of ``+-spike_size`` [m]
   (electrical glitches, a bubble);
3. white Gaussian noise of std ``noise`` [m];
4. quantization to ``quantum`` [m] (the converter's resolution);
5. a latency of ``latency`` samples (the reading is that of ``latency`` samples ago);
6. a dropout with probability ``dropout`` per reading: the reading is NaN (missing).

Flow sensor (:class:`FlowSensor`), on the true actuator ``u``: a scale error
``scale`` (the reading is ``scale * u``), white noise of std ``noise`` [unit],
quantization to ``quantum`` [unit], dropouts like the pressure sensor's.

Defaults: :meth:`Sensors.ideal` reads the truth; :meth:`Sensors.default` is a typical
small drifter: 1 cm depth noise (a Bar30-class pressure sensor at 1 Hz), 2 mm
quantization (its 0.2 mbar resolution), 0.5 unit flow noise, every other fault off. The
magnitudes of a particular instrument are assumptions to set from its datasheet.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from drifter.seeding import generator

__all__ = ["FlowSensor", "PressureSensor", "Readings", "Sensors"]


def _check(name: str, value: float, low: float = 0.0, high: float = math.inf) -> float:
    value = float(value)
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"sensor option {name!r} must be finite and within [{low:g}, {high:g}], "
                         f"got {value!r}")
    return value


def _quantize(value: float, quantum: float) -> float:
    return value if quantum <= 0.0 else quantum * round(value / quantum)


@dataclass(frozen=True)
class PressureSensor:
    """Depth from pressure, with its faults (see the module docstring for the order).

    Attributes
    ----------
    noise : float
        White noise std [m].
    quantum : float
        Resolution [m]; 0 for none.
    bias : float
        Constant offset [m] (positive reads deeper).
    drift : float
        Offset growth [m/h].
    latency : int
        Delay [samples].
    dropout : float
        Probability of a missing reading (NaN), per reading.
    spike_rate : float
        Probability of a spike, per reading.
    spike_size : float
        Magnitude of a spike [m], sign random.
    """

    noise: float = 0.0
    quantum: float = 0.0
    bias: float = 0.0
    drift: float = 0.0
    latency: int = 0
    dropout: float = 0.0
    spike_rate: float = 0.0
    spike_size: float = 2.0

    def __post_init__(self) -> None:
        for name in ("noise", "quantum", "spike_size"):
            object.__setattr__(self, name, _check(name, getattr(self, name)))
        for name in ("dropout", "spike_rate"):
            object.__setattr__(self, name, _check(name, getattr(self, name), high=1.0))
        for name in ("bias", "drift"):
            object.__setattr__(self, name, _check(name, getattr(self, name), low=-math.inf))
        if isinstance(self.latency, bool) or int(self.latency) != self.latency or self.latency < 0:
            raise ValueError(f"sensor option 'latency' must be an integer >= 0, got {self.latency!r}")
        object.__setattr__(self, "latency", int(self.latency))

    def corrupt(self, t: float, depth: float, rng: np.random.Generator) -> float:
        """The reading before latency and dropout: bias, drift, spike, noise, quantization."""
        value = depth + self.bias + self.drift * t / 3600.0
        if self.spike_rate and rng.random() < self.spike_rate:
            value += self.spike_size * (1.0 if rng.random() < 0.5 else -1.0)
        if self.noise:
            value += self.noise * rng.standard_normal()
        return _quantize(value, self.quantum)


@dataclass(frozen=True)
class FlowSensor:
    """The actuator setting read by a flow sensor.

    Attributes
    ----------
    noise : float
        White noise std [unit].
    scale : float
        Scale factor of the reading (1: exact; 1.03: reads 3 % high).
    quantum : float
        Resolution [unit]; 0 for none.
    dropout : float
        Probability of a missing reading (NaN), per reading.
    """

    noise: float = 0.0
    scale: float = 1.0
    quantum: float = 0.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", _check("noise", self.noise))
        object.__setattr__(self, "quantum", _check("quantum", self.quantum))
        object.__setattr__(self, "scale", _check("scale", self.scale, low=1e-6))
        object.__setattr__(self, "dropout", _check("dropout", self.dropout, high=1.0))

    def corrupt(self, actuator: float, rng: np.random.Generator) -> float:
        value = self.scale * actuator
        if self.noise:
            value += self.noise * rng.standard_normal()
        return _quantize(value, self.quantum)


@dataclass(frozen=True)
class Readings:
    """One sample's readings: ``depth`` [m] and ``actuator`` [unit]; NaN where missing."""

    depth: float
    actuator: float


@dataclass
class Sensors:
    """The drifter's sensors, seeded: ``read(t, x)`` gives the readings of the true state ``x``.

    Parameters
    ----------
    pressure : PressureSensor
    flow : FlowSensor
    seed : int
        Seed of the random faults (their base on a run's stream); :meth:`reset` restarts the
        same sequence.
    stream : numpy.random.SeedSequence, optional
        A run's stream of the sensors (:meth:`reseeded`): the draws are then
        ``default_rng(child(stream, seed))`` (:func:`drifter.seeding.generator`); none:
        ``default_rng(seed)``.
    """

    pressure: PressureSensor = field(default_factory=PressureSensor)
    flow: FlowSensor = field(default_factory=FlowSensor)
    seed: int = 0
    stream: np.random.SeedSequence | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.reset()

    @classmethod
    def ideal(cls) -> Sensors:
        """Readings equal to the truth."""
        return cls()

    @classmethod
    def default(cls, seed: int = 0) -> Sensors:
        """A typical small drifter: 1 cm depth noise, 2 mm resolution, 0.5 unit flow noise."""
        return cls(PressureSensor(noise=0.01, quantum=0.002), FlowSensor(noise=0.5), seed)

    @classmethod
    def from_mapping(cls, values: dict[str, Any], base: Sensors | None = None) -> Sensors:
        """``base`` (default :meth:`default`) with the options of ``values`` replaced.

        ``values`` has optional tables ``pressure`` and ``flow`` (fields of
        :class:`PressureSensor`, :class:`FlowSensor`) and ``seed``; ``{"ideal": true}``
        starts from :meth:`ideal`. An unknown key is a ``ValueError``.
        """
        values = dict(values)
        base = cls.ideal() if values.pop("ideal", False) else (base or cls.default())
        unknown = sorted(set(values) - {"pressure", "flow", "seed"})
        if unknown:
            raise ValueError(f"sensors: unknown key(s) {unknown}; known: pressure, flow, seed, ideal")
        parts = {}
        for key, part in (("pressure", base.pressure), ("flow", base.flow)):
            given = dict(values.get(key, {}))
            bad = sorted(set(given) - set(asdict(part)))
            if bad:
                raise ValueError(f"sensors.{key}: unknown option(s) {bad}; known: {', '.join(asdict(part))}")
            parts[key] = replace(part, **given)
        return cls(parts["pressure"], parts["flow"], int(values.get("seed", base.seed)))

    def with_seed(self, seed: int) -> Sensors:
        """The same sensors with another (base) seed."""
        return replace(self, seed=seed)

    def reseeded(self, stream: np.random.SeedSequence | None) -> Sensors:
        """The same sensors drawing from a run's ``stream`` (with their seed as its base).

        ``None``: their own seed's draws again. See :mod:`drifter.seeding`.
        """
        return replace(self, stream=stream)

    def reset(self) -> None:
        """Restart the random sequence and empty the latency buffer."""
        self._rng = generator(self.seed, self.stream)
        self._delay: deque[float] = deque()

    def read(self, t: float, x: Any) -> Readings:
        """The readings at time ``t`` [s] of the true state ``x = [d, v, u]``."""
        p, f = self.pressure, self.flow
        depth = p.corrupt(t, float(x[0]), self._rng)
        self._delay.append(depth)
        if len(self._delay) > p.latency + 1:
            self._delay.popleft()
        depth = self._delay[0]  # latency samples ago (the first reading until then)
        actuator = f.corrupt(float(x[2]), self._rng)
        if p.dropout and self._rng.random() < p.dropout:
            depth = math.nan
        if f.dropout and self._rng.random() < f.dropout:
            actuator = math.nan
        return Readings(depth, actuator)

    def settings(self) -> dict[str, Any]:
        """Every option, for a result's metadata."""
        return {"pressure": asdict(self.pressure), "flow": asdict(self.flow), "seed": self.seed}
