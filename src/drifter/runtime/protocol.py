"""The line protocol between a drifter and its runtime: NMEA-like ASCII sentences with a checksum.

A sentence is ``$ADDRESS,FIELD,...*HH`` and a line end (CR LF; a bare LF is accepted):
``HH`` is the XOR of every byte between ``$`` and ``*``, two hex digits. The drifter
sends ``DRHLO`` (hello) and ``DRFTR`` (a sample); the runtime sends ``DRQRY`` (asks for
a hello) and ``DRCMD`` (the command answering a sample). Numbers are decimal
(``-12.5``, ``1e-3``); a missing reading is an empty field. The full grammar, the units
and the timing are in ``docs/protocol.md``.

Anything else is counted and ignored (:class:`Counts`): a line without a sentence
(garbage), one cut before its checksum (truncated), a checksum that does not match, a
sentence whose fields do not parse or carry a number outside its range (malformed,
:data:`RANGES`, :data:`MAX_UNSIGNED`), an unknown address, a line longer than
:data:`MAX_LINE` bytes (overlong). :class:`LineFramer` cuts a byte stream into lines;
bytes before a line's last ``$`` are garbage in front of a sentence, which survives.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import re
from dataclasses import dataclass
from typing import ClassVar

__all__ = [
    "MAX_LINE",
    "MAX_UNSIGNED",
    "PROTOCOL_VERSION",
    "RANGES",
    "RELEASE",
    "Command",
    "Counts",
    "Hello",
    "LineFramer",
    "ProtocolError",
    "Query",
    "Sample",
    "Status",
    "checksum",
    "decode",
    "encode",
    "read_messages",
]

PROTOCOL_VERSION = 1
MAX_LINE = 120  # bytes of a line, its end included: longer is no sentence of this protocol
RELEASE = 0x01  # command flag: drop the weight
MAX_UNSIGNED = 2**32 - 1  # largest seq or version: a firmware's uint32_t

# The range [low, high] of each number a sentence carries; outside it (or not finite) the
# sentence is malformed: a number no drifter sends is a corrupt one, refused before use.
RANGES: dict[str, tuple[float, float]] = {
    "dt": (1e-3, 3600.0),  # s: from a millisecond to an hour
    "max_depth": (0.1, 11000.0),  # m: no sea is deeper than 11,000 m
    "t": (0.0, 1e10),  # s: the drifter's clock; seconds since 1970 fit (to the year 2286)
    "depth": (-11000.0, 11000.0),  # m
    "actuator": (-1e6, 1e6),  # unit: far beyond any bladder's end stops
    "target": (-1e6, 1e6),  # unit
}


class Status:
    """Bits of a sample's status field (two hex digits)."""

    PUMP = 0x01  # the pump ran during the interval that ended at this sample
    VALVE = 0x02  # the valve was open during it
    RELEASED = 0x04  # the drop weight is gone
    AUTONOMOUS = 0x08  # the drifter ascends on its own: no valid command for its link timeout
    MISSED = 0x10  # the previous sample got no valid command in time


