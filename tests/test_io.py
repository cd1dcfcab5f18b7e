"""Files: atomic writes under concurrency, JSON without non-finite numbers, TOML errors with the file."""

from __future__ import annotations

import json
import math
import multiprocessing

import numpy as np
import pytest

from drifter.io import atomic_path, atomic_write, read_toml, write_json
from drifter.params import DrifterParams, ParameterError


def _hammer(args: tuple[str, int]) -> int:
    path, tag = args
    for i in range(3000):
        atomic_write(path, f"{tag} {i}\n" * 50)
    return tag


@pytest.mark.slow
def test_two_processes_writing_one_file_never_collide(tmp_path):
    target = tmp_path / "shared.txt"
    with multiprocessing.get_context("fork").Pool(2) as pool:
        assert sorted(pool.map(_hammer, [(str(target), 1), (str(target), 2)])) == [1, 2]
    lines = target.read_text().splitlines()
    assert len(lines) == 50 and len(set(lines)) == 1  # one whole write, never a mix
    assert [p.name for p in tmp_path.iterdir()] == ["shared.txt"]  # no temporary left


def test_an_interrupted_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "figure.png"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_bytes(b"half a new fi")
        raise KeyboardInterrupt
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["figure.png"]


def test_json_writes_non_finite_numbers_as_null(tmp_path):
    data = {"settling": math.inf, "x": [np.nan, np.float64(2.5)], "n": np.int64(3)}
    path = write_json(tmp_path / "m.json", data)
    assert json.loads(path.read_text()) == {"settling": None, "x": [None, 2.5], "n": 3}


def test_a_toml_syntax_error_names_the_file(tmp_path):
    bad = tmp_path / "mine.toml"
    bad.write_text("[drifter]\nk = = 3\n")
    with pytest.raises(ValueError, match="mine.toml: not valid TOML"):
        read_toml(bad)
    with pytest.raises(ValueError, match="mine.toml"):
        DrifterParams.from_toml(bad)


def test_a_bad_value_in_a_params_file_names_the_file_and_the_key(tmp_path):
    bad = tmp_path / "drifter.toml"
    bad.write_text("[drifter]\nk = -3.0\n")
    with pytest.raises(ParameterError, match=r"drifter.toml: parameter 'k' must be > 0"):
        DrifterParams.from_toml(bad)
