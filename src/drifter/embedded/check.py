"""An exported pilot checked: the C against the Python pilot on the host, and on the STM32F405.

:func:`python_pilot` rebuilds the Python pilot an exported directory was generated from
(its manifest's effective options); :func:`check` records the readings of a closed-loop
run of it (a dive and hold, :mod:`drifter.embedded.readings`), replays them into the C
pilot built on the host and, when the cross tools are installed, on the emulated
STM32F405 (:mod:`drifter.embedded.target`), and reports the differences and the costs.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drifter.embedded import _MANIFEST, load
from drifter.embedded.readings import DIVE, record, replay
from drifter.embedded.target import CORE_HZ
from drifter.energy import starts_per_hour
from drifter.metrics import steady_rmse
from drifter.params import DrifterParams
from drifter.pilot import Pilot, make_pilot

__all__ = ["CheckReport", "ClosedLoop", "check", "closed_loop", "python_pilot", "rounding_spread"]

# The closed-loop comparison: a dive to 10 m, its hold scored from 600 s on, for an hour.
_DIVE, _ARRIVED, _HOLD = 10.0, 600.0, 3600.0


def python_pilot(directory: str | os.PathLike) -> Pilot:
    """The Python pilot whose C ``directory`` holds (rebuilt from its manifest's options)."""
    path = Path(directory) / _MANIFEST
    if not path.exists():
        raise FileNotFoundError(f"{directory} holds no exported pilot (no {_MANIFEST}): write one with "
                                "drifter export-c --controller NAME --out DIR")
    manifest = json.loads(path.read_text())
    s = manifest["settings"]
    controller = {k: v for k, v in s["controller"].items() if k not in ("name",)}
    estimator = {k: v for k, v in s["estimator"].items() if k not in ("name",)}
    pilot_options = {k: s[k] for k in ("follow", "deadband", "deadband_range", "pulse_factor")}
    hold = s["hold"] if s["hold"] is not False else False
    pilot = make_pilot(s["controller"]["name"], DrifterParams.from_dict(manifest["params"]),
                       estimator=s["estimator"]["name"], hold=hold, estimator_options=estimator,
                       pilot_options=pilot_options, **controller)
    if pilot.settings() != s:
        raise ValueError(f"{directory}: the manifest's pilot could not be rebuilt exactly")
    return pilot


@dataclass
class CheckReport:
    """What :func:`check` measured.

    Attributes
    ----------
    name, precision : str
    samples : int
        Readings replayed.
    host_vs_python : float
        Largest difference [unit] of the host-built C pilot's targets from the Python pilot's.
    target : object or None
        The STM32F405 run's :class:`~drifter.embedded.target.TargetReport` (None: the tools
        are missing, ``missing`` says which).
    """

    name: str
    precision: str
    samples: int
    host_vs_python: float
    target: Any = None
    missing: str = ""
    notes: list[str] = field(default_factory=list)

    closed: ClosedLoop | None = None
    arrival: int = 0

    def phases(self) -> dict[str, tuple[float, float]]:
        """The target's instructions per step, ``(median, max)``, in the dive (until the depth
        reading first comes within 0.1 m of the setpoint: ``arrival``) and in the hold after it."""
        steps = np.asarray(self.target.instructions, float)
        parts = {"dive": steps[: self.arrival], "hold": steps[self.arrival:]}
        return {name: (float(np.median(x)), float(np.max(x))) for name, x in parts.items() if x.size}

    def lines(self) -> list[str]:
        out = [f"pilot {self.name} ({self.precision}), {self.samples} recorded samples",
               f"  host C vs Python: largest difference {self.host_vs_python:.3g} unit"]
        if self.target is None:
            out.append(f"  STM32F405 (QEMU netduinoplus2): not run: {self.missing}")
        else:
            out += [f"  {line}" for line in self.target.lines()]
            for name, (m, x) in self.phases().items():
                where = f"{'to' if name == 'dive' else 'from'} step {self.arrival}"
                out.append(f"    {name} ({where}): median {m:,.0f}, max {x:,.0f} instructions "
                           f"({m / CORE_HZ * 1e3:.2f} ms, {x / CORE_HZ * 1e3:.1f} ms at 168 MHz)")
        if self.closed is not None:
            out += [f"  {line}" for line in self.closed.lines()]
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())


