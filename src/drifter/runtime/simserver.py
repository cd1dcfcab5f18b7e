"""The simulated drifter: the exact plant and the sensor models served over the line protocol.

:class:`SimServer` runs :func:`drifter.simulate` itself, with the drifter's on-board
firmware (:class:`Firmware`) as the loop's pilot: at each sample the firmware sends the
sensors' readings (``DRFTR``) to the connected runtime and holds the target of its
answer (``DRCMD``). So a runtime on the other end of the link closes the very loop
:func:`drifter.simulate` closes with a pilot in the same process: same plant, same
sensors, same faults, same seed, the same trajectory.

One client at a time (TCP, bound to ``host:port``); the next is accepted after a
disconnect, the drifter keeping its state. On connecting, a client receives the
drifter's hello (``DRHLO``), and again whenever it asks (``DRQRY``).

Clock: with ``fast``, a sample is sent as soon as the previous one is answered (or its
reply timed out), and while no client is connected the drifter waits (its clock stands
still; a sample cut off by a disconnect is sent again to the next client). Without it,
the samples go out in real time (one every ``dt`` s of wall clock), client or none.

Watchdog: a sample unanswered within ``reply_timeout`` leaves the last target in
place; with no valid command for ``link_timeout`` s of the drifter's clock, the drifter
ascends on its own (target ``u_min``: the pump at full rate; status ``AUTONOMOUS``)
until a valid command comes again. A drifter must not depend on its link.
"""

from __future__ import annotations

import math
import select
import socket
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from drifter.options import OptionSet
from drifter.params import DrifterParams
from drifter.pilot import StopRun
from drifter.plant import Plant
from drifter.result import Result
from drifter.runs import RunSpec, execute
from drifter.runtime.link import LinkClosed, SocketLink
from drifter.runtime.protocol import (
    PROTOCOL_VERSION,
    RELEASE,
    Command,
    Counts,
    Hello,
    LineFramer,
    Query,
    Sample,
    Status,
    encode,
    read_messages,
)
from drifter.safety.faults import Fault, Hardware, PlantFault, attach
from drifter.sensors import Sensors

__all__ = ["Firmware", "ServerOptions", "ServerStopped", "SimServer"]


class ServerStopped(StopRun):
    """The server was stopped (or idle too long) before its run's end.

    ``result`` is the run until then (:class:`~drifter.pilot.StopRun`), ``meta["stopped"]``
    saying why.
    """


@dataclass(frozen=True)
class ServerOptions(OptionSet):
    """How the simulated drifter serves; an unknown option is refused by name.

    Attributes
    ----------
    host : str
        Address to bind (127.0.0.1: this machine only).
    port : int
        TCP port; 0 picks a free one (:attr:`SimServer.port` tells which).
    fast : bool
        As fast as the runtime answers, else in real time.
    reply_timeout : float or None
        Longest wait [s, wall] for a command (None: 10 s when fast, half a sample time
        in real time).
    link_timeout : float
        Drifter time [s] without a valid command before it ascends on its own.
    idle_exit : float or None
        Stop after this long [s, wall] without a client (None: never).
    ident : str
        The drifter's name in its hello.
    """

    kind: ClassVar[str] = "sim-server"
    host: str = "127.0.0.1"
    port: int = 0
    fast: bool = False
    reply_timeout: float | None = None
    link_timeout: float = 10.0
    idle_exit: float | None = None
    ident: str = "sim-drifter"

    def validate(self) -> None:
        for name in ("reply_timeout", "link_timeout", "idle_exit"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"server option {name!r} must be finite and > 0, got {value!r}")
        if not 0 <= self.port <= 65535:
            raise ValueError(f"port must be within [0, 65535], got {self.port!r}")


