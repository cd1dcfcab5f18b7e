"""The real-time runtime: the supervised pilot driving a drifter over a link.

:class:`Runtime` connects to the drifter (``tcp://`` or ``serial://``, :mod:`.link`),
asks for its hello (``DRQRY``), builds the agent at the drifter's sample time, and
answers every sample (``DRFTR``) with a command (``DRCMD``): the agent's target for
the readings and the setpoint at the mission's time (the drifter's clock since its
first sample). It keeps running through what a link does, and never ends because of
what the drifter sends:

- **garbage** of any kind is counted and ignored (:class:`~.protocol.Counts`);
- **implausible** sentences are counted and ignored too: a hello unlike the run's (another
  version, sample time, rating or name), a sample whose clock disagrees with its ``seq``
  (``t`` must advance ``n dt`` for a ``seq`` ``n`` ahead, within half a sample plus
  :data:`CLOCK_TOLERANCE` of it) or that skips more samples than the wall clock since the
  last one allows (plus the link timeout): one corrupt sample can neither end the mission
  nor make every later sample stale;
- **watchdog**: no valid sample (stale and implausible ones do not count) for
  ``link_timeout`` s (wall clock) and the link is
  taken as lost: it is closed and opened again every ``reconnect_delay`` s; the agent
  keeps its state (the drifter went on);
- **data loss**: while no sample comes, the supervisor's time rules are checked every
  ``tick`` s at the drifter's estimated clock (:meth:`~drifter.safety.supervisor.Supervisor.watch`),
  so it acts within a tick of its data-loss timeout; its decision is what the next
  command carries;
- a repeated sample (the drifter sent it again after a reconnect) is answered with the
  same command; an older one is stale (counted, ignored);
- an agent whose step raises, or returns no finite target, leaves its sample unanswered
  (a link event; the drifter holds its target, then ascends on its own watchdog).

It refuses (an exception, recorded in the log's record under ``error``) what no run can
come of: no drifter within ``first_contact`` s of the start (the link does not open, or
no valid hello comes: :class:`NoDrifter`), and a drifter whose hello, said twice (it is
asked again, as one corrupt line may pass its checksum), is of another protocol version,
rated shallower than the run goes, or at a sample time the agent cannot be built for
(``ValueError``).

The run ends at the first sample with the mission's time at ``duration`` (logged, not
answered), or ``duration + grace`` s of wall time after the start, whichever comes
first. Every sample is logged (:class:`~.runlog.RunLog`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from drifter._version import __version__
from drifter.options import OptionSet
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

__all__ = ["CLOCK_TOLERANCE", "NoDrifter", "RunSummary", "Runtime", "RuntimeOptions"]

# How far [fraction of the advance] a drifter's clock may run from its sample count: t
# advances n dt for n samples, within half a sample plus this fraction (clock drift).
CLOCK_TOLERANCE = 0.01
# Link events of one kind noted per run (later ones are counted only): a drifter that
# sends nonsense for a day must not grow the record without bound.
MAX_NOTES = 20


class NoDrifter(ConnectionError):
    """No drifter within the first contact: the link did not open, or no valid hello came."""


@dataclass(frozen=True)
class RuntimeOptions(OptionSet):
    """How the runtime treats its link (times in s of wall clock); an unknown option is refused by name.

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
    first_contact : float
        Longest wait from the start for the link to open and the drifter's hello to come;
        past it the run fails (:class:`NoDrifter`).
    """

    kind: ClassVar[str] = "runtime"
    connect_timeout: float = 2.0
    reconnect_delay: float = 0.5
    link_timeout: float | None = None
    hello_timeout: float = 1.0
    tick: float | None = None
    grace: float = 60.0
    flush_every: float = 10.0
    first_contact: float = 5.0

    def validate(self) -> None:
        for name, value in asdict(self).items():
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"runtime option {name!r} must be finite and > 0, got {value!r}")


@dataclass
class RunSummary:
    """What a run did: samples logged and answered, the counts, the supervisor's events, how it ended."""

    samples: int = 0
    answered: int = 0
    counts: Counts = field(default_factory=Counts)
    events: list[dict[str, Any]] = field(default_factory=list)
    link_events: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    ended: str = ""  # at the mission's end, or at the wall-clock limit before it


