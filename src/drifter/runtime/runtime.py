"""The real-time runtime: the supervised pilot driving a drifter over a link.

:class:`Runtime` connects to the drifter (``tcp://`` or ``serial://``, :mod:`.link`),
asks for its hello (``DRQRY``), builds the agent at the drifter's sample time, and
answers every sample (``DRFTR``) with a command (``DRCMD``): the agent's target for
the readings and the setpoint at the mission's time (the drifter's clock since its
first sample). It keeps running through what a link does:

- **garbage** of any kind is counted and ignored (:class:`~.protocol.Counts`);
- **watchdog**: no valid sample for ``link_timeout`` s (wall clock) and the link is
  taken as lost: it is closed and opened again every ``reconnect_delay`` s; the agent
  keeps its state (the drifter went on);
- **data loss**: while no sample comes, the supervisor's time rules are checked every
  ``tick`` s at the drifter's estimated clock (:meth:`~drifter.supervisor.Supervisor.watch`),
  so it acts within a tick of its data-loss timeout; its decision is what the next
  command carries;
- a repeated sample (the drifter sent it again after a reconnect) is answered with the
  same command; an older one is stale (counted, ignored).

The run ends at the first sample with the mission's time at ``duration`` (logged, not
answered), or ``duration + grace`` s of wall time after the start, whichever comes
first. Every sample is logged (:class:`~.runlog.RunLog`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from drifter._version import __version__
from drifter.runtime.link import Link, LinkClosed, Target, open_link
from drifter.runtime.protocol import (
    PROTOCOL_VERSION,
    RELEASE,
    Command,
    Counts,
    Hello,
    LineFramer,
    Query,
    Sample,
    encode,
    read_messages,
)
from drifter.runtime.runlog import RunLog

__all__ = ["RunSummary", "Runtime", "RuntimeOptions"]


@dataclass(frozen=True)
class RuntimeOptions:
    """How the runtime treats its link (times in s of wall clock).

    Attributes
    ----------
    connect_timeout : float
        Longest wait to open the link.
    reconnect_delay : float
        Wait between attempts to open it.
    link_timeout : float or None
        No valid sample for this long: the link is lost (None: 3 sample times).
    hello_timeout : float
        No hello this long after a query: query again.
    tick : float or None
        Period of the supervisor's time rules while no sample comes (None: a quarter
        of the sample time).
    grace : float
        Wall time past ``duration`` after which the run ends whatever the drifter sends.
    flush_every : float
        Period of the log's rewriting.
    """

    connect_timeout: float = 2.0
    reconnect_delay: float = 0.5
    link_timeout: float | None = None
    hello_timeout: float = 1.0
    tick: float | None = None
    grace: float = 60.0
    flush_every: float = 10.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"runtime option {name!r} must be finite and > 0, got {value!r}")


@dataclass
class RunSummary:
    """What a run did: samples logged and answered, the counts, the supervisor's events."""

    samples: int = 0
    answered: int = 0
    counts: Counts = field(default_factory=Counts)
    events: list[dict[str, Any]] = field(default_factory=list)
    link_events: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)


