"""Seeds of a run: one :class:`numpy.random.SeedSequence`, and a stream of it for each random part.

A run seeded by ``seed`` (an integer >= 0) has one sequence, :func:`run_sequence`
(``SeedSequence(seed)``). Each random part of the run draws from its own child of it,
:func:`child`, keyed by the part's name:

- the plant's perturbation (a campaign's drifter): ``child(run, "perturb", parameter)``,
  one stream a parameter;
- the sensors' noise (:class:`~drifter.sensors.Sensors`): ``child(run, "sensors")``;
- each random water model (:class:`~drifter.sea.Turbulence`): ``child(run, "sea", model,
  rank)``;
- each random fault (:class:`~drifter.safety.faults.models.PressureSpikes`): ``child(run,
  "faults", fault, rank)``.

``model`` is the water model's name in a scenario file (``"turbulence"``), ``fault`` the
fault's name (``"pressure-spikes"``), ``rank`` the part's place among the parts of its
name in the run (0 for the first turbulence, 1 for a second). A child is the run's
sequence with the part's key appended to its spawn key (a name by the CRC-32 of its UTF-8
bytes, :func:`key`), which NumPy makes a stream independent of every other key's. So a
part's draws depend on the run's seed and the part's name alone: adding a part (a fault,
another water model, a perturbed parameter) leaves the draws of the others as they were.

Each random component keeps its own integer ``seed``, its **base**, as files and
configurations set it (``seed = 1`` in a scenario's turbulence). Alone it draws from
``default_rng(seed)``, as it always has. Given a stream (its ``reseeded(stream)`` method,
a copy), it draws from ``child(stream, seed)``: the run's seed combined with its own, so
two turbulences of other seeds draw other water in the same run. :func:`generator` is that
rule. The same run seed and the same base seeds give the same run bit for bit; another run
seed draws another sea, other noise, other faults and another drifter.

:func:`seed_run` reseeds a run's parts at once; a part without a ``reseeded`` method (a
wave, a dead pump) draws nothing and is passed on as it is.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

__all__ = ["FAULTS", "PERTURB", "SEA", "SENSORS", "SeededRun", "child", "generator", "key", "reseed_each",
           "run_sequence", "seed_run"]

# The names of a run's parts (see the module docstring).
PERTURB = "perturb"
SENSORS = "sensors"
SEA = "sea"
FAULTS = "faults"

Seed = int | np.random.SeedSequence


def run_sequence(seed: Seed) -> np.random.SeedSequence:
    """The run's sequence: ``SeedSequence(seed)`` for an integer ``seed`` >= 0, a sequence as it is."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"a run's seed must be an integer >= 0, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def key(name: str | int) -> int:
    """A part's key in a spawn key: the CRC-32 of a name's UTF-8 bytes, an integer >= 0 as it is."""
    if isinstance(name, str):
        return zlib.crc32(name.encode())
    if isinstance(name, (bool, np.bool_)) or not isinstance(name, (int, np.integer)) or name < 0:
        raise ValueError(f"a part's key is a name or an integer >= 0, got {name!r}")
    return int(name)


def child(parent: Seed, *names: str | int) -> np.random.SeedSequence:
    """The stream of the part ``names`` of ``parent`` (a sequence, or a run's seed).

    ``SeedSequence(parent.entropy, spawn_key=parent.spawn_key + keys)``, ``keys`` the
    :func:`key` of each name: the same names give the same stream, others an independent one.
    """
    parent = run_sequence(parent)
    return np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, *map(key, names)),
                                  pool_size=parent.pool_size)


def generator(seed: int, stream: np.random.SeedSequence | None = None) -> np.random.Generator:
    """The generator of a component of base seed ``seed``: ``default_rng(seed)`` alone,
    ``default_rng(child(stream, seed))`` on a run's ``stream``."""
    return np.random.default_rng(seed if stream is None else child(stream, seed))


def reseed_each(parts: Sequence[Any], stream: np.random.SeedSequence,
                name: Callable[[Any], str]) -> list[Any]:
    """``parts`` with each random one reseeded on ``child(stream, name(part), rank)``.

    ``rank`` counts the parts of that name before it; a part without a ``reseeded`` method
    is kept as it is (the same object).
    """
    seen: dict[str, int] = {}
    out = []
    for part in parts:
        reseeded = getattr(part, "reseeded", None)
        if reseeded is None:
            out.append(part)
            continue
        label = name(part)
        rank = seen[label] = seen.get(label, -1) + 1
        out.append(reseeded(child(stream, label, rank)))
    return out


class SeededRun(NamedTuple):
    """A run's parts reseeded by :func:`seed_run` (each ``None`` where none was given)."""

    sensors: Any
    sea: Any
    faults: list[Any] | None


def seed_run(seed: Seed, *, sensors: Any = None, sea: Any = None,
             faults: Sequence[Any] | None = None) -> SeededRun:
    """The run's sensors, sea and faults, each random part on its stream of the run's ``seed``.

    Parameters
    ----------
    seed : int or SeedSequence
        The run's seed (an integer >= 0) or its sequence.
    sensors : Sensors, optional
        Reseeded on ``child(run, "sensors")``.
    sea : Sea, optional
        Its random water models reseeded on ``child(run, "sea", model, rank)``.
    faults : sequence of Fault, optional
        Its random faults reseeded on ``child(run, "faults", fault, rank)``.

    Returns
    -------
    SeededRun
        Copies of the random parts; what draws nothing is the object given.
    """
    run = run_sequence(seed)
    return SeededRun(
        None if sensors is None else sensors.reseeded(child(run, SENSORS)),
        None if sea is None else sea.reseeded(child(run, SEA)),
        None if faults is None else reseed_each(faults, child(run, FAULTS), lambda f: f.name),
    )