class Runtime:
    """The supervised pilot on a link (see the module docstring).

    Parameters
    ----------
    target : Target
        Where the drifter is (:func:`~.link.parse_url`).
    make_agent : callable
        ``make_agent(dt) -> pilot`` for the drifter's sample time ``dt`` [s] (a
        supervisor from :func:`drifter.safety.supervisor.make_supervisor`).
    setpoint : callable
        Depth setpoint [m] at the mission's time [s].
    duration : float
        Mission time [s] the run lasts.
    log : Path, optional
        The CSV log (its record beside it as ``.toml``).
    max_depth : float
        The deepest setpoint; a drifter whose hello rates it shallower is refused.
    options : RuntimeOptions or mapping, optional
        How the link is treated (a mapping: of :class:`RuntimeOptions`'s; default its defaults).
    settings : dict, optional
        Recorded in the log's record (what was run).
    """

    def __init__(self, target: Target, make_agent: Callable[[float], Any], setpoint: Callable[[float], float],
                 duration: float, log: Path | None = None, max_depth: float = 0.0,
                 options: RuntimeOptions | Mapping[str, Any] | None = None,
                 settings: dict[str, Any] | None = None) -> None:
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        self.target, self.make_agent, self.setpoint = target, make_agent, setpoint
        self.duration, self.max_depth = float(duration), max_depth
        self.options = RuntimeOptions.of(options)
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
        self._error: str | None = None  # why the run was refused
        self._doubted: tuple[Hello, ValueError] | None = None  # a first hello refused once, and why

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
                if self.hello is None and time.monotonic() - self._start >= self.options.first_contact:
                    raise self._refuse(NoDrifter(self._no_drifter()))
                if time.monotonic() - flushed >= self.options.flush_every:
                    self._write()
                    flushed = time.monotonic()
            self.summary.ended = self._ending()
        finally:
            self._drop("run ended")
            self.summary.files = self._write()
        return self.summary

    def _ending(self) -> str:
        """How the run ended: at the mission's end, or at the wall-clock limit (and the last sample)."""
        if self._done:
            return f"at the mission's end (t = {self.duration:g} s of the drifter's clock)"
        last = "no sample"
        if self._last is not None:
            last = f"the last sample at mission time {self._last[1] - self._t0:g} s"
        return (f"at the wall-clock limit ({self.duration + self.options.grace:g} s: duration and grace) "
                f"before the mission's end; {last}")

    def _refuse(self, error: Exception) -> Exception:
        """``error``, recorded (a link event, the record's ``error``) before it ends the run."""
        self._error = str(error)
        self._event("refused", self._error)
        return error

    def _no_drifter(self) -> str:
        where = f"no drifter at {self.target.url} within {self.options.first_contact:g} s"
        if not self.summary.counts.connects:
            failures = [e["reason"] for e in self.summary.link_events if e["event"] == "connect failed"]
            return f"{where}: cannot connect ({failures[-1] if failures else 'no attempt finished'})"
        if self._doubted is not None:
            return f"{where}: its hello was refused ({self._doubted[1]}) and not said again when asked"
        ignored = {k: v for k, v in self.summary.counts.to_dict().items() if v and k not in
                   ("sentences", "connects", "disconnects")}
        return (f"{where}: connected, but no valid hello (DRHLO) came (answering DRQRY); "
                f"{self.summary.samples} samples, ignored: {ignored or 'nothing'}")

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
        """The first hello sets up the run (or refuses it); a later one must be the same."""
        if self.hello is not None:
            if hello != self.hello:  # mid-run: a corrupt hello, or another drifter
                self.summary.counts.implausible += 1
                self._note("hello ignored", f"the drifter's hello changed mid-run to {_described(hello)}; "
                           f"the run keeps {_described(self.hello)}")
            return
        if self._doubted is not None and hello == self._doubted[0]:
            raise self._refuse(self._doubted[1])  # said twice: it is what the drifter is
        problem = self._unfit(hello)
        if problem is None:
            try:
                agent = self.make_agent(hello.dt)
                agent.reset()
            except (ValueError, ArithmeticError, MemoryError) as exc:
                problem = ValueError(f"cannot build the pilot for the drifter {hello.ident!r} at its sample "
                                     f"time {hello.dt:g} s: {exc}")
            else:
                self.hello, self.agent = hello, agent
                return
        # One line may be corrupt and pass its checksum: the run is refused on a hello said twice.
        self._doubted = (hello, problem)
        self._note("hello doubted", f"{problem}; asking again")
        self._query()

    def _unfit(self, hello: Hello) -> ValueError | None:
        """Why no run can be made with the drifter of ``hello`` (its version, its rating), or None."""
        if hello.version != PROTOCOL_VERSION:
            return ValueError(f"the drifter speaks protocol version {hello.version}, this runtime "
                              f"{PROTOCOL_VERSION}")
        if hello.max_depth < self.max_depth:
            return ValueError(f"the drifter {hello.ident!r} is rated to {hello.max_depth:g} m, shallower "
                              f"than this run goes ({self.max_depth:g} m)")
        return None

    def _sample(self, sample: Sample) -> None:
        now = time.monotonic()
        if self._last is not None:
            seq, t, _ = self._last
            if sample.seq == seq and sample.t == t:
                self._alive = now
                if self._reply is not None:
                    self._send(self._reply)  # the drifter asks again: the same answer
                return
            if sample.seq <= seq or not sample.t > t:
                self.summary.counts.stale += 1
                return
            doubt = self._implausible(sample, now)
            if doubt:
                self.summary.counts.implausible += 1
                self._note("sample ignored", doubt)
                return
        self._alive = now
        self._t0 = sample.t if self._t0 is None else self._t0
        self._last = (sample.seq, sample.t, now)
        self.summary.samples += 1
        mission_t = sample.t - self._t0
        r = self.setpoint(min(mission_t, self.duration))
        if self.agent is None or mission_t >= self.duration:
            self._done = mission_t >= self.duration
            self._reply = None
            self.log.add(sample, r, math.nan, self.agent)
            return
        u_c = self._step(sample, r)
        if not math.isfinite(u_c):
            self._reply = None
            self.log.add(sample, r, math.nan, self.agent)
            return
        flags = RELEASE if getattr(self.agent, "release", False) else 0
        self._reply = encode(Command(sample.seq, u_c, flags))
        self._send(self._reply)
        self.summary.answered += 1
        self.log.add(sample, r, u_c, self.agent)

    def _step(self, sample: Sample, r: float) -> float:
        """The agent's target for ``sample``; NaN (noted) if it raises or gives none."""
        try:
            u_c = float(self.agent.step(sample.t, sample.depth, sample.actuator, r))
        except Exception as exc:  # whatever the readings did to the agent, the run goes on
            self._note("agent failed", f"sample {sample.seq}: {type(exc).__name__}: {exc}")
            return math.nan
        if not math.isfinite(u_c):
            self._note("agent failed", f"sample {sample.seq}: target {u_c!r}")
        return u_c

    def _implausible(self, sample: Sample, now: float) -> str:
        """Why ``sample`` cannot follow the last one (its clock against its seq), or ``""``."""
        if self.hello is None:
            return ""  # no sample time yet: order is all there is to check
        seq, t, wall = self._last
        n, dt, advance = sample.seq - seq, self.hello.dt, sample.t - t
        if abs(advance - n * dt) > 0.5 * dt + CLOCK_TOLERANCE * n * dt:
            return (f"sample {sample.seq} at t = {sample.t:.9g} s: {advance:.6g} s after sample {seq}, "
                    f"{n} samples of {dt:g} s")
        skipped, waited = (n - 1) * dt, now - wall
        if skipped > waited * (1.0 + CLOCK_TOLERANCE) + self._link_timeout():
            return (f"sample {sample.seq}: {n - 1} samples skipped ({skipped:.6g} s of the drifter's "
                    f"clock) in {waited:.3g} s of wall clock")
        return ""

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

    def _note(self, what: str, reason: str) -> None:
        """A link event of a kind noted at most :data:`MAX_NOTES` times (its count tells the rest)."""
        if sum(e["event"] == what for e in self.summary.link_events) < MAX_NOTES:
            self._event(what, reason)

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
                  "link_events": self.summary.link_events, "events": events, "error": self._error,
                  "ended": self.summary.ended or None}
        if self.agent is not None and callable(getattr(self.agent, "settings", None)):
            record["agent"] = {k: v for k, v in self.agent.settings().items() if k != "events"}
        return self.log.write(record)


def _described(hello: Hello) -> str:
    return (f"version {hello.version}, dt {hello.dt:g} s, rated {hello.max_depth:g} m "
            f"({hello.ident!r})")