class Runtime:
    """The supervised pilot on a link (see the module docstring).

    Parameters
    ----------
    target : Target
        Where the drifter is (:func:`~.link.parse_url`).
    make_agent : callable
        ``make_agent(dt) -> pilot`` for the drifter's sample time ``dt`` [s] (a
        supervisor from :func:`drifter.supervisor.make_supervisor`).
    setpoint : callable
        Depth setpoint [m] at the mission's time [s].
    duration : float
        Mission time [s] the run lasts.
    log : Path, optional
        The CSV log (its record beside it as ``.toml``).
    max_depth : float
        The deepest setpoint; a drifter whose hello rates it shallower is refused.
    options : RuntimeOptions
    settings : dict, optional
        Recorded in the log's record (what was run).
    """

    def __init__(self, target: Target, make_agent: Callable[[float], Any], setpoint: Callable[[float], float],
                 duration: float, log: Path | None = None, max_depth: float = 0.0,
                 options: RuntimeOptions | None = None, settings: dict[str, Any] | None = None) -> None:
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        self.target, self.make_agent, self.setpoint = target, make_agent, setpoint
        self.duration, self.max_depth = float(duration), max_depth
        self.options = options or RuntimeOptions()
        self.settings = settings or {}
        self.log = RunLog(log)
        self.summary = RunSummary()
        self.agent: Any = None
        self.hello: Hello | None = None
        self._link: Link | None = None
        self._framer = LineFramer(self.summary.counts)
        self._start = 0.0
        self._t0: float | None = None  # the drifter's clock at its first sample
        self._last: tuple[int, float, float] | None = None  # (seq, t, wall time) of the last sample
        self._reply: bytes | None = None  # the command of the last sample
        self._queried = 0.0
        self._alive = 0.0  # wall time of the last valid sample (or of the connection)
        self._done = False

    # -- the loop ---------------------------------------------------------------------------

    def run(self) -> RunSummary:
        """Drive the drifter until the run ends; write the log; return the summary."""
        self._start = time.monotonic()
        flushed = self._start
        try:
            while not self._done and time.monotonic() < self._start + self.duration + self.options.grace:
                if self._link is None:
                    self._connect()
                else:
                    self._serve()
                self._watch()
                if time.monotonic() - flushed >= self.options.flush_every:
                    self._write()
                    flushed = time.monotonic()
        finally:
            self._drop("run ended")
            self.summary.files = self._write()
        return self.summary

    def _connect(self) -> None:
        try:
            self._link = open_link(self.target, self.options.connect_timeout)
        except OSError as exc:
            events = self.summary.link_events
            if not events or events[-1]["event"] != "connect failed":  # one event an outage
                self._event("connect failed", str(exc))
            time.sleep(self.options.reconnect_delay)
            return
        self.summary.counts.connects += 1
        self._event("connected", "")
        self._alive = time.monotonic()
        self._query()

    def _serve(self) -> None:
        """Read what came within a tick; answer samples; mind the watchdog."""
        try:
            data = self._link.read(self._tick())
            for message in read_messages(self._framer, data):
                self._handle(message)
                if self._done:
                    return
        except LinkClosed as exc:
            self._drop(f"link lost: {exc}")
            return
        now = time.monotonic()
        if now - self._alive >= self._link_timeout():
            self._drop(f"no valid sample for {now - self._alive:.3g} s")
        elif self.hello is None and now - self._queried >= self.options.hello_timeout:
            self._query()

    def _handle(self, message: Any) -> None:
        if isinstance(message, Hello):
            self._greet(message)
        elif isinstance(message, Sample):
            self._sample(message)
        else:
            self.summary.counts.unknown += 1  # a runtime's sentence sent to the runtime

    def _greet(self, hello: Hello) -> None:
        if hello.version != PROTOCOL_VERSION:
            raise ValueError(f"the drifter speaks protocol version {hello.version}, this runtime "
                             f"{PROTOCOL_VERSION}")
        if self.hello is not None:
            if hello.dt != self.hello.dt:
                raise ValueError(f"the drifter's sample time changed from {self.hello.dt:g} s to "
                                 f"{hello.dt:g} s")
            return
        if hello.max_depth < self.max_depth:
            raise ValueError(f"the drifter {hello.ident!r} is rated to {hello.max_depth:g} m, shallower "
                             f"than this run goes ({self.max_depth:g} m)")
        self.hello = hello
        self.agent = self.make_agent(hello.dt)
        self.agent.reset()

    def _sample(self, sample: Sample) -> None:
        self._alive = time.monotonic()
        if self._last is not None and sample.seq <= self._last[0]:
            if sample.seq == self._last[0] and self._reply is not None:
                self._send(self._reply)  # the drifter asks again: the same answer
            else:
                self.summary.counts.stale += 1
            return
        if self._last is not None and not sample.t > self._last[1]:
            self.summary.counts.stale += 1
            return
        self._t0 = sample.t if self._t0 is None else self._t0
        self._last = (sample.seq, sample.t, self._alive)
        self.summary.samples += 1
        mission_t = sample.t - self._t0
        r = self.setpoint(min(mission_t, self.duration))
        if self.agent is None or mission_t >= self.duration:
            self._done = mission_t >= self.duration
            self._reply = None
            self.log.add(sample, r, math.nan, self.agent)
            return
        u_c = float(self.agent.step(sample.t, sample.depth, sample.actuator, r))
        flags = RELEASE if getattr(self.agent, "release", False) else 0
        self._reply = encode(Command(sample.seq, u_c, flags))
        self._send(self._reply)
        self.summary.answered += 1
        self.log.add(sample, r, u_c, self.agent)

    # -- link and watch ---------------------------------------------------------------------

    def _send(self, data: bytes) -> None:
        if self._link is None:
            return  # lost while this batch of lines was read
        try:
            self._link.write(data)
        except LinkClosed as exc:
            self._drop(f"link lost while sending: {exc}")

    def _query(self) -> None:
        self._queried = time.monotonic()
        self._send(encode(Query()))

    def _drop(self, reason: str) -> None:
        if self._link is None:
            return
        self._link.close()
        self._link = None
        self._framer.flush()
        self.summary.counts.disconnects += 1
        self._event("disconnected", reason)

    def _watch(self) -> None:
        """The supervisor's time rules at the drifter's estimated clock, while no sample comes."""
        watch = getattr(self.agent, "watch", None)
        if self._last is None or not callable(watch):
            return
        seq, t, wall = self._last
        now = time.monotonic()
        if now - wall >= self._tick():
            watch(t + (now - wall))

    def _tick(self) -> float:
        if self.options.tick is not None:
            return self.options.tick
        return 0.25 * self.hello.dt if self.hello else 0.25

    def _link_timeout(self) -> float:
        if self.options.link_timeout is not None:
            return self.options.link_timeout
        return 3.0 * self.hello.dt if self.hello else 3.0

    def _event(self, what: str, reason: str) -> None:
        t = self._last[1] if self._last else math.nan
        self.summary.link_events.append({"wall": round(time.monotonic() - self._start, 6), "t": t,
                                         "event": what, "reason": reason})

    def _write(self) -> list[Path]:
        events = [asdict(e) for e in getattr(self.agent, "events", [])]
        self.summary.events = events
        record = {"drifter_version": __version__, "settings": self.settings,
                  "hello": asdict(self.hello) if self.hello else {}, "samples": self.summary.samples,
                  "answered": self.summary.answered, "counts": self.summary.counts.to_dict(),
                  "link_events": self.summary.link_events, "events": events}
        if self.agent is not None and callable(getattr(self.agent, "settings", None)):
            record["agent"] = {k: v for k, v in self.agent.settings().items() if k != "events"}
        return self.log.write(record)