@dataclass
class ClosedLoop:
    """The C pilot and the Python one each in its own closed loop, on the same drifters and sensors.

    Attributes
    ----------
    rows : list of dict
        Per seed: ``seed``, and for ``python`` and ``c`` the hold's RMSE [m] and starts per hour.
    """

    rows: list[dict[str, float]]

    def met(self) -> bool:
        """The goals: the C's RMSE within 1.5 times the Python's + 1 mm, its starts within +10/h."""
        return all(r["c_rmse"] <= 1.5 * r["python_rmse"] + 1e-3 and r["c_starts"] <= r["python_starts"] + 10.0
                   for r in self.rows)

    def lines(self) -> list[str]:
        out = [f"closed loop, a dive to {_DIVE:g} m and a {_HOLD:g} s hold (RMSE from {_ARRIVED:g} s on):"]
        out += [f"  seed {r['seed']:.0f}: Python {r['python_rmse'] * 1e3:5.2f} mm at "
                f"{r['python_starts']:5.1f} starts/h, C {r['c_rmse'] * 1e3:5.2f} mm at {r['c_starts']:5.1f}/h"
                for r in self.rows]
        verdict = "met" if self.met() else "missed"
        out.append(f"  goal: C RMSE <= 1.5 x Python's + 1 mm, starts <= Python's + 10/h: {verdict}")
        return out


def _dive_and_hold(pilot: Any, seed: int) -> Any:
    """The closed loop's run: a dive to ``_DIVE`` m and its hold, default sensors of ``seed``."""
    from drifter.sensors import Sensors
    from drifter.simulate import simulate

    return simulate(pilot, _DIVE, _ARRIVED + _HOLD, dt=pilot.dt, sensors=Sensors.default().with_seed(seed))


def closed_loop(directory: str | os.PathLike, seeds: tuple[int, ...] = (0, 1, 2, 3)) -> ClosedLoop:
    """Each seed's dive and hour-long hold through the C pilot of ``directory`` and through the
    Python pilot it was generated from (:func:`python_pilot`), default sensors of that seed."""
    pilots = {"python": python_pilot(directory), "c": load(directory)}
    rows = []
    for seed in seeds:
        row: dict[str, float] = {"seed": float(seed)}
        for name, pilot in pilots.items():
            run = _dive_and_hold(pilot, seed)
            row[f"{name}_rmse"] = steady_rmse(run.t, run.series["depth"], _DIVE, window=_HOLD)
            row[f"{name}_starts"] = starts_per_hour(run, since=_ARRIVED)
        rows.append(row)
    return ClosedLoop(rows)


def rounding_spread(directory: str | os.PathLike, seeds: tuple[int, ...] = (0, 1, 2, 3), jitter: float = 1e-9,
                    draws: int = 3) -> list[dict[str, float]]:
    """How far :func:`closed_loop`'s Python loop parts on a perturbation of a rounding's size.

    Each seed's loop is run again ``draws`` times with every depth reading perturbed by a
    normal draw of std ``jitter`` [m] (a float's rounding of 10 m is about 5e-7 m, a double's
    2e-15 m): the starts of an hour's hold are a count of a few dozen that a hair tips, and
    the C pilot's loop is one more such draw.

    Returns
    -------
    list of dict
        Per seed: ``seed``, ``python_starts`` (unperturbed) and ``low``, ``high``: the least
        and most starts per hour of the perturbed loops.
    """
    def starts(seed: int, draw: int | None) -> float:
        pilot = python_pilot(directory)
        if draw is not None:
            rng, step = np.random.default_rng(draw), pilot.step

            def perturbed(t: float, depth: float, actuator: float, r: float) -> float:
                if np.isfinite(depth):
                    depth += jitter * rng.standard_normal()
                return step(t, depth, actuator, r)

            pilot.step = perturbed  # type: ignore[method-assign]
        return starts_per_hour(_dive_and_hold(pilot, seed), since=_ARRIVED)

    rows = []
    for seed in seeds:
        drawn = [starts(seed, draw) for draw in range(draws)]
        rows.append({"seed": float(seed), "python_starts": starts(seed, None), "low": min(drawn),
                     "high": max(drawn)})
    return rows


def check(directory: str | os.PathLike, duration: float | None = None, seed: int = 0,
          target: bool = True, closed: bool = True) -> CheckReport:
    """Run the exported ``directory`` on recorded readings on the host and (``target``) the STM32F405.

    The readings are those a closed-loop run of the Python pilot (:func:`python_pilot`, a
    dive to 10 m held ``duration`` s, default 1,500; sensors seeded with ``seed``) gave it.
    With ``closed``, also :func:`closed_loop`.
    """
    from drifter.embedded import target as stm32

    reference = python_pilot(directory)
    readings = record(reference, duration=DIVE[0] if duration is None else duration, seed=seed)
    c = load(directory)
    host = replay(c, readings)
    python = readings["target"]
    finite = np.isfinite(python)
    near = np.flatnonzero(np.abs(readings["depth"] - readings["setpoint"]) <= 0.1)
    report = CheckReport(reference.name, c.precision, int(readings["t"].size),
                         float(np.max(np.abs(host[finite] - python[finite]))),
                         arrival=int(near[0]) if near.size else int(readings["t"].size))
    if closed:
        report.closed = closed_loop(directory)
    if not target:
        return report
    missing = stm32.missing_tools_message()
    if missing:
        report.missing = missing
        return report
    report.target = stm32.check_target(directory, readings)
    return report
