"""The line protocol: sentences read back exactly, every kind of bad line counted, random bytes survived."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drifter.runtime.protocol import (
    MAX_LINE,
    MAX_UNSIGNED,
    RANGES,
    Command,
    Counts,
    Hello,
    LineFramer,
    Query,
    Sample,
    checksum,
    decode,
    encode,
    read_messages,
)


def within(name):
    """Every float of the protocol's range for ``name``."""
    low, high = RANGES[name]
    return st.floats(low, high)


def reading(name):
    return st.one_of(within(name), st.just(math.nan))  # NaN: missing


def test_the_checksum_is_the_xor_of_the_body():
    assert checksum(b"DRQRY") == ord("D") ^ ord("R") ^ ord("Q") ^ ord("R") ^ ord("Y")
    assert encode(Query()) == b"$DRQRY*%02X\r\n" % checksum(b"DRQRY")


def test_a_sample_sentence_as_firmware_writes_it():
    line = b"$DRFTR,12,12.0,10.25,,03*"
    line += b"%02X" % checksum(line[1:-1])
    sample = decode(line)
    assert (sample.seq, sample.t, sample.depth, sample.status) == (12, 12.0, 10.25, 3)
    assert math.isnan(sample.actuator)  # an empty field: a missing reading


@given(st.integers(0, MAX_UNSIGNED), within("t"), reading("depth"), reading("actuator"), st.integers(0, 255))
def test_samples_read_back_exactly(seq, t, depth, actuator, status):
    sample = Sample(seq, t, depth, actuator, status)
    line = encode(sample)
    assert len(line) <= MAX_LINE and line.endswith(b"\r\n")
    back = decode(line.rstrip(b"\r\n"))
    assert (back.seq, back.t, back.status) == (seq, t, status)
    for a, b in ((back.depth, depth), (back.actuator, actuator)):
        assert a == b or (math.isnan(a) and math.isnan(b))


@given(st.integers(0, MAX_UNSIGNED), within("target"), st.integers(0, 255))
def test_commands_read_back_exactly(seq, target, flags):
    assert decode(encode(Command(seq, target, flags)).strip()) == Command(seq, target, flags)


def test_a_hello_reads_back():
    hello = Hello(1, 0.5, 100.0, "float-7")
    assert decode(encode(hello).strip()) == hello


def _with_checksum(body: bytes) -> bytes:
    return b"$" + body + b"*%02X" % checksum(body)


@pytest.mark.parametrize("line, kind", [
    (b"hello world", "garbage"),
    (b"$DRFTR,1,2.0,3.0,4.0,00", "truncated"),
    (b"$DRFTR,1,2.0,3.0,4.0,00*4", "truncated"),
    (b"$DRFTR,1,2.0,3.0,4.0,00*00", "checksum"),
    (b"$DRFTR,1,2.0,3.0,4.0,00*ZZ", "garbage"),
    (_with_checksum(b"DRFTR,1,2.0,3.0"), "malformed"),
    (_with_checksum(b"DRFTR,1,2.0,nan,4.0,00"), "malformed"),
    (_with_checksum(b"DRFTR,-1,2.0,3.0,4.0,00"), "malformed"),
    (_with_checksum(b"DRFTR,1,2.0,3.0,4.0,0"), "malformed"),
    (_with_checksum(b"DRCMD,1, 5.0,00"), "malformed"),
    (_with_checksum(b"DRHLO,1,0,100,x"), "malformed"),
    (_with_checksum(b"GPGGA,1,2"), "unknown"),
    (b"$DR\xffTR,1*00", "garbage"),
])
def test_every_bad_line_is_counted_in_its_kind(line, kind):
    counts = Counts()
    assert read_messages(LineFramer(counts), line + b"\r\n") == []
    assert getattr(counts, kind) == 1 and counts.ignored() == 1 and counts.sentences == 0


