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


def test_non_increasing_time_names_file_line_and_plain_values(tmp_path: Path) -> None:
    rows = _rows()
    rows[7][0] = rows[6][0]  # repeated time stamp in data row 7: file line 9 (header = 1)
    path = _write(tmp_path / "t.csv", "t,depth,actuator", rows)
    with pytest.raises(LogError, match=r"'t' is not strictly increasing at line 9 "
                                       r"\(t = 6 then 6\)$"):
        read_log(path)


def test_line_numbers_count_blank_lines_and_dropped_rows(tmp_path: Path) -> None:
    """Lines are physical file lines: blank lines and dropped rows do not shift them."""
    lines = ["t,depth,actuator", "0,1,0", "", "1,1,0", "2,,0", "3,1,0", "4,1,0", "4,1,0", "6,1,0"]
    path = tmp_path / "b.csv"
    path.write_text("\n".join(lines) + "\n")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with pytest.raises(LogError, match=r"at line 8 \(t = 4 then 4\)"):
            read_log(path, max_nan_fraction=0.5)


def test_a_few_nan_rows_are_dropped_and_counted(tmp_path: Path) -> None:
    rows = _rows(40)
    rows[5][1] = "nan"
    rows[9][2] = ""  # empty field counts as missing
    path = _write(tmp_path / "n.csv", "t,depth,actuator", rows)
    with pytest.warns(LogWarning, match=r"dropped 2 of 40 rows .*\(lines 7, 11\)"):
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


def test_up_positive_depth_refused_with_the_flip_suggested(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="positive up.*negate the column"):
        DrifterLog(t=np.arange(10.0), depth=-np.arange(10.0), actuator=np.zeros(10))
    rows = [[float(i), -0.5 * i, 1.0] for i in range(40)]  # a dive to 19.5 m, up-positive
    path = _write(tmp_path / "up.csv", "t,depth,actuator", rows)
    with pytest.raises(LogError, match=r"39 of 40 depths are above the surface \(median -9.75 m\)"):
        read_log(path)
    log = read_log(path, columns={"depth": "-depth"})
    assert log.depth.max() == 19.5 and log.depth.min() == 0.0


def test_small_negative_depth_from_noise_accepted() -> None:
    log = DrifterLog(t=np.arange(10.0), depth=np.full(10, -0.02), actuator=np.zeros(10))
    assert log.depth.min() == pytest.approx(-0.02)


def test_noise_above_the_surface_is_kept_and_counted(tmp_path: Path) -> None:
    """At the surface, -0.02 m plus 1 cm of noise: half the samples read above it. That
    is sensor noise, not a sign flip: kept as recorded, counted in a warning."""
    rng = np.random.default_rng(3)
    depth = -0.02 + 0.01 * rng.standard_normal(200)
    rows = [[float(i), d, 0.0] for i, d in enumerate(depth)]
    path = _write(tmp_path / "s.csv", "t,depth,actuator", rows)
    above = int(np.sum(depth < 0))
    assert above > 150
    with pytest.warns(LogWarning, match=rf"{above} of 200 depths are above the surface"):
        log = read_log(path)
    np.testing.assert_array_equal(log.depth, depth)


def test_a_handful_of_spikes_above_the_surface_is_kept_and_counted(tmp_path: Path) -> None:
    rows = [[float(i), 0.1 * i, 50.0] for i in range(100)]
    for i, spike in ((2, -0.4), (3, -1.5), (40, -1.2)):
        rows[i][1] = spike
    path = _write(tmp_path / "k.csv", "t,depth,actuator", rows)
    with pytest.warns(LogWarning, match=r"3 of 100 depths are above the surface \(lowest "
                                        r"-1.5 m at line 5\)"):
        log = read_log(path)
    assert log.depth[3] == -1.5 and len(log) == 100


def test_non_numeric_cell_in_a_required_column_is_an_error(tmp_path: Path) -> None:
    """Text that is not a number is not a gap: an error naming its line and column (the
    dropped-NaN repair is for empty cells and 'nan' only)."""
    for text in ("abc", "12,5", "n/a", "--"):
        rows = _rows(40)
        rows[10][2] = f'"{text}"'  # quoted, so a comma stays inside the cell
        path = _write(tmp_path / "x.csv", "t,depth,actuator", rows)
        with pytest.raises(LogError, match=rf"line 12, column 'actuator': '{text}' is not a number"):
            read_log(path)


def test_text_in_an_optional_column_is_unknown(tmp_path: Path) -> None:
    rows = [[float(i), 1.0, 0.0, "?" if i == 4 else 0.1] for i in range(10)]
    log = read_log(_write(tmp_path / "v.csv", "t,depth,actuator,velocity", rows))
    assert math.isnan(log.velocity[4]) and log.velocity[5] == 0.1


def test_columns_chosen_by_name_with_a_sign(tmp_path: Path) -> None:
    """A glider-style header: t_s, depth_m and a ballast volume positive when buoyant."""
    rows = [[2.0 * i, 0.1 * i, -3.0 * i, 20.0] for i in range(10)]
    path = _write(tmp_path / "g.csv", "t_s,depth_m,Ballast [cc],temp", rows)
    with pytest.raises(LogError, match=r"missing column\(s\) \['t', 'depth', 'actuator'\].*"
                                       r"columns="):
        read_log(path)
    log = read_log(path, columns={"t": "t_s", "depth": "depth_m", "actuator": "-ballast"})
    np.testing.assert_array_equal(log.t, 2.0 * np.arange(10))
    np.testing.assert_array_equal(log.actuator, 3.0 * np.arange(10))
    with pytest.raises(LogError, match=r"column 'pitch' chosen for 'actuator' is not in the header"):
        read_log(path, columns={"t": "t_s", "depth": "depth_m", "actuator": "pitch"})
    with pytest.raises(LogError, match=r"unknown column choice\(s\) \['time'\]"):
        read_log(path, columns={"time": "t_s"})


def test_write_log_is_atomic_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    log = DrifterLog(t=np.arange(10.0), depth=np.ones(10), actuator=np.zeros(10), name="w")
    target = tmp_path / "sub" / "w.csv"
    write_log(log, target)
    target.write_text("old")
    write_log(log, target)
    assert read_log(target).t.size == 10
    assert sorted(p.name for p in target.parent.iterdir()) == ["w.csv"]


def test_flags_must_be_binary() -> None:
    pump = np.zeros(10)
    pump[3] = 2.0
    with pytest.raises(LogError, match=r"'pump' must be 0 or 1, got 2 at sample 3$"):
        DrifterLog(t=np.arange(10.0), depth=np.ones(10), actuator=np.zeros(10), pump=pump)


def test_flag_error_in_a_file_names_its_line(tmp_path: Path) -> None:
    rows = [[float(i), 1.0, 0.0, 0] for i in range(10)]
    rows[4][3] = 3
    path = _write(tmp_path / "f.csv", "t,depth,actuator,valve", rows)
    with pytest.raises(LogError, match=r"'valve' must be 0 or 1, got 3 at line 6$"):
        read_log(path)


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
