"""Drifter logs: the CSV format that identification reads and experiments write.

Format
------
A CSV file with a header row. Required columns (case-insensitive; a unit suffix in
brackets such as ``depth [m]`` is allowed):

``t``
    Sample time [s], strictly increasing (any origin, any spacing).
``depth``
    Measured depth [m], positive down (pressure sensor). Small negative readings at the
    surface (sensor noise) are accepted; a log that goes below -1 m is refused, since its
    depth is almost certainly positive *up*.
``actuator``
    Bladder setting ``u`` [unit] from the flow sensor; positive ``u`` sinks.

Optional columns:

``pump``, ``valve``
    0/1 (or true/false): the device ran during the interval that starts at this row. Identification
    never requires them (it infers pump/valve from the sign of the actuator slope) and
    uses them only to confirm that inference.
``velocity``
    Vertical velocity [m/s], positive down (only used as a starting guess).

Other columns are ignored. Rows with a missing or non-numeric value in a required
column are dropped and counted (:attr:`DrifterLog.dropped_rows`, plus a warning); if
more than ``max_nan_fraction`` of the rows are bad the log is refused.
"""

from __future__ import annotations

import csv
import io
import math
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["DrifterLog", "LogError", "LogWarning", "read_log", "write_log", "REQUIRED", "OPTIONAL"]

REQUIRED = ("t", "depth", "actuator")
OPTIONAL = ("pump", "valve", "velocity")

# A depth this far above the surface is not sensor noise but a sign convention error.
_MIN_DEPTH = -1.0
# Fewest samples a log must keep to be of any use to a fit.
_MIN_ROWS = 5


class LogError(ValueError):
    """A log cannot be used: missing column, bad time axis, too many bad rows..."""


class LogWarning(UserWarning):
    """A log was usable after a repair (rows dropped, flags ignored)."""


