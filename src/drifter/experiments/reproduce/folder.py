"""The report folder appears whole or not at all.

The report is written into a uniquely named temporary folder next to the target and
renamed into place once complete, replacing an earlier report only then. An interrupted
or failed run removes its temporary folder and leaves the earlier report as it was: no
old ``report.md`` ever sits beside new, partial files.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from drifter.io import follow_umask

__all__ = ["check_target", "staged_folder"]

# A folder holding one of these (or nothing) is a report folder ``reproduce`` may replace.
REPORT_MARKER = "report.md"


def check_target(out: Path) -> None:
    """Refuse a target that exists and is not a report folder (it would be replaced whole)."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / REPORT_MARKER).is_file():
        raise ValueError(f"{out} holds files and no {REPORT_MARKER}: not a report folder, "
                         "so it is not replaced; choose another --out")


@contextlib.contextmanager
def staged_folder(out: str | Path) -> Iterator[Path]:
    """A new temporary folder beside ``out``; on success it becomes ``out``.

    On any exception (``KeyboardInterrupt`` included) the temporary folder is removed
    and ``out`` is untouched.
    """
    out = Path(out).absolute()
    check_target(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        yield staging
        check_target(out)
        follow_umask(staging)  # mkdtemp made it private
        _replace(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _replace(staging: Path, out: Path) -> None:
    """Rename ``staging`` to ``out``; an existing ``out`` is moved aside first, then removed."""
    if not out.exists():
        os.rename(staging, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
    os.rename(out, old / out.name)
    try:
        os.rename(staging, out)
    except BaseException:
        os.rename(old / out.name, out)
        raise
    finally:
        if out.exists():
            shutil.rmtree(old, ignore_errors=True)
