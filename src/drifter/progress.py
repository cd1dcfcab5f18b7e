"""Progress of long work, reported through a callback the caller supplies.

Library functions never print. A function that takes long accepts ``progress``: a
callable ``progress(task, done, total)`` called as work completes (``task`` a short
label such as ``"dives"``, ``done`` the count finished so far, ``total`` the count
expected or ``None`` when unknown). The command line passes a reporter that draws
progress bars (:class:`drifter.commands.reporter.BarReporter`); the default,
``None``, reports nothing.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Protocol, TypeVar

__all__ = ["Progress", "report", "track"]

T = TypeVar("T")


class Progress(Protocol):
    """Receives ``(task, done, total)`` as work completes."""

    def __call__(self, task: str, done: int, total: int | None) -> None: ...


def report(progress: Progress | None, task: str, done: int, total: int | None) -> None:
    """Call ``progress`` if it is a callable (``None`` or a bool reports nothing)."""
    if callable(progress):
        progress(task, done, total)


def track(items: Iterable[T], task: str, progress: Progress | None,
          total: int | None = None) -> Iterator[T]:
    """Yield ``items``, reporting each one done to ``progress``."""
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    report(progress, task, 0, total)
    for done, item in enumerate(items, start=1):
        yield item
        report(progress, task, done, total)
