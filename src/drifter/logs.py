"""Drifter logs: the CSV format that identification reads and experiments write.

Format
------
A CSV file with a header row. Required columns (case-insensitive; a unit suffix in
brackets such as ``depth [m]`` is allowed; other names can be chosen with
``read_log(..., columns=...)`` or ``drifter identify --columns``):

``t``
    Sample time [s], strictly increasing (any origin, any spacing).
``depth``
    Measured depth [m], positive down (pressure sensor).
``actuator``
    Bladder setting ``u`` [unit] from the flow sensor; positive ``u`` sinks.

Optional columns:

``pump``, ``valve``
    0/1 (or true/false, on/off, yes/no): the device ran during the interval that starts
    at this row. Identification never requires them (it infers pump/valve from the sign
    of the actuator slope) and uses them only to confirm that inference. Other text is
    read as unknown.
``velocity``
    Vertical velocity [m/s], positive down (only used as a starting guess); text is read
    as unknown.

Other columns are ignored.

Rules
-----
Line numbers
    Every message names the file line (the header is line 1) and the column.
Missing values
    An empty cell or ``nan`` in a required column is missing: the row is dropped and
    counted (:attr:`DrifterLog.dropped_rows`, plus a :class:`LogWarning`); if more than
    ``max_nan_fraction`` (5 %) of the rows are missing a value the log is refused. Any
    other text in a required column (``"12,5"``, ``"n/a"``, ``"--"``) is an error naming
    its line and column: it is not a gap but a format the reader does not know.
Depth above the surface
    A pressure sensor at the surface reads a little above it now and then (noise,
    waves, spikes): such samples are kept as recorded and counted in a
    :class:`LogWarning`. A record whose median depth lies more than ``FLIP_DEPTH``
    (0.5 m) above the surface, i.e. whose majority of samples are well above it, is
    positive *up*: it is refused, with the hint to negate the column
    (``columns={"depth": "-name"}``). A drifter that floats at the surface has a median
    near 0 and passes.
"""

from __future__ import annotations

import csv
import io
import math
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drifter.io import atomic_write

__all__ = ["FLIP_DEPTH", "MIN_SPACING", "OPTIONAL", "REQUIRED", "DrifterLog", "LogError", "LogWarning",
           "read_log", "write_log"]

REQUIRED = ("t", "depth", "actuator")
OPTIONAL = ("pump", "valve", "velocity")

# A record whose median depth lies this far above the surface [m] is positive up.
FLIP_DEPTH = 0.5
# Fewest samples a log must keep to be of any use to a fit.
_MIN_ROWS = 5
# The closest two samples of a log may be [s]: closer ones are a unit slip ('t' in
# microseconds read as seconds, or the reverse), and 1e-300 s steps overflowed the fits.
MIN_SPACING = 1e-6
# Cells that mean "no value" in a required column (compared in lower case).
_MISSING = ("", "nan")


class LogError(ValueError):
    """A log cannot be used: missing column, bad time axis, too many bad rows..."""