class ProtocolError(ValueError):
    """A line that is no valid sentence; ``kind`` is the :class:`Counts` field it counts in."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\Z")
_BODY = re.compile(rb"[\x20-\x7e]*\Z")  # printable ASCII between $ and *


def checksum(body: bytes) -> int:
    """XOR of the bytes of ``body`` (the sentence between ``$`` and ``*``)."""
    return functools.reduce(operator.xor, body, 0)


def encode_number(value: float) -> str:
    """A float as the shortest decimal that reads back the same; NaN (missing) as empty."""
    value = float(value)
    return repr(value) if math.isfinite(value) else ""


def _number(text: str, name: str, optional: bool = False) -> float:
    """The number ``name`` of a field (NaN for an empty ``optional`` one), within :data:`RANGES`."""
    if text == "" and optional:
        return math.nan
    if not _NUMBER.match(text):
        raise ProtocolError("malformed", f"{name}: not a number: {text!r}")
    value, (low, high) = float(text), RANGES[name]
    if not low <= value <= high:  # also refuses inf, which a long exponent becomes
        raise ProtocolError("malformed", f"{name} {text!r} outside [{low:g}, {high:g}]")
    return value


def _unsigned(text: str, name: str) -> int:
    if not text.isdigit() or not text.isascii():
        raise ProtocolError("malformed", f"{name}: not an unsigned integer: {text!r}")
    value = int(text)
    if value > MAX_UNSIGNED:
        raise ProtocolError("malformed", f"{name} {text} beyond {MAX_UNSIGNED} (32 bits)")
    return value


def _hex(text: str) -> int:
    if len(text) != 2 or any(c not in "0123456789abcdefABCDEF" for c in text):
        raise ProtocolError("malformed", f"not two hex digits: {text!r}")
    return int(text, 16)


@dataclass(frozen=True)
class Hello:
    """``$DRHLO,version,dt,max_depth,ident*HH``: the drifter introduces itself.

    ``dt`` [s] its sample time, ``max_depth`` [m] its rated depth, ``ident`` a name
    (printable ASCII without ``,`` ``*`` ``$``).
    """

    address: ClassVar[str] = "DRHLO"
    version: int
    dt: float
    max_depth: float
    ident: str = "drifter"

    def fields(self) -> list[str]:
        return [str(self.version), encode_number(self.dt), encode_number(self.max_depth), self.ident]

    @classmethod
    def parse(cls, fields: list[str]) -> Hello:
        version, dt, max_depth, ident = _arity(cls, fields, 4)
        return cls(_unsigned(version, "version"), _number(dt, "dt"), _number(max_depth, "max_depth"), ident)


@dataclass(frozen=True)
class Sample:
    """``$DRFTR,seq,t,depth,actuator,status*HH``: one sample of the drifter.

    ``seq`` counts samples from 0, ``t`` [s] is the drifter's clock, ``depth`` [m,
    positive down] and ``actuator`` [unit] the readings (NaN: missing, sent empty),
    ``status`` the :class:`Status` bits.
    """

    address: ClassVar[str] = "DRFTR"
    seq: int
    t: float
    depth: float
    actuator: float
    status: int = 0

    def fields(self) -> list[str]:
        return [str(self.seq), encode_number(self.t), encode_number(self.depth),
                encode_number(self.actuator), f"{self.status:02X}"]

    @classmethod
    def parse(cls, fields: list[str]) -> Sample:
        seq, t, depth, actuator, status = _arity(cls, fields, 5)
        return cls(_unsigned(seq, "seq"), _number(t, "t"), _number(depth, "depth", True),
                   _number(actuator, "actuator", True), _hex(status))


@dataclass(frozen=True)
class Command:
    """``$DRCMD,seq,target,flags*HH``: the runtime's answer to sample ``seq``.

    ``target`` [unit] is the absolute actuator target to hold until the next command;
    ``flags`` bit 0x01 drops the weight.
    """

    address: ClassVar[str] = "DRCMD"
    seq: int
    target: float
    flags: int = 0

    def fields(self) -> list[str]:
        return [str(self.seq), encode_number(self.target), f"{self.flags:02X}"]

    @classmethod
    def parse(cls, fields: list[str]) -> Command:
        seq, target, flags = _arity(cls, fields, 3)
        return cls(_unsigned(seq, "seq"), _number(target, "target"), _hex(flags))


@dataclass(frozen=True)
class Query:
    """``$DRQRY*HH``: the runtime asks the drifter for its hello."""

    address: ClassVar[str] = "DRQRY"

    def fields(self) -> list[str]:
        return []

    @classmethod
    def parse(cls, fields: list[str]) -> Query:
        _arity(cls, fields, 0)
        return cls()


Message = Hello | Sample | Command | Query
_KINDS: dict[str, type] = {k.address: k for k in (Hello, Sample, Command, Query)}


def _arity(kind: type, fields: list[str], n: int) -> list[str]:
    if len(fields) != n:
        raise ProtocolError("malformed", f"{kind.address} has {n} fields, got {len(fields)}")
    return fields


def encode(message: Message) -> bytes:
    """The sentence of ``message``, with its checksum and CR LF."""
    body = ",".join([message.address, *message.fields()]).encode("ascii")
    return b"$" + body + f"*{checksum(body):02X}\r\n".encode("ascii")


def decode(line: bytes) -> Message:
    """The message of one line (without its line end); :class:`ProtocolError` if it is none."""
    start = line.rfind(b"$")
    if start < 0:
        raise ProtocolError("garbage", f"no sentence in {line[:40]!r}")
    star = line.find(b"*", start)
    if star < 0 or len(line) < star + 3:
        raise ProtocolError("truncated", f"no checksum in {line[:40]!r}")
    body, given = line[start + 1:star], line[star + 1:].strip()
    if not _BODY.match(body) or len(given) != 2:
        raise ProtocolError("garbage", f"not a sentence: {line[:40]!r}")
    try:
        expected = int(given, 16)
    except ValueError:
        raise ProtocolError("garbage", f"checksum not hex: {given!r}") from None
    if checksum(body) != expected:
        raise ProtocolError("checksum", f"checksum {given!r} != {checksum(body):02X}")
    address, *fields = body.decode("ascii").split(",")
    kind = _KINDS.get(address)
    if kind is None:
        raise ProtocolError("unknown", f"unknown sentence {address!r}")
    return kind.parse(fields)


@dataclass
class Counts:
    """What one side received and ignored, by kind, and its link events.

    ``stale``: a sentence out of order (a command for another sample, a sample already
    answered); ``implausible``: a valid sentence that contradicts the link (a hello unlike
    the run's, a sample whose clock disagrees with its ``seq``).
    """

    sentences: int = 0
    garbage: int = 0
    truncated: int = 0
    checksum: int = 0
    malformed: int = 0
    unknown: int = 0
    overlong: int = 0
    stale: int = 0
    implausible: int = 0
    connects: int = 0
    disconnects: int = 0

    def ignored(self) -> int:
        """Lines and sentences ignored, of every kind."""
        return sum(v for k, v in dataclasses.asdict(self).items()
                   if k not in ("sentences", "connects", "disconnects"))

    def to_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


class LineFramer:
    """Cuts a byte stream into lines, counting overlong ones and what a disconnect cuts off.

    Parameters
    ----------
    counts : Counts
        Where the dropped bytes are counted.
    """

    def __init__(self, counts: Counts) -> None:
        self.counts = counts
        self._buffer = bytearray()
        self._overlong = False  # inside a line already counted overlong

    def feed(self, data: bytes) -> list[bytes]:
        """The complete lines in ``data`` and what came before (line ends and blank lines dropped)."""
        self._buffer += data
        lines = []
        while (end := self._buffer.find(b"\n")) >= 0:
            line = bytes(self._buffer[:end]).rstrip(b"\r")
            del self._buffer[:end + 1]
            if self._overlong:
                self._overlong = False
            elif len(line) + 2 > MAX_LINE:
                self.counts.overlong += 1
            elif line.strip():
                lines.append(line)
        if len(self._buffer) + 2 > MAX_LINE and not self._overlong:
            self.counts.overlong += 1
            self._overlong = True
        if self._overlong:
            self._buffer.clear()
        return lines

    def flush(self) -> None:
        """The link is gone: a partial line is dropped (counted truncated)."""
        if self._buffer.strip() and not self._overlong:
            self.counts.truncated += 1
        self._buffer.clear()
        self._overlong = False


def read_messages(framer: LineFramer, data: bytes) -> list[Message]:
    """The valid messages in ``data``; every other line counted in ``framer.counts``."""
    messages = []
    counts = framer.counts
    for line in framer.feed(data):
        try:
            messages.append(decode(line))
        except ProtocolError as exc:
            setattr(counts, exc.kind, getattr(counts, exc.kind) + 1)
            continue
        counts.sentences += 1
        if not line.startswith(b"$"):
            counts.garbage += 1  # bytes in front of the sentence
    return messages
