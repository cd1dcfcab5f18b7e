"""Files, written so that no reader ever sees half of one: atomic writes, TOML, JSON, CSV.

Every writer in drifter goes through :func:`atomic_write` or :func:`atomic_path`: the
data go to a uniquely named temporary file in the target's folder, are flushed and
fsynced, and the file is renamed over the target. An interrupted run leaves the old
file or the new one, never a truncated one, and two processes writing the same file
never collide on a temporary name. The temporary file is private while written (``mkstemp``
makes it 0600); before the rename it takes the mode an ordinary ``open`` would have given
(:func:`follow_umask`), so a report can be shared as the user's umask says.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import tempfile
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

__all__ = [
    "MAX_TOML_DEPTH",
    "atomic_path",
    "atomic_write",
    "follow_umask",
    "jsonable",
    "read_toml",
    "tomlable",
    "write_json",
    "write_rows_csv",
    "write_toml",
]


def _umask() -> int:
    """The process's umask, read without changing it where the system tells it."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)  # elsewhere: the only way to read it is to set it (and set it back)
    os.umask(mask)
    return mask


def follow_umask(path: str | Path) -> None:
    """Give ``path`` the mode a plain ``open`` or ``mkdir`` would have: 0666 for a file and
    0777 for a folder, less the umask (temporary files and folders are made private)."""
    path = Path(path)
    os.chmod(path, (0o777 if path.is_dir() else 0o666) & ~_umask())


# The deepest nesting of tables and arrays a TOML input may have. drifter's deepest file
# (a campaign spec's [campaign.options.NAME] or a scenario's sea) nests 4; Python's
# parser overflows its stack a few hundred deep, and every reader here recurses.
MAX_TOML_DEPTH = 32


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path to write instead of ``path``; renamed onto ``path`` on success.

    For writers that want a file name (``fig.savefig(tmp)``, a NetCDF writer). The
    temporary name keeps the target's suffix, so format detection by suffix works. On
    an exception the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        follow_umask(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically; return ``path``."""
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(raw)
        fh.flush()
    return path


def tomlable(value: Any) -> Any:
    """A nested value TOML can hold: ``None`` dropped (TOML has no null), arrays as lists."""
    if isinstance(value, Mapping):
        return {str(k): tomlable(v) for k, v in value.items() if v is not None}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [tomlable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_toml(path: str | Path, data: Mapping[str, Any]) -> Path:
    """Write a mapping as TOML (see :func:`tomlable`), atomically."""
    return atomic_write(path, tomli_w.dumps(tomlable(data)))


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a syntax error or a nesting deeper than :data:`MAX_TOML_DEPTH` is a
    ``ValueError`` naming the file."""
    too_deep = (f"{path}: tables and arrays nested deeper than {MAX_TOML_DEPTH} "
                "(drifter.io.MAX_TOML_DEPTH)")
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ValueError(too_deep) from None
    if _depth(data) > MAX_TOML_DEPTH:
        raise ValueError(too_deep)
    return data


def _depth(value: Any) -> int:
    """How deep tables and arrays nest in ``value`` (a scalar: 0), without recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, level = stack.pop()
        children = item.values() if isinstance(item, dict) else item if isinstance(item, list) else None
        if children is not None:
            deepest = max(deepest, level + 1)
            stack.extend((child, level + 1) for child in children)
    return deepest


def jsonable(value: Any) -> Any:
    """A nested value as JSON data: non-finite floats as ``null``, NumPy values as Python ones."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON (``inf`` and ``nan`` as ``null``: JSON has no such numbers)."""
    return atomic_write(path, json.dumps(jsonable(data), indent=2, allow_nan=False))


def write_rows_csv(path: str | Path, rows: Sequence[Mapping[str, Any]],
                   columns: Sequence[str] | None = None) -> Path:
    """Rows of dicts as CSV with full precision (``repr`` of floats), atomically."""
    columns = list(columns or (rows[0].keys() if rows else []))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: _plain(row.get(c)) for c in columns})
    return atomic_write(path, buffer.getvalue())


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value) if isinstance(value, float) else value