class _Port:
    """The listening socket and the one client, with what came in counted."""

    def __init__(self, options: ServerOptions, hello: Hello, stop: threading.Event) -> None:
        self.listener = socket.create_server((options.host, options.port))
        self.options, self.hello, self.stop = options, hello, stop
        self.counts = Counts()
        self.framer = LineFramer(self.counts)
        self.client: SocketLink | None = None
        self._idle_since = time.monotonic()

    def close(self) -> None:
        self.drop()
        self.listener.close()

    def drop(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
            self.framer.flush()
            self.counts.disconnects += 1
            self._idle_since = time.monotonic()

    def send(self, data: bytes) -> bool:
        """Send to the client, if any; False if there was none or it is gone."""
        if self.client is None:
            return False
        try:
            self.client.write(data)
        except LinkClosed:
            self.drop()
            return False
        return True

    def wait(self, until: float | None, seq: int | None) -> Command | None:
        """Serve the link until wall time ``until`` (None: until a client is connected) or the
        command answering ``seq`` comes; that command, else None."""
        while True:
            if self.stop.is_set():
                raise ServerStopped("stopped")
            idle = self.options.idle_exit
            if self.client is None and idle is not None and time.monotonic() - self._idle_since > idle:
                raise ServerStopped(f"no client for {idle:g} s")
            now = time.monotonic()
            if until is None and self.client is not None:
                return None
            left = 0.1 if until is None else until - now
            if left <= 0.0:
                return None
            watched = [self.client.sock] if self.client is not None else [self.listener]
            ready, _, _ = select.select(watched, [], [], min(left, 0.1))
            if not ready:
                continue
            if self.client is None:
                self._accept()
                continue
            command = self._receive(seq)
            if command is not None or (seq is not None and self.client is None):
                return command  # the answer, or the client that was to answer is gone

    def _accept(self) -> None:
        sock, _ = self.listener.accept()
        self.client = SocketLink(sock)
        self.counts.connects += 1
        self.send(encode(self.hello))

    def _receive(self, seq: int | None) -> Command | None:
        try:
            data = self.client.read(0.0)
        except LinkClosed:
            self.drop()
            return None
        found = None
        for message in read_messages(self.framer, data):
            if isinstance(message, Query):
                self.send(encode(self.hello))
            elif isinstance(message, Command) and message.seq == seq and found is None:
                found = message
            elif isinstance(message, Command):
                self.counts.stale += 1
            else:
                self.counts.unknown += 1  # a drifter's sentence sent to the drifter
        return found


class Firmware:
    """The drifter's on-board loop as a pilot of :func:`drifter.simulate`: it asks the runtime.

    Parameters
    ----------
    port : _Port
        The link.
    params : DrifterParams
        The drifter (its end stops: the autonomous ascent's target).
    dt : float
        Sample time [s].
    options : ServerOptions or mapping, optional
        How it serves (a mapping: of :class:`ServerOptions`'s; default its defaults).
    """

    name = "firmware"

    def __init__(self, port: _Port, params: DrifterParams, dt: float, options: ServerOptions) -> None:
        self.port, self.params, self.dt, self.options = port, params, dt, options
        self.reply_timeout = options.reply_timeout or (10.0 if options.fast else 0.5 * dt)
        self.estimator = _NoEstimate()
        self.hardware: Hardware | None = None
        self.reset()

    def reset(self) -> None:
        self.release = False
        self.autonomous = False
        self.missed = False
        self.seq = 0
        self.target = math.nan
        self.log: list[dict[str, Any]] = []  # the firmware's own decisions
        self._t0: float | None = None
        self._wall0 = 0.0
        self._commanded = 0.0  # drifter time of the last valid command

    def settings(self) -> dict[str, Any]:
        return {"dt": self.dt, "reply_timeout": self.reply_timeout, "link_timeout": self.options.link_timeout,
                "fast": self.options.fast, "counts": self.port.counts.to_dict(), "log": self.log}

    def step(self, t: float, depth: float, actuator: float, r: float) -> float:
        """Send the readings at ``t`` [s]; the target [unit] to hold until the next sample."""
        if self._t0 is None:
            self._t0, self._wall0, self._commanded = t, time.monotonic(), t
            self.target = actuator if math.isfinite(actuator) else 0.0  # hold the bladder as it is
        command = self._exchange(Sample(self.seq, t, depth, actuator, self._status()))
        self.seq += 1
        self.missed = command is None
        if command is not None:
            self.target, self._commanded = command.target, t
            self.release = self.release or bool(command.flags & RELEASE)
            if self.autonomous:
                self._note(t, "command again: the runtime has control")
            self.autonomous = False
        elif not self.autonomous and t - self._commanded >= self.options.link_timeout:
            self.autonomous = True
            self._note(t, f"no valid command for {t - self._commanded:g} s: ascending on its own")
        return self.params.u_min if self.autonomous else self.target

    def final(self, t: float, depth: float, actuator: float) -> None:
        """Send the last sample (the end of the run), not waiting for an answer."""
        self.port.send(encode(Sample(self.seq, t, depth, actuator, self._status())))

    def _exchange(self, sample: Sample) -> Command | None:
        port, line = self.port, encode(sample)
        if self.options.fast:
            while True:
                port.wait(None, None)  # a client, however long it takes
                if port.send(line):
                    command = port.wait(time.monotonic() + self.reply_timeout, sample.seq)
                    if command is not None or port.client is not None:
                        return command
        due = self._wall0 + (sample.t - self._t0)
        port.wait(due, None)
        port.send(line)
        return port.wait(due + self.reply_timeout, sample.seq)

    def _status(self) -> int:
        last = self.hardware.last if self.hardware is not None else None
        status = 0
        if last is not None and last.pump_time > 0.0:
            status |= Status.PUMP
        if last is not None and last.valve_time > 0.0:
            status |= Status.VALVE
        if self.hardware is not None and self.hardware.released_at is not None:
            status |= Status.RELEASED
        if self.autonomous:
            status |= Status.AUTONOMOUS
        if self.missed:
            status |= Status.MISSED
        return status

    def _note(self, t: float, what: str) -> None:
        self.log.append({"t": t, "event": what})


class _NoEstimate:
    """The drifter does not estimate (its runtime does): the loop records NaN."""

    def estimate(self) -> tuple[float, float, float, float]:
        return (math.nan,) * 4


class SimServer:
    """The simulated drifter on a TCP port (see the module docstring).

    Parameters
    ----------
    params : DrifterParams
        The drifter's truth.
    duration : float
        The drifter's run [s of its clock].
    sensors : Sensors, optional
        Its sensors (default: :meth:`Sensors.default`, seed 0).
    faults : sequence of Fault, optional
    dt : float
        Sample time [s].
    x0 : sequence of 3 floats, optional
        Start state (default at rest at the surface, actuator 0).
    options : ServerOptions or mapping, optional
        How it serves (a mapping: of :class:`ServerOptions`'s; default its defaults).
    """

    def __init__(self, params: DrifterParams | None = None, duration: float = 86400.0,
                 sensors: Sensors | None = None, faults: Sequence[Fault] | None = None, dt: float = 1.0,
                 x0: Sequence[float] | None = None,
                 options: ServerOptions | Mapping[str, Any] | None = None) -> None:
        self.params = params if params is not None else DrifterParams()
        self.duration, self.dt, self.x0 = duration, dt, x0
        self.sensors = sensors if sensors is not None else Sensors.default()
        self.faults = list(faults or ())
        self.options = ServerOptions.of(options)
        self._stop = threading.Event()
        hello = Hello(PROTOCOL_VERSION, dt, self.params.max_depth, self.options.ident)
        self.port_link = _Port(self.options, hello, self._stop)
        self.port = self.port_link.listener.getsockname()[1]
        self.firmware = Firmware(self.port_link, self.params, dt, self.options)

    @property
    def counts(self) -> Counts:
        """What the drifter received and ignored."""
        return self.port_link.counts

    def run(self) -> Result:
        """Serve until the run's end (then send its last sample); the truth, readings and commands.

        Raises :class:`ServerStopped` if stopped or idle first, with the run until then.
        """
        plant_faults = [f for f in self.faults if isinstance(f, PlantFault)]
        self.firmware.hardware = Hardware(Plant(self.params), plant_faults, self.firmware)
        plant, sensors = attach(self.firmware.hardware, self.sensors, self.faults, self.firmware)
        try:
            start = (0.0, 0.0, 0.0) if self.x0 is None else tuple(self.x0)
            # The faults are attached above: the firmware's hardware is the plant they act through.
            spec = RunSpec(self.firmware, 0.0, self.duration, self.params, sensors=sensors, x0=start,
                           dt=self.dt, plant=plant)
            result = execute(spec)
            last = sensors.read(result.t[-1], result.x[-1])
            self.firmware.final(result.t[-1], last.depth, last.actuator)
        except ServerStopped as stop:
            stop.result.meta.update(faults=[f.settings() for f in self.faults], stopped=str(stop))
            raise
        finally:
            self.port_link.close()
        result.meta["faults"] = [f.settings() for f in self.faults]
        return result

    def stop(self) -> None:
        """End :meth:`run` from another thread (it raises :class:`ServerStopped`)."""
        self._stop.set()