@dataclass
class DrifterLog:
    """One drifter record: samples of time, depth and actuator, optional flags.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s], strictly increasing.
    depth : ndarray, shape (N,)
        Measured depth [m], positive down.
    actuator : ndarray, shape (N,)
        Actuator output ``u`` [unit].
    pump, valve : ndarray, shape (N,), or None
        1.0 where the device ran in the interval starting at the sample, 0.0 where it did
        not, NaN where unknown; None if the log has no such column.
    velocity : ndarray, shape (N,), or None
        Velocity [m/s], positive down; NaN where unknown.
    name : str
        Label for reports (the file stem when read from disk).
    dropped_rows : int
        Rows removed by :func:`read_log` because a required value was missing.
    """

    t: np.ndarray
    depth: np.ndarray
    actuator: np.ndarray
    pump: np.ndarray | None = None
    valve: np.ndarray | None = None
    velocity: np.ndarray | None = None
    name: str = "log"
    dropped_rows: int = 0
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.depth = np.asarray(self.depth, dtype=float)
        self.actuator = np.asarray(self.actuator, dtype=float)
        for col in OPTIONAL:
            value = getattr(self, col)
            if value is not None:
                setattr(self, col, np.asarray(value, dtype=float))
        validate(self)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the columns present, in file order."""
        return REQUIRED + tuple(c for c in OPTIONAL if getattr(self, c) is not None)


def validate(log: DrifterLog) -> None:
    """Check shapes, finiteness, time order, depth sign and flag values.

    Raises
    ------
    LogError
        Naming the column and the first offending row (0-based data row).
    """
    n = log.t.size
    for col in log.columns:
        arr = getattr(log, col)
        if arr.ndim != 1 or arr.size != n:
            raise LogError(f"{log.name}: column {col!r} has shape {arr.shape}, expected ({n},)")
    if n < _MIN_ROWS:
        raise LogError(f"{log.name}: only {n} usable rows; need at least {_MIN_ROWS}")
    for col in REQUIRED:
        bad = np.flatnonzero(~np.isfinite(getattr(log, col)))
        if bad.size:
            raise LogError(f"{log.name}: column {col!r} is not finite at row {bad[0]}")
    steps = np.diff(log.t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = bad[0]
        raise LogError(
            f"{log.name}: time 't' is not strictly increasing at row {i + 1} "
            f"(t = {log.t[i]!r} then {log.t[i + 1]!r})"
        )
    if log.depth.min() < _MIN_DEPTH:
        i = int(np.argmin(log.depth))
        raise LogError(
            f"{log.name}: depth {log.depth[i]:.3g} m at row {i} is above the surface; depth "
            "must be positive down [m] (flip the sign of an up-positive record)"
        )
    for col in ("pump", "valve"):
        flags = getattr(log, col)
        if flags is None:
            continue
        known = flags[np.isfinite(flags)]
        if np.any((known != 0.0) & (known != 1.0)):
            i = int(np.flatnonzero(np.isfinite(flags) & (flags != 0.0) & (flags != 1.0))[0])
            raise LogError(f"{log.name}: column {col!r} must be 0 or 1, got {flags[i]!r} at row {i}")
    if log.pump is not None and log.valve is not None:
        both = np.flatnonzero((log.pump == 1.0) & (log.valve == 1.0))
        if both.size:
            # The hybrid actuator never runs both devices in one interval: such flags are
            # unreliable, so they are set unknown and the actuator slope decides there.
            warnings.warn(
                f"{log.name}: pump and valve both 1 in {both.size} row(s) (first row "
                f"{both[0]}); those flags are treated as unknown",
                LogWarning,
                stacklevel=3,
            )
            log.pump[both] = np.nan
            log.valve[both] = np.nan


def _column_key(header: str) -> str:
    """``' Depth [m] '`` -> ``'depth'``: case, whitespace and a bracketed unit ignored."""
    return re.sub(r"[\[(].*?[\])]", "", header).strip().lower()


def read_log(
    path: str | Path,
    max_nan_fraction: float = 0.05,
    name: str | None = None,
) -> DrifterLog:
    """Read and validate a drifter CSV log (format in the module docstring).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    max_nan_fraction : float
        Largest fraction of rows [0, 1] with a missing/non-numeric required value that is
        repaired by dropping them; above it the log is refused.
    name : str, optional
        Label for messages; the file stem by default.

    Raises
    ------
    LogError
        Missing column, non-increasing time, too many bad rows, depth sign, bad flags.
    """
    path = Path(path)
    label = name or path.stem
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise LogError(f"{label}: {path} is not a text CSV file ({exc})") from exc
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        raise LogError(f"{label}: {path} is empty; expected a header with {list(REQUIRED)}")
    header = [_column_key(h) for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise LogError(
            f"{label}: missing column(s) {missing}; the header has {rows[0]} "
            f"(required: {list(REQUIRED)}, optional: {list(OPTIONAL)})"
        )
    wanted = [c for c in REQUIRED + OPTIONAL if c in header]
    index = {c: header.index(c) for c in wanted}
    data = np.array([[_number(r, index[c]) for c in wanted] for r in rows[1:]], dtype=float)
    data = data.reshape(-1, len(wanted))
    columns = {c: data[:, j] for j, c in enumerate(wanted)}
    return _assemble(columns, label, max_nan_fraction)


_WORDS = {"true": 1.0, "on": 1.0, "yes": 1.0, "false": 0.0, "off": 0.0, "no": 0.0}


def _number(row: Sequence[str], j: int) -> float:
    """The field as a float; true/false, on/off, yes/no as 1/0; NaN if missing or text."""
    try:
        field = row[j].strip()
    except IndexError:
        return math.nan
    try:
        return float(field)
    except ValueError:
        return _WORDS.get(field.lower(), math.nan)


def _assemble(columns: dict[str, np.ndarray], label: str, max_nan_fraction: float) -> DrifterLog:
    n = columns["t"].size
    if n == 0:
        raise LogError(f"{label}: the log has a header but no data rows")
    good = np.all([np.isfinite(columns[c]) for c in REQUIRED], axis=0)
    dropped = int(n - good.sum())
    if dropped > max_nan_fraction * n:
        raise LogError(
            f"{label}: too many NaN/missing rows: {dropped} of {n} rows lack a required value "
            f"({dropped / n:.1%} > max_nan_fraction {max_nan_fraction:.1%})"
        )
    if dropped:
        warnings.warn(
            f"{label}: dropped {dropped} of {n} rows with a NaN/missing required value",
            LogWarning,
            stacklevel=3,
        )
    kept = {c: columns[c][good] for c in columns}
    return DrifterLog(
        t=kept["t"],
        depth=kept["depth"],
        actuator=kept["actuator"],
        pump=kept.get("pump"),
        valve=kept.get("valve"),
        velocity=kept.get("velocity"),
        name=label,
        dropped_rows=dropped,
    )


def write_log(log: DrifterLog, path: str | Path) -> Path:
    """Write ``log`` as CSV (present columns only); atomic (temporary file, then rename).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = log.columns
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(cols)
    arrays = [getattr(log, c) for c in cols]
    for i in range(len(log)):
        writer.writerow([_format(c, a[i]) for c, a in zip(cols, arrays, strict=True)])
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(buffer.getvalue())
    tmp.replace(path)
    return path


def _format(column: str, value: float) -> str:
    if not math.isfinite(value):
        return "nan"
    if column in ("pump", "valve"):
        return str(int(value))
    return repr(float(value))
