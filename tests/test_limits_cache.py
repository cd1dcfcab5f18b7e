"""The file cache of the physical limits: keyed by all that sets a limit, robust to any file."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from drifter import _version, limits
from drifter.limits import LimitResult, cache, direct, minimum_time, shooting
from drifter.params import DrifterParams

P = DrifterParams()


def _fake_result(r: float = 2.0, nodes: int = 201) -> LimitResult:
    """A limit of the real size (an entry of about 20 kB), without solving anything."""
    t = np.linspace(0.0, 48.0, nodes)
    x = np.column_stack([np.linspace(0.0, r, nodes), np.zeros(nodes), np.zeros(nodes)])
    return LimitResult(r=r, band=None, d0=0.0, T=48.0, T_direct=48.01, agree=True, t=t, x=x,
                       u_rate=np.zeros(nodes - 1), arcs=(26.0, 6.0, 16.0), T_end=48.0)


@pytest.fixture()
def counted(tmp_path, monkeypatch):
    """An empty cache whose limits are 'computed' by a stub that counts its calls."""
    monkeypatch.setenv("DRIFTER_CACHE_DIR", str(tmp_path))
    calls = []

    def compute(r, band, p, d0, tol):
        calls.append((r, band, d0, tol))
        return _fake_result(r)

    monkeypatch.setattr(limits, "_compute", compute)
    limits._minimum_time_cached.cache_clear()
    yield calls
    limits._minimum_time_cached.cache_clear()


def _entry(r=2.0, band=None, d0=0.0, tol=0.1):
    return cache.entry_path(limits._request(r, band, P, d0, tol))


def test_every_setting_is_part_of_the_key(monkeypatch):
    base = limits._request(2.0, None, P, 0.0, 0.1)
    variants = [
        limits._request(2.5, None, P, 0.0, 0.1),
        limits._request(2.0, 0.02, P, 0.0, 0.1),
        limits._request(2.0, None, P, 1.0, 0.1),
        limits._request(2.0, None, P, 0.0, 1e-9),
        limits._request(2.0, None, P.replace(dp0=-0.01), 0.0, 0.1),
        {**base, "direct": dataclasses.asdict(dataclasses.replace(direct.SETTINGS, n1=100))},
        {**base, "shooting": dataclasses.asdict(dataclasses.replace(shooting.SETTINGS, rtol=1e-9))},
    ]
    paths = {cache.entry_path(base)} | {cache.entry_path(v) for v in variants}
    assert len(paths) == 1 + len(variants)
    monkeypatch.setattr(_version, "__version__", "0.0.0-other")
    assert cache.entry_path(base) not in paths
    monkeypatch.undo()
    monkeypatch.setattr(cache, "FORMAT", cache.FORMAT + 1)
    assert cache.entry_path(base) not in paths


def test_entry_of_another_version_is_not_used(tmp_path, monkeypatch):
    request = limits._request(2.0, None, P, 0.0, 0.1)
    cache.store(request, {"T": 1.0}, tmp_path)
    assert cache.load(request, dict, tmp_path) == {"T": 1.0}
    # Even under the same file name, the stored request must be the one asked for.
    path = cache.entry_path(request, tmp_path)
    monkeypatch.setattr(_version, "__version__", "0.0.0-other")
    path.rename(cache.entry_path(request, tmp_path))
    assert cache.load(request, dict, tmp_path) is None


def test_tolerance_is_keyed_end_to_end(tmp_path, monkeypatch):
    # The solvers differ by about 3 ms at rest at 2 m: agreed within 0.1 s, not within 1e-6 s.
    # Before tol was keyed, the tol = 0.1 file answered the tol = 1e-6 request.
    monkeypatch.setenv("DRIFTER_CACHE_DIR", str(tmp_path))
    limits._minimum_time_cached.cache_clear()
    assert minimum_time(2.0, None, P, tol=0.1).agree
    limits._minimum_time_cached.cache_clear()
    with pytest.warns(UserWarning, match="disagree beyond 1e-06 s"):
        strict = minimum_time(2.0, None, P, tol=1e-6)
    assert not strict.agree
    assert len(list((tmp_path / "limits").glob("*.json"))) == 2
    limits._minimum_time_cached.cache_clear()


def test_memory_cache_follows_the_cache_folder(counted, tmp_path, monkeypatch):
    first = minimum_time(2.0)
    assert minimum_time(2.0) is first and len(counted) == 1  # from memory
    other = tmp_path / "elsewhere"
    monkeypatch.setenv("DRIFTER_CACHE_DIR", str(other))
    minimum_time(2.0)
    assert len(counted) == 2 and _entry().exists()  # _entry(): in the folder now set
    minimum_time(2.0, cache=False)
    assert len(counted) == 3  # no file cache: memory only, kept apart from the folders'


@pytest.mark.parametrize("content", [
    b"[]", b'"x"', b'{"r": "nope"}', b"null", b"3.5", b"", b"{not json", b"\xff\xfe\x00",
    b"[" * 100_000, b"1" * 5000,
])
def test_malformed_file_is_recomputed_and_replaced(counted, content):
    path = _entry()
    path.parent.mkdir(parents=True)
    path.write_bytes(content)
    res = minimum_time(2.0)
    assert len(counted) == 1 and res.T == 48.0
    limits._minimum_time_cached.cache_clear()
    assert cache.load(limits._request(2.0, None, P, 0.0, 0.1), LimitResult.from_dict) is not None
    assert minimum_time(2.0).T == 48.0 and len(counted) == 1  # the replaced file answers


def _bad_results():
    good = _fake_result().to_dict()
    yield []
    yield {**good, "r": "nope"}
    yield {**good, "agree": 1}
    yield {**good, "T": True}
    yield {**good, "T": 10 ** 400}
    yield {**good, "t": "0 1 2"}
    yield {**good, "x": [row[:2] for row in good["x"]]}
    yield {**good, "x": good["x"][:-1]}
    yield {**good, "u_rate": good["u_rate"] + [0.0]}
    yield {**good, "arcs": [None, 1.0, 2.0]}
    yield {k: v for k, v in good.items() if k != "T_end"}
    yield {**good, "extra": 1}


@pytest.mark.parametrize("result", list(_bad_results()))
def test_entry_with_the_right_request_but_a_bad_result_is_absent(counted, result):
    request = limits._request(2.0, None, P, 0.0, 0.1)
    cache.store(request, result)
    assert cache.load(request, LimitResult.from_dict) is None
    assert minimum_time(2.0).T == 48.0 and len(counted) == 1


def test_entry_copied_under_another_name_is_absent(counted):
    minimum_time(2.0)
    _entry().rename(_entry(r=3.0))  # a 2 m limit where the 3 m one belongs
    assert minimum_time(3.0).r == 3.0 and len(counted) == 2


def test_unreadable_entry_is_recomputed_with_a_warning(counted):
    _entry().mkdir(parents=True)  # a folder where the file belongs: cannot be read or replaced
    with pytest.warns(UserWarning, match="could not write the limits cache"):
        assert minimum_time(2.0).T == 48.0
    assert len(counted) == 1


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=20)


# A complete entry with some fields replaced by arbitrary JSON, or arbitrary JSON alone.
mutated_results = st.fixed_dictionaries(
    {k: st.just(v) | json_values for k, v in _fake_result(nodes=4).to_dict().items()})


@hsettings(max_examples=300)
@given(mutated_results | json_values)
def test_from_dict_refuses_anything_else_with_value_error(data):
    try:
        res = LimitResult.from_dict(data)
    except ValueError:
        return
    assert res.x.shape == (res.t.size, 3) and res.u_rate.shape == (res.t.size - 1,)
    assert all(isinstance(v, float) for v in (res.r, res.d0, res.T, res.T_direct, res.T_end))
    assert isinstance(res.agree, bool) and all(isinstance(a, float) for a in res.arcs)


def test_result_round_trip_and_read_only():
    res = _fake_result()
    again = LimitResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert np.array_equal(again.x, res.x) and again.arcs == res.arcs and again.T == res.T
    with pytest.raises(ValueError):
        res.x[0, 0] = 1.0  # shared by the memory cache: never changed in place


def _write_often(args):
    request, result, folder, times = args
    for _ in range(times):
        cache.store(request, result, folder)


@pytest.mark.slow
def test_concurrent_writers_never_show_a_partial_file(tmp_path):
    request = limits._request(2.0, None, P, 0.0, 0.1)
    result = _fake_result().to_dict()
    cache.store(request, result, tmp_path)
    ctx = multiprocessing.get_context("spawn")
    writers = [ctx.Process(target=_write_often, args=((request, result, tmp_path, 300),))
               for _ in range(2)]
    for w in writers:
        w.start()
    reads = 0
    while any(w.is_alive() for w in writers) or reads < 50:
        assert cache.load(request, LimitResult.from_dict, tmp_path) is not None
        reads += 1
    for w in writers:
        w.join()
        assert w.exitcode == 0
    assert [p.name for p in tmp_path.iterdir()] == [cache.entry_path(request, tmp_path).name]
