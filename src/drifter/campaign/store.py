"""A campaign's folder: its spec, its results in committed batches, its trajectories, its lock.

Layout of ``DIR``::

    spec.toml                    the canonical spec (every default and effective option)
    results.parquet/             a Parquet dataset: one file a committed batch
        part-000001.parquet
    trajectories/                with --trajectories: the series of each batch's ok runs
        part-000001.nc
    .lock                        held by the one runner at work on DIR

A batch is committed by writing its file under a temporary name (a dot file, which
Parquet readers skip) and renaming it into place: a file in ``results.parquet/`` is
whole or absent, and each run is in exactly one committed file (the runner submits only
the runs no file holds, and the lock keeps a second runner out). A batch's trajectory
file is written before its results file; on the next start, a trajectory file without
its results file (a kill between the two) and temporary files are removed. So ``kill
-9`` at any moment loses at most the batches in flight and leaves no duplicated and no
corrupt row: reading ``results.parquet`` with pyarrow, pandas or polars gives each
finished run once.
"""

from __future__ import annotations

import contextlib
import fcntl
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from drifter.campaign.execute import METRICS
from drifter.campaign.spec import CampaignSpec, spec_difference
from drifter.io import atomic_path, read_toml, write_toml

__all__ = ["RESULTS", "SpecChanged", "Store", "read_results", "schema"]

RESULTS = "results.parquet"
TRAJECTORIES = "trajectories"
_PART = re.compile(r"part-(\d{6})\.(parquet|nc)")
_TYPES = {"switches": pa.int64(), "solver_failures": pa.int64(), "surfaced": pa.bool_()}


class SpecChanged(ValueError):
    """The folder holds a campaign of another spec."""


def schema(spec: CampaignSpec) -> pa.Schema:
    """The columns of a campaign's results (the same for every batch file)."""
    fields = [("run_id", pa.string()), ("controller", pa.string()), ("setpoint", pa.float64()),
              ("seed", pa.int64())]
    if spec.scenarios:  # a dive-only campaign keeps the columns it always had
        fields.append(("scenario", pa.string()))
    fields += [(f"param_{name}", pa.float64()) for name in spec.perturb]
    fields += [(name, _TYPES.get(name, pa.float64())) for name in METRICS]
    fields += [("status", pa.string()), ("message", pa.string()), ("wall_s", pa.float64()),
               ("drifter_version", pa.string())]
    return pa.schema(fields)


def read_results(folder: str | Path) -> pa.Table:
    """Every committed row of the campaign in ``folder`` (``table.to_pandas()`` for pandas)."""
    return Store(folder).read()


class Store:
    """The folder of one campaign (see the module docstring)."""

    def __init__(self, folder: str | Path) -> None:
        self.root = Path(folder)
        self.results = self.root / RESULTS
        self.trajectories = self.root / TRAJECTORIES
        self._next = 1

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold ``DIR/.lock`` (a POSIX lock: worker processes forked meanwhile do not keep it)."""
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / ".lock", "a+b") as fh:
            try:
                fcntl.lockf(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise ValueError(f"{self.root} is in use by another campaign run") from None
            try:
                yield
            finally:
                fcntl.lockf(fh, fcntl.LOCK_UN)

    def prepare(self, spec: CampaignSpec, new: bool = False) -> None:
        """Make the folder ready for ``spec`` (hold the lock): clean up after a kill; refuse
        another spec; ``new`` discards the folder's results and starts ``spec`` afresh."""
        current = spec.canonical()
        stored_path = self.root / "spec.toml"
        stored = read_toml(stored_path) if stored_path.exists() else None
        if new:
            for path in self._parts(self.results) + self._parts(self.trajectories):
                path.unlink()
        elif stored != current and (stored is not None or self._parts(self.results)):
            difference = spec_difference(stored, current) if stored else ["spec.toml is missing"]
            raise SpecChanged(f"{self.root} holds a campaign of another spec (stored -> new):\n  "
                              + "\n  ".join(difference)
                              + "\nrun with --new to discard its results and start this spec")
        self.results.mkdir(parents=True, exist_ok=True)
        self._recover()
        if stored != current:
            write_toml(stored_path, current)
        numbers = [int(_PART.fullmatch(p.name).group(1)) for p in self._parts(self.results)]
        self._next = max(numbers, default=0) + 1

    def done_ids(self) -> set[str]:
        """The run_ids of every committed row."""
        if not self._parts(self.results):
            return set()
        return set(pq.read_table(self.results, columns=["run_id"]).column("run_id").to_pylist())

    def read(self) -> pa.Table:
        """Every committed row."""
        parts = self._parts(self.results)
        if not parts:
            raise ValueError(f"{self.root} holds no committed results")
        return pq.read_table(self.results)

    def commit(self, spec: CampaignSpec, rows: Sequence[Mapping[str, Any]],
               series: Mapping[str, Mapping[str, Any]] | None = None) -> Path:
        """Commit one batch: its trajectories (if any), then its rows; return the results file."""
        name = f"part-{self._next:06d}"
        if series:
            from drifter.campaign.trajectories import write_trajectories

            write_trajectories(self.trajectories / f"{name}.nc", spec, rows, series)
        path = self.results / f"{name}.parquet"
        table = pa.Table.from_pylist([dict(row) for row in rows], schema=schema(spec))
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
        self._next += 1
        return path

    def _recover(self) -> None:
        """Remove what a kill left: temporary files, trajectories of an uncommitted batch."""
        committed = {p.stem for p in self._parts(self.results)}
        for folder in (self.results, self.trajectories):
            if folder.is_dir():
                for path in folder.glob(".part-*"):
                    path.unlink()
        for path in self._parts(self.trajectories):
            if path.stem not in committed:
                path.unlink()

    @staticmethod
    def _parts(folder: Path) -> list[Path]:
        if not folder.is_dir():
            return []
        return sorted(p for p in folder.iterdir() if _PART.fullmatch(p.name))
