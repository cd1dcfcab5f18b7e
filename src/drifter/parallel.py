"""Independent jobs on worker processes, ended cleanly on interruption.

The one process pool every study uses: :func:`map_jobs` returns the results in input
order, :func:`imap_jobs` yields them as they finish (a campaign commits each one as it
arrives). Workers ignore SIGINT, so a Ctrl-C reaches the parent alone, which then
terminates them; a terminated worker ends at once (SIGTERM's default action): no worker
outlives an interrupted command and none prints a traceback.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.pool
import os
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

from drifter.progress import Progress, track

__all__ = ["cpu_count", "imap_jobs", "map_groups", "map_jobs"]

J = TypeVar("J")
R = TypeVar("R")


def cpu_count() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def _worker_init() -> None:
    # Ctrl-C reaches the parent alone; SIGTERM (the pool ending its workers) ends a worker
    # at once, not through a handler inherited from the parent by fork.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def map_jobs(
    fn: Callable[[J], R],
    jobs: Iterable[J],
    workers: int | None = None,
    progress: Progress | None = None,
    task: str = "jobs",
    *,
    isolate: bool = False,
    context: str | None = None,
    env: dict[str, str] | None = None,
    chunksize: int | None = None,
) -> list[R]:
    """``[fn(job) for job in jobs]``, on up to ``workers`` processes (default: all cores).

    Parameters
    ----------
    fn : callable
        A picklable function of one job.
    jobs : iterable
        Its arguments; results come back in this order.
    workers : int, optional
        Processes; 1 runs in this process (unless ``isolate``).
    progress : Progress, optional
        Told of every job done, under ``task``.
    isolate : bool
        Run in worker processes even for one worker (a fresh interpreter with ``context
        ="spawn"``, e.g. for timing without this process's threads).
    context : str, optional
        Multiprocessing start method ("fork", "spawn", ...); the platform's by default.
    env : dict, optional
        Environment variables the workers start with (e.g. single-threaded BLAS: a
        spawned worker reads them before its first import).
    chunksize : int, optional
        Jobs handed to a worker at a time; by default a quarter of each worker's share
        (1 balances jobs of unequal cost best).
    """
    jobs = list(jobs)
    n = min(len(jobs), max(1, workers or cpu_count()))
    if n <= 1 and not isolate:
        return list(track(map(fn, jobs), task, progress, len(jobs)))
    with _pool(max(n, 1), context, env) as pool:
        chunk = chunksize or max(1, len(jobs) // (4 * max(n, 1)))
        return list(track(pool.imap(fn, jobs, chunksize=chunk), task, progress, len(jobs)))


def map_groups(
    groups: Sequence[tuple[Callable[[Any], Any], Sequence[Any]]],
    workers: int | None = None,
    progress: Progress | None = None,
    task: str = "jobs",
) -> list[list[Any]]:
    """``[[fn(job) for job in jobs] for fn, jobs in groups]`` on one pool.

    The groups' jobs share the workers, handed out one at a time in the groups' order: no
    group waits for the last job of another (put the dearest jobs first). Arguments as
    for :func:`map_jobs`.
    """
    calls = [(fn, job) for fn, jobs in groups for job in jobs]
    results = map_jobs(_call, calls, workers, progress, task, chunksize=1)
    out, start = [], 0
    for _, jobs in groups:
        out.append(results[start:start + len(jobs)])
        start += len(jobs)
    return out


def _call(call: tuple[Callable[[Any], Any], Any]) -> Any:
    fn, job = call
    return fn(job)


def imap_jobs(
    fn: Callable[[J], R],
    jobs: Iterable[J],
    workers: int | None = None,
    *,
    context: str | None = None,
    env: dict[str, str] | None = None,
) -> Iterator[R]:
    """``fn(job)`` for every job, yielded as each finishes (in no set order).

    One job is handed to a worker at a time, so a result is yielded as soon as its job
    is done. With one worker the jobs run in this process, one by one as the results are
    taken. Closing the iterator early (or an exception in the caller) ends the workers.
    Arguments as for :func:`map_jobs`.
    """
    jobs = list(jobs)
    n = min(len(jobs), max(1, workers or cpu_count()))
    if n <= 1:
        yield from map(fn, jobs)
        return
    with _pool(n, context, env) as pool:
        yield from pool.imap_unordered(fn, jobs, chunksize=1)


@contextlib.contextmanager
def _pool(n: int, context: str | None, env: dict[str, str] | None) -> Iterator[multiprocessing.pool.Pool]:
    """A pool of ``n`` workers: closed and joined on success, terminated on any exception."""
    ctx = multiprocessing.get_context(context)
    saved = _set_env(env or {})  # inherited by the workers as they start
    try:
        pool = ctx.Pool(n, initializer=_worker_init)
    finally:
        _set_env(saved)
    try:
        yield pool
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()


def _set_env(values: dict[str, Any]) -> dict[str, str | None]:
    """Set (or, for ``None``, remove) variables; return their previous values."""
    saved = {name: os.environ.get(name) for name in values}
    for name, value in values.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = str(value)
    return saved
