"""A campaign run to its end: the runs no committed batch holds, on local processes or Dask.

The runner takes the folder's lock, checks the spec against the folder's
(:meth:`Store.prepare <drifter.campaign.store.Store.prepare>`), cuts the pending runs
into batches and hands them out: to worker processes of :func:`drifter.parallel.imap_jobs`
by default, or to a Dask distributed cluster (``Client.map`` and ``as_completed``): a
scheduler's address, or ``"local:N"`` for a ``LocalCluster`` of N single-threaded worker
processes. Each batch is committed as it comes back, in whatever order, so an
interrupted campaign resumes where its committed batches end.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drifter.campaign.execute import Batch, BatchResult, batch_size, batches, run_batch
from drifter.campaign.spec import CampaignSpec
from drifter.campaign.store import Store
from drifter.parallel import cpu_count, imap_jobs
from drifter.progress import Progress, report

__all__ = ["CampaignSummary", "Dask", "Local", "executor", "rows_of", "run_campaign", "run_in_memory"]


@dataclass(frozen=True)
class CampaignSummary:
    """What a call of :func:`run_campaign` did.

    Attributes
    ----------
    total : int
        Runs of the campaign.
    done_before : int
        Runs already committed when it started.
    ran : int
        Runs it ran and committed.
    errors : int
        Of those, runs that raised (rows with status ``"error"``).
    batches : int
        Batches it committed.
    workers : int
        Workers that ran them.
    where : str
        Local processes or the Dask cluster.
    elapsed_s : float
        Wall-clock time [s] from handing out the first batch to committing the last
        (a Dask cluster's start-up excluded).
    """

    total: int
    done_before: int
    ran: int
    errors: int
    batches: int
    workers: int
    where: str
    elapsed_s: float


def run_campaign(
    spec: CampaignSpec,
    folder: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    trajectories: bool = False,
    new: bool = False,
    batch: int | None = None,
    progress: Progress | None = None,
) -> CampaignSummary:
    """Run every run of ``spec`` that ``folder`` does not hold yet, committing batch by batch.

    Parameters
    ----------
    spec : CampaignSpec
    folder : path
        The campaign folder (:mod:`drifter.campaign.store`); made if absent.
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    dask : str, optional
        A Dask scheduler's address (``"tcp://host:8786"``) or ``"local:N"``; the runs go
        there instead of to local processes.
    trajectories : bool
        Also write the series of every ok run (:mod:`drifter.campaign.trajectories`).
    new : bool
        Discard what ``folder`` holds and start afresh (also under another spec).
    batch : int, optional
        Runs per batch (default: :func:`drifter.campaign.execute.batch_size`).
    progress : Progress, optional
        Told of the runs done under ``"runs"``, out of the runs pending.
    """
    if dask is not None and dask.startswith("local:"):
        _local_workers(dask)  # a bad --dask is refused before the folder is touched
    store = Store(folder)
    with store.lock():
        store.prepare(spec, new)
        runs = spec.runs()
        done = store.done_ids()
        pending = [run for run in runs if run.run_id not in done]
        with executor(workers, dask) as where:
            size = batch or batch_size(len(pending), where.workers)
            jobs = batches(spec, pending, size, trajectories)
            ran = errors = 0
            start = time.perf_counter()
            if pending:
                report(progress, "runs", 0, len(pending))
            for result in where.results(jobs):
                store.commit(spec, result.rows, result.series)
                ran += len(result.rows)
                errors += sum(row["status"] == "error" for row in result.rows)
                report(progress, "runs", ran, len(pending))
            elapsed = time.perf_counter() - start
    return CampaignSummary(len(runs), len(runs) - len(pending), ran, errors, len(jobs), where.workers,
                           where.where, elapsed)


def run_in_memory(spec: CampaignSpec, *, workers: int | None = None, dask: str | None = None,
                  batch: int | None = None) -> list[dict[str, Any]]:
    """The rows of every run of ``spec``, in the order of :meth:`CampaignSpec.runs`, kept in
    memory (no folder: for short campaigns such as a tuning trial's)."""
    with executor(workers, dask) as where:
        return rows_of(spec, where, batch)


def rows_of(spec: CampaignSpec, where: Local | Dask, batch: int | None = None) -> list[dict[str, Any]]:
    """:func:`run_in_memory` on an executor that is already up (a study runs many campaigns)."""
    runs = spec.runs()
    jobs = batches(spec, runs, batch or batch_size(len(runs), where.workers), False)
    rows = [row for result in where.results(jobs) for row in result.rows]
    order = {run.run_id: i for i, run in enumerate(runs)}
    return sorted(rows, key=lambda row: order[row["run_id"]])


class Local:
    """Batches on this machine's worker processes (the one pool of :mod:`drifter.parallel`)."""

    def __init__(self, workers: int | None) -> None:
        self.workers = max(1, workers or cpu_count())
        self.where = f"{self.workers} local worker process{'es' if self.workers > 1 else ''}"

    def results(self, jobs: Iterable[Batch]) -> Iterator[BatchResult]:
        """The result of every batch, as each finishes."""
        return imap_jobs(run_batch, jobs, self.workers)


class Dask:
    """Batches on a Dask distributed cluster, each result taken as it completes."""

    def __init__(self, client: object, where: str) -> None:
        self.client = client
        self.workers = max(1, len(client.scheduler_info()["workers"]))
        self.where = where

    def results(self, jobs: Iterable[Batch]) -> Iterator[BatchResult]:
        """The result of every batch, as each completes on the cluster."""
        from dask.distributed import as_completed

        # No list of futures is kept: a result leaves the cluster's memory once taken.
        for future in as_completed(self.client.map(run_batch, list(jobs), pure=False)):
            yield future.result()


@contextlib.contextmanager
def executor(workers: int | None, dask: str | None) -> Iterator[Local | Dask]:
    """Where batches run: ``workers`` local processes, or the Dask cluster of ``dask`` (an
    address, or ``"local:N"``: a LocalCluster started here and closed at the end)."""
    if dask is None:
        yield Local(workers)
        return
    from dask.distributed import Client, LocalCluster

    if dask.startswith("local:"):
        n = _local_workers(dask)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        with cluster, Client(cluster) as client:
            yield Dask(client, f"Dask LocalCluster of {n} worker process{'es' if n > 1 else ''}")
    else:
        with Client(dask) as client:
            yield Dask(client, f"Dask cluster at {dask}")


def _local_workers(text: str) -> int:
    try:
        n = int(text.removeprefix("local:"))
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"--dask {text!r}: expected local:N with N >= 1 workers, or a scheduler address")
    return n
