"""Progress bars for the command line: the :class:`drifter.progress.Progress` the CLI supplies."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

__all__ = ["BarReporter"]


class BarReporter:
    """One tqdm bar per task on stderr; a new task closes the bar of the previous one.

    ``enabled=False`` reports nothing (``--quiet``).
    """

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self._task: str | None = None
        self._bar: tqdm | None = None
        self.start = time.perf_counter()

    def __call__(self, task: str, done: int, total: int | None) -> None:
        if not self.enabled:
            return
        if task != self._task:
            self.close()
            self._task = task
            self._bar = tqdm(total=total, desc=task, file=sys.stderr, leave=True,
                             dynamic_ncols=True, mininterval=0.5)
        bar = self._bar
        if total is not None and bar.total != total:
            bar.total = total
        bar.update(done - bar.n)
        if total is not None and done >= total:
            self.close()

    def close(self) -> None:
        """Close the open bar (at the end of a task or of the command)."""
        if self._bar is not None:
            self._bar.close()
        self._bar = None
        self._task = None