class LogWarning(UserWarning):
    """A log was usable after a repair, or holds samples worth a look (rows dropped, flags
    ignored, depths above the surface)."""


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
    lines : ndarray of int, shape (N,), or None
        File line of each sample (header = line 1) when read by :func:`read_log`; messages
        then name lines, else sample indices (0-based).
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
    lines: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.depth = np.asarray(self.depth, dtype=float)
        self.actuator = np.asarray(self.actuator, dtype=float)
        for col in OPTIONAL:
            value = getattr(self, col)
            if value is not None:
                setattr(self, col, np.asarray(value, dtype=float))
        if self.lines is not None:
            self.lines = np.asarray(self.lines, dtype=int)
        validate(self)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the columns present, in file order."""
        return REQUIRED + tuple(c for c in OPTIONAL if getattr(self, c) is not None)

    def where(self, i: int) -> str:
        """Sample ``i`` for a message: ``"line 12"`` (read from a file) or ``"sample 10"``."""
        if self.lines is not None and self.lines.size == self.t.size:
            return f"line {int(self.lines[i])}"
        return f"sample {i}"


def validate(log: DrifterLog) -> None:
    """Check shapes, finiteness, time order, depth sign and flag values.

    Raises
    ------
    LogError
        Naming the column and the first offending sample (file line, or sample index).
    """
    n = log.t.size
    for col in log.columns:
        arr = getattr(log, col)
        if arr.ndim != 1 or arr.size != n:
            raise LogError(f"{log.name}: column {col!r} has shape {arr.shape}, expected ({n},)")
    if n < _MIN_ROWS:
        raise LogError(f"{log.name}: only {n} usable rows; need at least {_MIN_ROWS}")
    for col in REQUIRED:
        values = getattr(log, col)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise LogError(f"{log.name}: column {col!r} is not finite at {log.where(bad[0])} "
                           f"({float(values[bad[0]])})")
    bad = np.flatnonzero(np.diff(log.t) <= 0)
    if bad.size:
        i = int(bad[0])
        raise LogError(f"{log.name}: time 't' is not strictly increasing at {log.where(i + 1)} "
                       f"(t = {float(log.t[i]):g} then {float(log.t[i + 1]):g})")
    close = np.flatnonzero(np.diff(log.t) < MIN_SPACING)
    if close.size:
        i = int(close[0])
        raise LogError(f"{log.name}: time 't' steps by {float(log.t[i + 1] - log.t[i]):.3g} s at "
                       f"{log.where(i + 1)}, less than {MIN_SPACING:g} s (drifter.logs.MIN_SPACING): "
                       "is 't' in seconds?")
    median = float(np.median(log.depth))
    if median < -FLIP_DEPTH:
        above = int(np.sum(log.depth < 0.0))
        raise LogError(
            f"{log.name}: {above} of {n} depths are above the surface (median "
            f"{median:g} m): this record is positive up, depth must be positive down [m]; "
            "negate the column (read_log(..., columns={'depth': '-<name>'}), "
            "drifter identify --columns depth=-<name>)"
        )
    for col in ("pump", "valve"):
        flags = getattr(log, col)
        if flags is None:
            continue
        wrong = np.flatnonzero(np.isfinite(flags) & (flags != 0.0) & (flags != 1.0))
        if wrong.size:
            i = int(wrong[0])
            raise LogError(f"{log.name}: column {col!r} must be 0 or 1, got {float(flags[i]):g} "
                           f"at {log.where(i)}")
    if log.pump is not None and log.valve is not None:
        both = np.flatnonzero((log.pump == 1.0) & (log.valve == 1.0))
        if both.size:
            # The hybrid actuator never runs both devices in one interval: such flags are
            # unreliable, so they are set unknown and the actuator slope decides there.
            warnings.warn(
                f"{log.name}: pump and valve both 1 in {both.size} row(s) (first at "
                f"{log.where(int(both[0]))}); those flags are treated as unknown",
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
    columns: Mapping[str, str] | None = None,
) -> DrifterLog:
    """Read and validate a drifter CSV log (format and rules in the module docstring).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    max_nan_fraction : float
        Largest fraction of rows [0, 1] with a missing required value (empty or ``nan``)
        that is repaired by dropping them; above it the log is refused.
    name : str, optional
        Label for messages; the file stem by default.
    columns : mapping of str to str, optional
        The file's header name for any of ``t``, ``depth``, ``actuator``, ``pump``,
        ``valve``, ``velocity`` (matched like the defaults: case, whitespace and a
        bracketed unit ignored); a leading ``-`` negates the column, e.g.
        ``{"depth": "depth_m", "actuator": "-ballast_pumped_cc"}``.

    Raises
    ------
    LogError
        Missing column, non-numeric cell, non-increasing time, too many missing values,
        an up-positive depth record, bad flags.
    """
    path = Path(path)
    label = name or path.stem
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise LogError(f"{label}: {path} is not a text CSV file ({exc})") from exc
    reader = csv.reader(io.StringIO(text))
    rows: list[tuple[int, list[str]]] = []
    for row in reader:
        if row and any(c.strip() for c in row):
            rows.append((reader.line_num, row))
    if not rows:
        raise LogError(f"{label}: {path} is empty; expected a header with {list(REQUIRED)}")
    index, signs = _locate(label, rows[0], columns or {})
    lines = np.array([line for line, _ in rows[1:]], dtype=int)
    data = {c: np.array([_cell(label, line, row, c, j, c in REQUIRED) for line, row in rows[1:]],
                        dtype=float) * signs[c]
            for c, j in index.items()}
    return _assemble(data, lines, label, max_nan_fraction)


def _locate(label: str, header_row: tuple[int, list[str]], chosen: Mapping[str, str]
            ) -> tuple[dict[str, int], dict[str, float]]:
    """Column index and sign (-1 for a ``-name`` choice) of every known column present."""
    line, raw = header_row
    header = [_column_key(h) for h in raw]
    unknown = sorted(set(chosen) - set(REQUIRED + OPTIONAL))
    if unknown:
        raise LogError(f"{label}: unknown column choice(s) {unknown}; choose among "
                       f"{list(REQUIRED + OPTIONAL)}")
    index, signs = {}, {}
    for col in REQUIRED + OPTIONAL:
        wanted = chosen.get(col, col).strip()
        sign = -1.0 if wanted.startswith("-") else 1.0
        key = _column_key(wanted.lstrip("-"))
        if key in header:
            index[col], signs[col] = header.index(key), sign
        elif col in chosen:
            raise LogError(f"{label}: column {wanted.lstrip('-')!r} chosen for {col!r} is not in "
                           f"the header (line {line}): {raw}")
    missing = [c for c in REQUIRED if c not in index]
    if missing:
        raise LogError(
            f"{label}: missing column(s) {missing}; the header (line {line}) has {raw} "
            f"(required: {list(REQUIRED)}, optional: {list(OPTIONAL)}; other names: "
            "read_log(..., columns={'t': '<name>', ...}) or drifter identify --columns t=<name>)"
        )
    return index, signs


_WORDS = {"true": 1.0, "on": 1.0, "yes": 1.0, "false": 0.0, "off": 0.0, "no": 0.0}


def _cell(label: str, line: int, row: Sequence[str], col: str, j: int, required: bool) -> float:
    """The cell of ``col`` as a float: NaN if missing (empty, ``nan``, a short row); flag
    words as 1/0; other text an error in a required column, unknown (NaN) elsewhere."""
    text = row[j].strip() if j < len(row) else ""
    try:
        return float(text)
    except ValueError:
        pass
    if text.lower() in _MISSING:
        return math.nan
    if col in ("pump", "valve") and text.lower() in _WORDS:
        return _WORDS[text.lower()]
    if required:
        raise LogError(f"{label}: line {line}, column {col!r}: {text!r} is not a number "
                       "(a missing value is an empty cell or 'nan')")
    return math.nan


def _assemble(columns: dict[str, np.ndarray], lines: np.ndarray, label: str,
              max_nan_fraction: float) -> DrifterLog:
    n = lines.size
    if n == 0:
        raise LogError(f"{label}: the log has a header but no data rows")
    good = np.all([~np.isnan(columns[c]) for c in REQUIRED], axis=0)  # inf: validate names it
    dropped = int(n - good.sum())
    if dropped > max_nan_fraction * n:
        first = int(lines[np.flatnonzero(~good)[0]])
        raise LogError(
            f"{label}: too many NaN/missing rows: {dropped} of {n} rows lack a required value "
            f"({dropped / n:.1%} > max_nan_fraction {max_nan_fraction:.1%}; first at line {first})"
        )
    if dropped:
        warnings.warn(
            f"{label}: dropped {dropped} of {n} rows with a NaN/missing required value "
            f"(lines {_some(lines[~good])})",
            LogWarning,
            stacklevel=3,
        )
    kept = {c: columns[c][good] for c in columns}
    log = DrifterLog(
        t=kept["t"],
        depth=kept["depth"],
        actuator=kept["actuator"],
        pump=kept.get("pump"),
        valve=kept.get("valve"),
        velocity=kept.get("velocity"),
        name=label,
        dropped_rows=dropped,
        lines=lines[good],
    )
    above = np.flatnonzero(log.depth < 0.0)
    if above.size:
        low = int(np.argmin(log.depth))
        warnings.warn(
            f"{label}: {above.size} of {len(log)} depths are above the surface (lowest "
            f"{float(log.depth[low]):g} m at {log.where(low)}); kept as recorded, as sensor "
            "noise at the surface",
            LogWarning,
            stacklevel=3,
        )
    return log


def _some(lines: np.ndarray, shown: int = 5) -> str:
    """``"3, 9, 12"`` or ``"3, 9, 12, 14, 20, ... (12 in all)"``."""
    text = ", ".join(str(int(v)) for v in lines[:shown])
    return text if lines.size <= shown else f"{text}, ... ({lines.size} in all)"


def write_log(log: DrifterLog, path: str | Path) -> Path:
    """Write ``log`` as CSV (present columns only), atomically (:func:`drifter.io.atomic_write`).

    Returns
    -------
    Path
        The file written.
    """
    cols = log.columns
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(cols)
    arrays = [getattr(log, c) for c in cols]
    for i in range(len(log)):
        writer.writerow([_format(c, a[i]) for c, a in zip(cols, arrays, strict=True)])
    return atomic_write(path, buffer.getvalue())


def _format(column: str, value: float) -> str:
    if not math.isfinite(value):
        return "nan"
    if column in ("pump", "valve"):
        return str(int(value))
    return repr(float(value))
