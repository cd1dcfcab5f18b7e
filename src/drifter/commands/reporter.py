"""Progress bars for the command line: the :class:`drifter.progress.Progress` the CLI supplies."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

__all__ = ["BarReporter"]

# A task without a total: its name and time, and the count once something is done.
_UNSIZED = "{desc}: {elapsed}{postfix}"


class BarReporter:
    """One tqdm bar per task on stderr; a new task closes the bar of the previous one.

    A task of unknown size shows its name, the count done (once there is one) and the time
    it has taken, not an empty bar; a task of nothing to do shows nothing. ``enabled=False``
    reports nothing (``--quiet``).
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
            if total == 0:
                return
            self._task = task
            self._bar = tqdm(total=total, desc=task, file=sys.stderr, leave=True,
                             dynamic_ncols=True, mininterval=0.5,
                             bar_format=_UNSIZED if total is None else None)
        bar = self._bar
        if total is not None and bar.total != total:
            bar.total = total
        bar.update(done - bar.n)
        if total is None and done:
            bar.set_postfix_str(f"{done} done", refresh=False)
        if total is not None and done >= total:
            self.close()

    def close(self) -> None:
        """Close the open bar (at the end of a task or of the command)."""
        if self._bar is not None:
            self._bar.close()
        self._bar = None
        self._task = None
