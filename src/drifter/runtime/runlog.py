"""The runtime's log: one row a sample, in the CSV format ``drifter identify`` reads.

Columns (:mod:`drifter.logs` reads the first five; the rest it ignores):
``t`` [s, the drifter's clock], ``depth`` [m] and ``actuator`` [unit] (the readings,
``nan`` where missing), ``pump`` and ``valve`` (0/1: the device ran during the interval
that starts at the row, from the next sample's status; ``nan`` where unknown), then
``seq``, ``status`` (the sample's status bits), ``setpoint`` [m], ``u_c`` [unit, the
target sent; ``nan`` if none was], ``release`` (0/1), ``mode`` (the supervisor's:
0 pilot, 1 hold, 2 ascend, 3 release), ``est_depth`` [m], ``est_velocity`` [m/s],
``est_actuator`` [unit], ``est_neutral`` [unit].

Beside ``LOG.csv``, ``LOG.toml`` holds the run's record: the settings, the protocol
counts, the link events and the supervisor's decisions. Both files are rewritten
atomically (:mod:`drifter.io`) every ``flush_every`` seconds and at the end, so an
interrupted run leaves a readable log of every sample until the last flush.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from drifter.io import atomic_write, write_toml
from drifter.runtime.protocol import Sample, Status
from drifter.safety.supervisor import MODES

__all__ = ["COLUMNS", "RunLog"]

COLUMNS = ("t", "depth", "actuator", "pump", "valve", "seq", "status", "setpoint", "u_c", "release", "mode",
           "est_depth", "est_velocity", "est_actuator", "est_neutral")


class RunLog:
    """Rows of samples, the flags of the interval before each sample put on the row before.

    Parameters
    ----------
    path : Path or None
        The CSV file (its ``.toml`` record beside it); None keeps the rows in memory only.
    """

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.rows: list[dict[str, float]] = []
        self._text: list[str] = []  # the rows already complete, formatted

    def add(self, sample: Sample, setpoint: float, u_c: float, agent: Any) -> None:
        """A row for ``sample``, answered with ``u_c`` (NaN: unanswered) by ``agent`` (None: none yet)."""
        self._close_previous(sample)
        estimate = agent.estimator.estimate() if agent is not None else (math.nan,) * 4
        mode = getattr(agent, "mode", None)
        self.rows.append({
            "t": sample.t, "depth": sample.depth, "actuator": sample.actuator, "pump": math.nan,
            "valve": math.nan, "seq": sample.seq, "status": sample.status, "setpoint": setpoint, "u_c": u_c,
            "release": float(bool(getattr(agent, "release", False))),
            "mode": float(MODES.index(mode)) if mode in MODES else math.nan,
            **dict(zip(COLUMNS[-4:], (float(v) for v in estimate), strict=True)),
        })

    def _close_previous(self, sample: Sample) -> None:
        if not self.rows:
            return
        last = self.rows[-1]
        if sample.seq == last["seq"] + 1:  # the status tells what ran since the last row
            last["pump"] = float(bool(sample.status & Status.PUMP))
            last["valve"] = float(bool(sample.status & Status.VALVE))
        self._text.append(_line(last))

    def write(self, record: dict[str, Any]) -> list[Path]:
        """Write the CSV and the TOML ``record`` (atomically); return the paths."""
        if self.path is None:
            return []
        tail = [_line(self.rows[-1])] if self.rows else []
        atomic_write(self.path, ",".join(COLUMNS) + "\n" + "".join(self._text + tail))
        record_path = self.path.with_suffix(".toml")
        write_toml(record_path, record)
        return [self.path, record_path]


def _line(row: dict[str, float]) -> str:
    return ",".join(_cell(c, row[c]) for c in COLUMNS) + "\n"


def _cell(column: str, value: float) -> str:
    if not math.isfinite(value):
        return "nan"
    if column in ("pump", "valve", "seq", "status", "release", "mode"):
        return str(int(value))
    return repr(float(value))
