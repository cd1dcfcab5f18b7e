"""The report folder appears whole or not at all, also when ``drifter reproduce`` is interrupted."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drifter.experiments.reproduce.folder import staged_folder

OLD = {"report.md": "old report\n", "figures/fig4_sigmoid.png": "old figure\n"}


def _old_report(folder: Path) -> None:
    for name, text in OLD.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)


def _files(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): p.read_text() for p in folder.rglob("*") if p.is_file()}


def test_success_replaces_the_old_report_whole(tmp_path):
    out = tmp_path / "report"
    _old_report(out)
    with staged_folder(out) as folder:
        (folder / "report.md").write_text("new\n")
        assert _files(out) == OLD  # untouched until the new one is complete
    assert _files(out) == {"report.md": "new\n"}
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_failure_leaves_the_old_report_and_no_temporary_folder(tmp_path, error):
    out = tmp_path / "report"
    _old_report(out)
    with pytest.raises(error), staged_folder(out) as folder:
        (folder / "report.md").write_text("partial\n")
        raise error
    assert _files(out) == OLD
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


def test_a_folder_of_other_files_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine\n")
    with pytest.raises(ValueError, match="not a report folder"), staged_folder(tmp_path):
        pass
    assert _files(tmp_path) == {"notes.txt": "mine\n"}


def _group(pgid: int) -> list[tuple[int, str]]:
    """(pid, state) of every process in process group ``pgid`` that has not exited (zombies
    have: a parent that does not reap, such as some containers' init, leaves them)."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            stat = (entry / "stat").read_text()
        except (OSError, ValueError):
            continue
        state, _, group = stat.rsplit(")", 1)[1].split()[:3]
        if int(group) == pgid and state != "Z":
            found.append((int(entry.name), state))
    return found


def _children(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError):
            continue
        kids += [int(entry.name)] if ppid == pid else []
    return kids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("how", ["SIGTERM to the command", "SIGINT to its process group (Ctrl-C)"])
def test_interrupted_command_ends_its_workers_and_keeps_the_old_report(tmp_path, how):
    out = tmp_path / "report"
    _old_report(out)
    proc = subprocess.Popen([sys.executable, "-m", "drifter.cli", "reproduce", "--quick", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while not _children(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # the worker processes are at work
    assert proc.poll() is None, proc.communicate()
    if how.startswith("SIGTERM"):
        os.kill(proc.pid, signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    deadline = time.monotonic() + 10
    while _group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _group(proc.pid) == []
    assert _files(out) == OLD
    assert [p.name for p in tmp_path.iterdir()] == ["report"]