def test_a_sentence_behind_garbage_on_its_line_survives():
    counts = Counts()
    good = encode(Sample(3, 3.0, 1.0, 2.0))
    messages = read_messages(LineFramer(counts), b"\x00\x17noise" + good)
    assert messages == [Sample(3, 3.0, 1.0, 2.0)] and counts.garbage == 1


def test_the_framer_joins_chunks_and_drops_overlong_and_cut_lines():
    counts = Counts()
    framer = LineFramer(counts)
    good = encode(Sample(1, 1.0, 2.0, 3.0))
    lines = [framer.feed(good[:i]) + framer.feed(good[i:]) for i in range(1, len(good))]
    assert all(found == [good.rstrip(b"\r\n")] for found in lines)
    assert framer.feed(b"x" * 500) == [] and framer.feed(b"y" * 500 + b"\n" + good) == [good.rstrip(b"\r\n")]
    assert counts.overlong == 1  # one long line, however it came
    framer.feed(good[:20])
    framer.flush()  # the link went down mid-line
    assert counts.truncated == 1
    assert framer.feed(good) == [good.rstrip(b"\r\n")]  # nothing of the cut line leaks into the next


def test_a_thousand_random_byte_strings_are_counted_and_ignored():
    rng = np.random.default_rng(7)
    counts = Counts()
    framer = LineFramer(counts)
    samples = []
    for k in range(1000):
        junk = bytes(rng.integers(0, 256, rng.integers(1, 100)).astype(np.uint8))
        junk = b"~" + junk.replace(b"\n", b"").replace(b"$", b"")  # one line that is no sentence
        samples += read_messages(framer, junk + b"\n" + encode(Sample(k, float(k), 1.0, 2.0)))
    assert [s.seq for s in samples] == list(range(1000))  # every sentence between them read
    assert counts.garbage == 1000 and counts.ignored() == 1000 and counts.sentences == 1000


def test_random_streams_never_raise():
    rng = np.random.default_rng(11)
    counts = Counts()
    framer = LineFramer(counts)
    for _ in range(1000):
        alphabet = np.frombuffer(b"$*,\r\n0123456789ABCDEFDRFTRCMDHLOQY.-e", dtype=np.uint8)
        data = bytes(rng.choice(alphabet, rng.integers(1, 200)))
        for message in read_messages(framer, data):
            assert isinstance(message, (Sample, Command, Hello, Query))
    assert counts.ignored() > 0


@pytest.mark.parametrize("body", [
    b"DRCMD,0,1e999,00",  # a literal that overflows to inf
    b"DRCMD,0,-1e999,00",
    b"DRCMD,0,1e7,00",  # finite, beyond any actuator
    b"DRFTR,0,1e999,5.0,0.0,00",
    b"DRFTR,0,1e300,5.0,0.0,00",
    b"DRFTR,0,-1.0,5.0,0.0,00",
    b"DRFTR,1000000000000000000000000000000,1.0,5.0,0.0,00",
    b"DRFTR,4294967296,1.0,5.0,0.0,00",  # one past a uint32_t
    b"DRFTR,0,1.0,1e308,0.0,00",
    b"DRFTR,0,1.0,5.0,-1e999,00",
    b"DRHLO,1,1e300,100,x",
    b"DRHLO,1,1e-300,100,x",
    b"DRHLO,1,1.0,1e5,x",
    b"DRHLO,99999999999,1.0,100,x",
])
def test_numbers_outside_their_range_are_malformed(body):
    counts = Counts()
    assert read_messages(LineFramer(counts), _with_checksum(body) + b"\r\n") == []
    assert counts.malformed == 1 and counts.ignored() == 1


@pytest.mark.parametrize("name", sorted(RANGES))
def test_the_ranges_are_those_of_the_protocol_page(name):
    low, high = RANGES[name]
    page = (Path(__file__).parents[1] / "docs" / "protocol.md").read_text()
    assert f"| `{name}` | {low:g} | {high:g} |" in page
