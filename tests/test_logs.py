"""Drifter CSV logs: round trip, tolerant header, and errors that name the problem."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from drifter.logs import DrifterLog, LogError, LogWarning, read_log, write_log


def _write(path: Path, header: str, rows: list[list[object]]) -> Path:
    lines = [header] + [",".join(str(v) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _rows(n: int = 20) -> list[list[object]]:
    return [[float(i), 0.1 * i, 2.0 * i] for i in range(n)]


def test_round_trip_keeps_every_column_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    n = 50
    log = DrifterLog(
        t=np.cumsum(rng.uniform(0.5, 1.5, n)),
        depth=rng.uniform(0, 30, n),
        actuator=rng.uniform(-460, 460, n),
        pump=rng.integers(0, 2, n).astype(float),
        valve=np.zeros(n),
        velocity=rng.normal(0, 0.2, n),
        name="x",
    )
    back = read_log(write_log(log, tmp_path / "x.csv"))
    assert back.columns == log.columns
    for col in log.columns:
        np.testing.assert_array_equal(getattr(back, col), getattr(log, col))
    assert back.dropped_rows == 0


def test_header_case_units_and_extra_columns(tmp_path: Path) -> None:
    path = _write(tmp_path / "a.csv", "Time_stamp,T [s], Depth [m],ACTUATOR (unit),temp",
                  [["x", i, 0.5 * i, 3.0, 12.0] for i in range(10)])
    log = read_log(path)
    assert log.columns == ("t", "depth", "actuator")
    np.testing.assert_array_equal(log.t, np.arange(10.0))
    np.testing.assert_array_equal(log.depth, 0.5 * np.arange(10.0))
    assert log.pump is None and log.velocity is None


@pytest.mark.parametrize("missing", ["t", "depth", "actuator"])
def test_missing_column_is_named(tmp_path: Path, missing: str) -> None:
    cols = [c for c in ("t", "depth", "actuator") if c != missing]
    path = _write(tmp_path / "m.csv", ",".join(cols), [[1.0, 2.0]] * 10)
    with pytest.raises(LogError, match=rf"missing column.*'{missing}'"):
        read_log(path)


def test_non_increasing_time_names_row(tmp_path: Path) -> None:
    rows = _rows()
    rows[7][0] = rows[6][0]  # repeated time stamp
    path = _write(tmp_path / "t.csv", "t,depth,actuator", rows)
    with pytest.raises(LogError, match=r"'t' is not strictly increasing at row 7"):
        read_log(path)


def test_a_few_nan_rows_are_dropped_and_counted(tmp_path: Path) -> None:
    rows = _rows(40)
    rows[5][1] = "nan"
    rows[9][2] = ""  # empty field counts as missing
    path = _write(tmp_path / "n.csv", "t,depth,actuator", rows)
    with pytest.warns(LogWarning, match="dropped 2 of 40 rows"):
        log = read_log(path)
    assert log.dropped_rows == 2 and len(log) == 38
    assert 5.0 not in log.t and 9.0 not in log.t


def test_too_many_nan_rows_refused(tmp_path: Path) -> None:
    rows = _rows(20)
    for i in (2, 4, 6):
        rows[i][1] = "nan"
    path = _write(tmp_path / "n.csv", "t,depth,actuator", rows)
    with pytest.raises(LogError, match=r"too many NaN.*3 of 20"):
        read_log(path, max_nan_fraction=0.1)


def test_empty_and_header_only_files(tmp_path: Path) -> None:
    empty = tmp_path / "e.csv"
    empty.write_text("")
    with pytest.raises(LogError, match="empty"):
        read_log(empty)
    with pytest.raises(LogError, match="no data rows"):
        read_log(_write(tmp_path / "h.csv", "t,depth,actuator", []))


def test_up_positive_depth_refused() -> None:
    with pytest.raises(LogError, match="positive down"):
        DrifterLog(t=np.arange(10.0), depth=-np.arange(10.0), actuator=np.zeros(10))


def test_small_negative_depth_from_noise_accepted() -> None:
    log = DrifterLog(t=np.arange(10.0), depth=np.full(10, -0.02), actuator=np.zeros(10))
    assert log.depth.min() == pytest.approx(-0.02)


def test_flags_must_be_binary() -> None:
    pump = np.zeros(10)
    pump[3] = 2.0
    with pytest.raises(LogError, match=r"'pump' must be 0 or 1.*row 3"):
        DrifterLog(t=np.arange(10.0), depth=np.ones(10), actuator=np.zeros(10), pump=pump)


def test_pump_and_valve_together_become_unknown() -> None:
    pump, valve = np.zeros(10), np.zeros(10)
    pump[4] = valve[4] = 1.0
    with pytest.warns(LogWarning, match="pump and valve both 1"):
        log = DrifterLog(t=np.arange(10.0), depth=np.ones(10), actuator=np.zeros(10),
                         pump=pump, valve=valve)
    assert math.isnan(log.pump[4]) and math.isnan(log.valve[4])


def test_clean_log_gives_no_warning(tmp_path: Path) -> None:
    path = _write(tmp_path / "c.csv", "t,depth,actuator,pump,valve",
                  [[float(i), 1.0, 0.0, 0, 0] for i in range(10)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_log(path)


def test_boolean_words_in_flag_columns(tmp_path: Path) -> None:
    path = _write(tmp_path / "b.csv", "t,depth,actuator,pump,valve",
                  [[float(i), 1.0, -float(i), "True" if i % 2 else "false", "no"]
                   for i in range(10)])
    log = read_log(path)
    np.testing.assert_array_equal(log.pump, np.arange(10) % 2)
    np.testing.assert_array_equal(log.valve, np.zeros(10))
