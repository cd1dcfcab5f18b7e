"""The runtime against the simulated drifter: loopback equivalence, reconnection, garbage, data loss,
the drifter's own watchdog, the log, the command line, a serial line.

Every server binds 127.0.0.1 on a free port and ends by itself (its run's end or its idle
timeout); every runtime has a wall-clock grace that ends it whatever happens.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import tty

import numpy as np
import pytest

from drifter import DrifterParams, controller_names, make_pilot, simulate
from drifter.cli import main
from drifter.io import read_toml
from drifter.logs import read_log
from drifter.result import Result
from drifter.runtime import Runtime, RuntimeOptions, ServerOptions, ServerStopped, SimServer, parse_url
from drifter.runtime.protocol import (
    Command,
    Counts,
    Hello,
    LineFramer,
    Sample,
    Status,
    checksum,
    encode,
    read_messages,
)
from drifter.safety.faults import make_fault
from drifter.safety.supervisor import make_supervisor
from drifter.sensors import Sensors

P = DrifterParams(drop_weight=5.0)
FAST = ServerOptions(fast=True, idle_exit=5.0)
RUNTIME = RuntimeOptions(grace=15.0)


@contextlib.contextmanager
def _in_thread(fn, key, caught, stop=None):
    """``fn()`` running in a thread; yields a dict that gets its return under ``key`` (or
    the exception of type ``caught`` under ``"stopped"``/``"error"``); ``stop`` ends it."""
    box: dict = {}
    name = "stopped" if caught is ServerStopped else "error"

    def run():
        try:
            box[key] = fn()
        except caught as exc:  # the test looks at it
            box[name] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield box
    finally:
        thread.join(20.0)
        if stop is not None:
            stop()
            thread.join(5.0)
        assert not thread.is_alive()


def served(server: SimServer):
    """``server`` running in a thread; yields a dict that gets its ``result`` (or ``stopped``)."""
    return _in_thread(server.run, "result", ServerStopped, server.stop)


def _runtime(port, controller="pid", duration=30.0, log=None, setpoint=5.0, limits=None, options=RUNTIME,
             url=None):
    def make_agent(dt):
        return make_supervisor(make_pilot(controller, P, dt=dt), P, **(limits or {}))

    return Runtime(parse_url(url or f"tcp://127.0.0.1:{port}"), make_agent, lambda t: setpoint, duration,
                   log, options=options)


def _reference(controller, duration, seed, faults=None, setpoint=5.0):
    sup = make_supervisor(make_pilot(controller, P), P)
    return simulate(sup, setpoint, duration, params=P, sensors=Sensors.default(seed), faults=faults)


def _assert_same_run(result, runtime, reference):
    """The server's truth is the reference's; the runtime logged the reference's readings and targets."""
    for column in ("depth", "velocity", "actuator"):
        assert np.max(np.abs(result.series[column] - reference.series[column])) <= 1e-9, column
    n = len(reference.t) - 1
    rows = runtime.log.rows
    assert len(rows) == n + 1 and [r["seq"] for r in rows] == list(range(n + 1))
    logged = {c: np.array([r[c] for r in rows[:n]]) for c in ("depth", "actuator", "u_c", "t")}
    np.testing.assert_array_equal(logged["t"], reference.t[:n])
    np.testing.assert_array_equal(logged["depth"], reference.depth_reading[:n])
    np.testing.assert_array_equal(logged["actuator"], reference.actuator_reading[:n])
    assert np.max(np.abs(logged["u_c"] - reference.u_c[:n])) <= 1e-9


@pytest.mark.parametrize("controller", controller_names())
def test_run_against_the_fast_server_is_simulate(controller):
    duration = 8.0 if controller == "rate-nlp" else 30.0
    server = SimServer(P, duration, Sensors.default(5), options=FAST)
    with served(server) as box:
        runtime = _runtime(server.port, controller, duration)
        summary = runtime.run()
    _assert_same_run(box["result"], runtime, _reference(controller, duration, 5))
    assert summary.counts.ignored() == 0 and server.counts.ignored() == 0
    assert summary.answered == len(box["result"].t) - 1


def test_a_fault_and_the_drop_weight_travel_over_the_link(tmp_path):
    faults = [make_fault("pump-dead", onset=10.0)]
    server = SimServer(P, 80.0, Sensors.default(6), faults, options=FAST)
    with served(server) as box:
        runtime = _runtime(server.port, "pid", 80.0, log=tmp_path / "run.csv", setpoint=3.0)
        summary = runtime.run()
    reference = _reference("pid", 80.0, 6, faults, setpoint=3.0)
    _assert_same_run(box["result"], runtime, reference)
    assert [e["action"] for e in summary.events] == ["release"]
    released = next(r for r in runtime.log.rows if r["release"] == 1.0)
    assert box["result"].meta["faults"][0]["name"] == "pump"
    later = [r for r in runtime.log.rows if r["t"] > released["t"]]
    assert later and all(r["status"] & Status.RELEASED for r in later)  # the drifter dropped it


class _Proxy:
    """Relays one runtime to the server; cuts the first connection after ``cut`` bytes from the server."""

    def __init__(self, server_port, cut):
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.server_port, self.cut = server_port, cut
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        self.listener.settimeout(10.0)
        for budget in (self.cut, math.inf):
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            upstream = socket.create_connection(("127.0.0.1", self.server_port))
            self._relay(client, upstream, budget)
            client.close()
            upstream.close()
        self.listener.close()

    @staticmethod
    def _relay(client, upstream, budget):
        sent = 0
        while True:
            ready, _, _ = select.select([client, upstream], [], [], 10.0)
            if not ready:
                return
            for sock in ready:
                data = sock.recv(4096)
                if not data:
                    return
                if sock is upstream:
                    if sent + len(data) > budget:
                        client.sendall(data[:budget - sent])  # cut mid-line
                        return
                    sent += len(data)
                (client if sock is upstream else upstream).sendall(data)


def test_a_runtime_reconnects_and_the_run_goes_on_as_if_nothing_happened():
    server = SimServer(P, 40.0, Sensors.default(8), options=FAST)
    with served(server) as box:
        proxy = _Proxy(server.port, cut=900)  # about 15 samples in, inside a sentence
        runtime = _runtime(None, "rate-mpc", 40.0, url=f"tcp://127.0.0.1:{proxy.port}",
                           options=RuntimeOptions(grace=15.0, reconnect_delay=0.05))
        summary = runtime.run()
    proxy.thread.join(5.0)
    _assert_same_run(box["result"], runtime, _reference("rate-mpc", 40.0, 8))
    assert summary.counts.connects == 2 and server.counts.connects == 2
    assert summary.counts.truncated == 1  # the sentence the cut went through
    assert summary.events == []  # far shorter than the data-loss timeout


class _FakeDrifter:
    """A scripted drifter on a socket: sends lines, reads the runtime's commands."""

    def __init__(self, dt=1.0):
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.settimeout(10.0)
        self.port = self.listener.getsockname()[1]
        self.dt = dt
        self.counts = Counts()
        self.sock = None

    def accept(self):
        self.sock, _ = self.listener.accept()
        self.framer = LineFramer(self.counts)
        self.sock.sendall(encode(Hello(1, self.dt, 100.0, "fake")))

    def sample(self, seq, t, depth=5.0, actuator=0.0, noise=b""):
        self.sock.sendall(noise + encode(Sample(seq, t, depth, actuator)))
        return self.command(seq)

    def command(self, seq, timeout=5.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.sock.settimeout(max(end - time.monotonic(), 0.01))
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                break
            for message in read_messages(self.framer, data):
                if isinstance(message, Command) and message.seq == seq:
                    return message
        return None

    def close(self):
        if self.sock:
            self.sock.close()
        self.listener.close()


def _junk(rng, n):
    for _ in range(n):
        raw = bytes(rng.integers(0, 256, rng.integers(1, 100)).astype(np.uint8))
        yield b"~" + raw.replace(b"\n", b"").replace(b"$", b"") + b"\n"


def test_garbage_of_every_kind_is_counted_and_nothing_is_lost_from_the_log(tmp_path):
    rng = np.random.default_rng(3)
    drifter = _FakeDrifter()
    junk = list(_junk(rng, 1000))
    bad = [b"$DRFTR,99,1.0,2.0,3.0,00*00\r\n",  # wrong checksum
           b"$DRFTR,99,1.0,2.0\r\n",  # truncated
           b"x" * 300 + b"\r\n"]  # overlong
    box = {}
    thread = threading.Thread(target=lambda: box.setdefault(
        "summary", _runtime(drifter.port, "pid", 60.0, log=tmp_path / "fuzz.csv").run()), daemon=True)
    thread.start()
    try:
        drifter.accept()
        replies = []
        for k in range(60):
            noise = b"".join(junk[k * 16:(k + 1) * 16]) + bad[k % 3]
            replies.append(drifter.sample(k, float(k), 5.0 + 0.01 * k, noise=noise))
            if k == 30:  # a disconnect in the middle of a sentence, then the drifter comes back
                drifter.sock.sendall(encode(Sample(31, 31.0, 5.3, 0.0))[:17])
                drifter.sock.close()
                drifter.accept()
        drifter.sock.sendall(encode(Sample(60, 60.0, 5.6, 0.0)))  # the mission's end
        thread.join(10.0)
    finally:
        drifter.close()
    summary = box["summary"]
    assert all(isinstance(r, Command) for r in replies)
    counts = summary.counts
    assert counts.garbage == 960 and counts.checksum == 20 and counts.truncated == 20 + 1
    assert counts.overlong == 20 and counts.connects == 2
    log = read_log(tmp_path / "fuzz.csv")
    np.testing.assert_array_equal(log.t, np.arange(61.0))
    np.testing.assert_allclose(log.depth, 5.0 + 0.01 * np.arange(61), atol=1e-12)
    record = read_toml(tmp_path / "fuzz.toml")
    assert record["counts"]["garbage"] == 960 and record["samples"] == 61


def _samples(sock):
    """The samples a client of the drifter receives on ``sock``, until it closes."""
    framer = LineFramer(Counts())
    while data := sock.recv(4096):
        yield from (m for m in read_messages(framer, data) if isinstance(m, Sample))


def test_garbage_sent_to_the_drifter_is_counted_and_the_commands_still_hold():
    server = SimServer(P, 12.0, Sensors.default(1), options=ServerOptions(fast=True, reply_timeout=2.0,
                                                                          idle_exit=5.0))
    junk = list(_junk(np.random.default_rng(5), 120))
    with served(server) as box:
        for attempt in range(2):  # the first client leaves mid-line; the drifter keeps its state
            sock = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
            for sample in _samples(sock):
                if sample.t >= 12.0:
                    break
                if attempt == 0 and sample.seq == 5:
                    sock.sendall(encode(Command(5, 50.0))[:9])  # cut mid-sentence
                    break
                noise = b"".join(junk[sample.seq * 10:(sample.seq + 1) * 10])
                stale = encode(Command(sample.seq + 7, 1.0))
                sock.sendall(noise + stale + encode(Command(sample.seq, 10.0 * sample.seq)))
            sock.close()
    result = box["result"]
    np.testing.assert_array_equal(result.u_c[:12], 10.0 * np.arange(12))
    assert server.counts.garbage == 120 and server.counts.stale == 12 and server.counts.truncated == 1
    assert server.counts.connects == 2


@pytest.mark.slow
def test_a_lost_link_makes_the_supervisor_act_within_a_sample_of_its_timeout():
    dt = 0.2
    drifter = _FakeDrifter(dt)
    limits = {"data_loss": 1.0, "data_loss_ascend": 2.0}
    box = {}
    thread = threading.Thread(target=lambda: box.setdefault(
        "summary", _runtime(drifter.port, "pid", 5.0, limits=limits,
                            options=RuntimeOptions(grace=15.0, link_timeout=10.0)).run()), daemon=True)
    thread.start()
    try:
        drifter.accept()
        for k in range(6):
            assert drifter.sample(k, k * dt) is not None
        silent_from = 5 * dt
        time.sleep(3.0)  # the link goes quiet: the drifter's samples 6 to 19 are lost
        back = drifter.sample(20, silent_from + 3.0)
        drifter.sock.sendall(encode(Sample(26, 5.2, 5.0, 0.0)))  # the mission's end
        thread.join(10.0)
    finally:
        drifter.close()
    events = box["summary"].events
    (hold,), (ascend,) = ([e for e in events if e["action"] == a] for a in ("hold", "ascend"))
    assert 1.0 <= hold["t"] - silent_from <= 1.0 + dt
    assert 2.0 <= ascend["t"] - silent_from <= 2.0 + dt
    assert back.target == P.u_min  # the first command after the link is back: the ascent


def _sentence(body: bytes) -> bytes:
    """A line with a valid checksum, whatever its fields."""
    return b"$" + body + b"*%02X\r\n" % checksum(body)


def test_the_drifter_survives_a_command_whose_number_overflows():
    server = SimServer(P, 5.0, Sensors.default(1), options=ServerOptions(fast=True, reply_timeout=2.0,
                                                                         idle_exit=5.0))
    with served(server) as box:
        with socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as sock:
            for sample in _samples(sock):
                if sample.t >= 5.0:
                    break
                overflow = _sentence(b"DRCMD,%d,1e999,00" % sample.seq)  # inf, were it read
                sock.sendall(overflow + encode(Command(sample.seq, 20.0)))
    np.testing.assert_array_equal(box["result"].u_c, [20.0] * 5 + [math.nan])
    assert server.counts.malformed == 5 and server.counts.ignored() == 5


def _driven(runtime):
    """``runtime`` running in a thread; yields a dict that gets its ``summary`` (or its ``error``)."""
    return _in_thread(runtime.run, "summary", Exception)


def _odd_dive(n, odd, **runtime):
    """A pid run of ``n`` samples against a drifter that sends ``odd`` (see :func:`_dive`): its
    summary and the replies."""
    drifter = _FakeDrifter()
    try:
        with _driven(_runtime(drifter.port, "pid", float(n), **runtime)) as box:
            drifter.accept()
            replies = _dive(drifter, n, odd)
    finally:
        drifter.close()
    return box["summary"], replies


def _dive(drifter, n, odd):
    """Samples 0..n-1 (t = seq s), the lines ``odd[k]`` sent before sample k; the replies; then the end."""
    replies = []
    for k in range(n):
        if k in odd:
            drifter.sock.sendall(odd[k])
        replies.append(drifter.sample(k, float(k)))
    drifter.sock.sendall(encode(Sample(n, float(n), 5.0, 0.0)))  # the mission's end
    return replies


def test_a_stray_hello_mid_run_is_counted_and_the_run_goes_on():
    stray = encode(Hello(1, 0.5, 100.0, "other")) + encode(Hello(2, 1.0, 100.0, "next"))
    summary, replies = _odd_dive(10, {4: stray, 6: encode(Hello(1, 1.0, 100.0, "fake"))})
    assert all(isinstance(r, Command) for r in replies) and summary.answered == 10
    assert summary.counts.implausible == 2  # the same hello again is no news
    ignored = [e for e in summary.link_events if e["event"] == "hello ignored"]
    assert len(ignored) == 2 and "version 2" in ignored[1]["reason"]


def test_a_sample_whose_clock_disagrees_with_its_seq_is_ignored(tmp_path):
    odd = {3: encode(Sample(3, 1e9, 5.0, 0.0)),  # a clock 31 years ahead of its seq
           6: _sentence(b"DRFTR,6,1e300,5.0,0.0,00"),  # beyond the protocol's range
           8: _sentence(b"DRFTR,8,1e999,5.0,0.0,00")}  # inf
    summary, replies = _odd_dive(10, odd, log=tmp_path / "t.csv")
    assert all(isinstance(r, Command) for r in replies) and summary.answered == 10
    assert summary.counts.implausible == 1 and summary.counts.malformed == 2
    np.testing.assert_array_equal(read_log(tmp_path / "t.csv").t, np.arange(11.0))


def test_a_sample_whose_seq_leaps_is_ignored_and_the_ascent_still_goes_out():
    odd = {3: encode(Sample(4_000_000_000, 3.0, 5.0, 0.0)),  # a seq its clock cannot have reached
           5: _sentence(b"DRFTR,%d,5.0,5.0,0.0,00" % 10**30)}  # beyond 32 bits
    summary, replies = _odd_dive(12, odd, limits={"mission_time": 8.0})
    assert all(isinstance(r, Command) for r in replies) and summary.answered == 12
    assert summary.counts.implausible == 1 and summary.counts.malformed == 1
    assert [r.target for r in replies[8:]] == [P.u_min] * 4  # the mission's ascent, sent


@pytest.mark.slow
def test_a_drifter_that_sends_only_stale_samples_is_taken_as_lost():
    drifter = _FakeDrifter()
    options = RuntimeOptions(grace=15.0, link_timeout=1.0, reconnect_delay=0.05)
    try:
        with _driven(_runtime(drifter.port, "pid", 6.0, options=options)) as box:
            drifter.accept()
            assert all(drifter.sample(k, float(k)) for k in range(3))
            drifter.sock.settimeout(0.1)
            end = time.monotonic() + 5.0
            with contextlib.suppress(OSError):  # the runtime closes the link: a reset or an end
                while time.monotonic() < end:
                    drifter.sock.sendall(encode(Sample(1, 1.0, 5.0, 0.0)))  # old, again and again
                    with contextlib.suppress(TimeoutError):
                        if drifter.sock.recv(4096) == b"":
                            break
            assert time.monotonic() < end  # dropped: the link watchdog saw no valid sample
            drifter.sock.close()
            drifter.accept()
            assert all(drifter.sample(k, float(k)) for k in range(3, 6))
            drifter.sock.sendall(encode(Sample(6, 6.0, 5.0, 0.0)))
    finally:
        drifter.close()
    summary = box["summary"]
    assert summary.counts.connects == 2 and summary.answered == 6 and summary.counts.stale > 0


@pytest.mark.slow
def test_a_hello_out_of_range_is_no_hello_and_the_run_fails_within_its_first_contact():
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]

    def drifter():  # answers every query with a hello of dt 1e300 s
        sock, _ = listener.accept()
        with sock:
            hello = _sentence(b"DRHLO,1,1e300,100.0,far")
            sock.sendall(hello)
            with contextlib.suppress(OSError):
                while sock.recv(4096):
                    sock.sendall(hello)

    thread = threading.Thread(target=drifter, daemon=True)
    thread.start()
    runtime = _runtime(port, "pid", 10.0, options=RuntimeOptions(grace=15.0, first_contact=2.0))
    start = time.monotonic()
    with pytest.raises(ConnectionError, match="no valid hello") as error:
        runtime.run()
    assert time.monotonic() - start < 4.0 and "malformed" in str(error.value)
    thread.join(5.0)
    listener.close()


def test_an_absurd_first_reading_is_survived_and_never_reaches_the_estimator():
    drifter = _FakeDrifter()
    try:
        with _driven(_runtime(drifter.port, "rate-mpc", 8.0)) as box:
            drifter.accept()
            drifter.sock.sendall(_sentence(b"DRFTR,0,0.0,1e308,0.0,00"))  # beyond the protocol's range
            replies = [drifter.sample(0, 0.0, depth=5000.0)]  # within it, beyond any drifter
            replies += [drifter.sample(k, float(k)) for k in range(1, 8)]
            drifter.sock.sendall(encode(Sample(8, 8.0, 5.0, 0.0)))
    finally:
        drifter.close()
    summary = box["summary"]
    assert all(isinstance(r, Command) for r in replies) and summary.counts.malformed == 1
    assert [(e["rule"], e["action"]) for e in summary.events] == [("range", "reject")]
    assert all(r.target > P.u_min and not r.flags for r in replies)  # no ascent, no release


class _Brittle:
    """The pid pilot, but its step raises at t = 3 s (as a poisoned estimator's would)."""

    def __init__(self, dt):
        self.pilot = make_pilot("pid", P, dt=dt)
        self.name, self.dt, self.estimator = "brittle", dt, self.pilot.estimator

    def reset(self):
        self.pilot.reset()

    def step(self, t, depth, actuator, r):
        if t == 3.0:
            raise FloatingPointError("overflow in the estimator")
        return self.pilot.step(t, depth, actuator, r)


def test_an_agent_that_raises_leaves_its_sample_unanswered_and_the_run_goes_on():
    drifter = _FakeDrifter()
    runtime = Runtime(parse_url(f"tcp://127.0.0.1:{drifter.port}"), _Brittle, lambda t: 5.0, 6.0,
                      options=RUNTIME)
    try:
        with _driven(runtime) as box:
            drifter.accept()
            replies = []
            for k in range(6):
                drifter.sock.sendall(encode(Sample(k, float(k), 5.0, 0.0)))
                replies.append(drifter.command(k, timeout=0.5 if k == 3 else 5.0))
            drifter.sock.sendall(encode(Sample(6, 6.0, 5.0, 0.0)))
    finally:
        drifter.close()
    assert [r is None for r in replies] == [False, False, False, True, False, False]
    (failed,) = [e for e in box["summary"].link_events if e["event"] == "agent failed"]
    assert "FloatingPointError" in failed["reason"] and box["summary"].answered == 5


@pytest.mark.slow
def test_a_run_that_hears_no_mission_end_says_it_ended_at_its_wall_clock_limit(tmp_path):
    drifter = _FakeDrifter()
    runtime = _runtime(drifter.port, "pid", 3.0, log=tmp_path / "quiet.csv",
                       options=RuntimeOptions(grace=1.0, link_timeout=10.0))
    try:
        with _driven(runtime) as box:
            drifter.accept()
            assert drifter.sample(0, 0.0) and drifter.sample(1, 1.0)  # then silence
    finally:
        drifter.close()
    ended = box["summary"].ended
    assert ended.startswith("at the wall-clock limit (4 s") and "mission time 1 s" in ended
    assert read_toml(tmp_path / "quiet.toml")["ended"] == ended


def _greeted(make_runtime, *hellos):
    """A runtime (``make_runtime(port)``) against a drifter that says ``hellos`` in turn, the first on
    connecting and each next one when asked, then (if the run goes on) three samples and the end."""
    drifter = _FakeDrifter()
    runtime = make_runtime(drifter.port)
    try:
        with _driven(runtime) as box:
            drifter.sock, _ = drifter.listener.accept()
            drifter.framer = LineFramer(drifter.counts)
            for hello in hellos:
                drifter.sock.sendall(encode(hello))
                time.sleep(0.2)  # the runtime reads it, and asks again if it doubts it
            if "error" not in box and runtime.hello is not None:
                replies = [drifter.sample(k, float(k)) for k in range(3)]
                drifter.sock.sendall(encode(Sample(3, 3.0, 5.0, 0.0)))
                box["replies"] = replies
    finally:
        drifter.close()
    return runtime, box


def _agent_at(dt):
    return make_supervisor(make_pilot("pid", P, dt=dt), P)


def test_a_pilot_the_drifter_sample_time_cannot_build_is_refused_by_name():
    def make_agent(dt):
        raise OverflowError(f"horizon too long at dt = {dt}")

    def make_runtime(port):
        return Runtime(parse_url(f"tcp://127.0.0.1:{port}"), make_agent, lambda t: 5.0, 10.0, options=RUNTIME)

    hello = Hello(1, 2.0, 100.0, "slow")
    runtime, box = _greeted(make_runtime, hello, hello)
    assert isinstance(box["error"], ValueError) and "sample time 2 s" in str(box["error"])
    events = [e["event"] for e in runtime.summary.link_events]
    assert events[-3:] == ["hello doubted", "refused", "disconnected"]


@pytest.mark.parametrize("hello, message", [(Hello(2, 1.0, 100.0, "next"), "protocol version 2"),
                                            (Hello(1, 1.0, 50.0, "shallow"), "rated to 50 m")])
def test_a_drifter_that_says_twice_what_no_run_can_be_made_with_is_refused(hello, message):
    def make_runtime(port):
        return Runtime(parse_url(f"tcp://127.0.0.1:{port}"), _agent_at, lambda t: 5.0, 10.0, max_depth=60.0,
                       options=RUNTIME)

    runtime, box = _greeted(make_runtime, hello, hello)
    assert isinstance(box["error"], ValueError) and message in str(box["error"])
    assert message in runtime.summary.link_events[-2]["reason"]


def test_one_corrupt_first_hello_is_asked_again_and_the_run_goes_on():
    def make_runtime(port):
        return Runtime(parse_url(f"tcp://127.0.0.1:{port}"), _agent_at, lambda t: 5.0, 3.0, max_depth=60.0,
                       options=RUNTIME)

    runtime, box = _greeted(make_runtime, Hello(1, 1.0, 10.0, "fake"), Hello(1, 1.0, 100.0, "fake"))
    assert all(isinstance(r, Command) for r in box["replies"]) and box["summary"].answered == 3
    assert runtime.hello.max_depth == 100.0 and runtime.summary.link_events[1]["event"] == "hello doubted"


@pytest.mark.slow
@pytest.mark.parametrize("url", ["tcp://127.0.0.1:{port}", "serial:///dev/no-such-drifter"])
def test_run_with_no_drifter_fails_within_seconds_and_says_why(tmp_path, capsys, url):
    with socket.create_server(("127.0.0.1", 0)) as closed:
        port = closed.getsockname()[1]
    url = url.format(port=port)
    start = time.monotonic()
    code = main(["run", "--connect", url, "--controller", "pid", "--setpoint", "5", "--duration", "1",
                 "--log", str(tmp_path / "x.csv")])
    assert code == 1 and time.monotonic() - start < 10.0
    err = capsys.readouterr().err
    assert f"no drifter at {url} within 5 s" in err and "cannot" in err
    assert f"no drifter at {url}" in read_toml(tmp_path / "x.toml")["error"]


def test_a_stopped_server_gives_the_run_until_the_stop():
    server = SimServer(P, 100.0, Sensors.default(3), options=ServerOptions(fast=True, idle_exit=0.5))
    with served(server) as box:
        with socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as sock:
            for sample in _samples(sock):
                if sample.seq == 6:
                    break  # the client leaves; no other comes
                sock.sendall(encode(Command(sample.seq, 30.0 + sample.seq)))
    stopped = box["stopped"]
    assert "no client for 0.5 s" in str(stopped)
    partial, full = stopped.result, _replayed(30.0 + np.arange(6.0), 6)
    assert len(partial.t) == 7 and partial.meta["stopped"] == str(stopped) and partial.meta["duration"] == 6.0
    np.testing.assert_array_equal(partial.u_c[:6], 30.0 + np.arange(6.0))
    for column in ("depth", "velocity", "actuator", "depth_reading"):
        np.testing.assert_array_equal(partial.series[column][:6], full.series[column][:6])


def _replayed(commands, duration):
    """The simulated drifter's run of ``duration`` s under ``commands``, in one process."""
    class Replay:
        name, dt, release, params = "replay", 1.0, False, P
        estimator = make_pilot("pid", P).estimator

        def reset(self):
            pass

        def settings(self):
            return {}

        def step(self, t, depth, actuator, r):
            return float(commands[int(round(t))])

    return simulate(Replay(), 0.0, duration, params=P, sensors=Sensors.default(3))


@pytest.mark.parametrize("way_out", ["SIGTERM", "idle-exit", "end"])
def test_sim_server_saves_its_run_on_every_way_out(tmp_path, way_out):
    duration = "4" if way_out == "end" else "1000"
    idle = ["--idle-exit", "0.5"] if way_out == "idle-exit" else []
    server = subprocess.Popen(
        [sys.executable, "-m", "drifter.cli", "sim-server", "--port", "0", "--fast", "--duration", duration,
         *idle, "--out", str(tmp_path / "truth")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(server.stdout.readline().split("listening on 127.0.0.1:")[1].split()[0])
        with socket.create_connection(("127.0.0.1", port), timeout=5.0) as sock:
            for sample in _samples(sock):
                if sample.seq == 4:
                    break
                sock.sendall(encode(Command(sample.seq, 10.0)))
        if way_out == "SIGTERM":
            time.sleep(0.3)
            server.send_signal(signal.SIGTERM)
        code = server.wait(20.0)
        out, err = server.communicate()
    finally:
        server.kill()
        server.stdout.close()
        server.stderr.close()
    assert code == {"SIGTERM": 130, "idle-exit": 0, "end": 0}[way_out], err
    saved = Result.load(tmp_path / "truth")
    assert len(saved.t) == 5 and list(saved.u_c[:4]) == [10.0] * 4
    assert f"wrote {tmp_path / 'truth.csv'}" in out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_the_fast_drifter_ascends_on_its_own_when_its_runtime_is_silent():
    server = SimServer(P, 8.0, Sensors.default(2), options=ServerOptions(fast=True, reply_timeout=0.05,
                                                                         link_timeout=2.0, idle_exit=5.0))
    with served(server) as box:
        with socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as sock:
            statuses = [(sample.t, sample.status) for sample in _samples(sock)]
    result = box["result"]
    held = result.actuator_reading[0]  # before any command: the bladder as it was
    assert np.all(result.u_c[:2] == held) and np.all(result.u_c[2:8] == P.u_min)
    assert [bool(s & Status.AUTONOMOUS) for _, s in statuses] == [False] * 3 + [True] * 6
    assert all(s & Status.MISSED for _, s in statuses[1:])


def test_the_real_time_drifter_ascends_on_its_own_with_no_runtime_at_all():
    server = SimServer(P, 1.0, Sensors.default(2), dt=0.1, options=ServerOptions(link_timeout=0.3))
    start = time.monotonic()
    with served(server) as box:
        pass
    elapsed = time.monotonic() - start
    result = box["result"]
    assert 0.85 <= elapsed <= 3.0  # real time: ten samples of 0.1 s
    np.testing.assert_array_equal(result.u_c[3:10], P.u_min)
    assert np.all(result.u_c[:3] == result.actuator_reading[0])


def test_the_log_is_what_identify_reads(tmp_path):
    server = SimServer(P, 60.0, Sensors.default(4), options=FAST)
    with served(server) as box:
        runtime = _runtime(server.port, "rate-mpc", 60.0, log=tmp_path / "sea.csv", setpoint=4.0)
        runtime.run()
    log = read_log(tmp_path / "sea.csv")
    truth = box["result"]
    assert len(log) == 61 and log.pump is not None
    np.testing.assert_array_equal(log.pump[:60], truth.pump_time[:60] > 0)
    np.testing.assert_array_equal(log.valve[:60], truth.valve_time[:60] > 0)
    assert math.isnan(log.pump[60])  # what runs after the last sample is unknown
    record = read_toml(tmp_path / "sea.toml")
    assert record["hello"]["dt"] == 1.0 and record["agent"]["supervisor"]["data_loss"] == 5.0


@pytest.mark.parametrize("argv, message", [
    (["--setpoint", "150"], "rated to 100 m"),
    (["--setpoint", "97"], "depth limit 95 m"),
    (["--setpoint", "-1"], "refused"),
])
def test_run_refuses_a_setpoint_past_the_rated_depth(tmp_path, capsys, argv, message):
    code = main(["run", "--connect", "tcp://127.0.0.1:9", "--controller", "pid", *argv, "--duration", "10",
                 "--log", str(tmp_path / "x.csv")])
    assert code == 1 and message in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()  # refused before connecting


def test_run_refuses_a_mission_past_the_rated_depth_and_bad_urls(tmp_path, capsys):
    mission = tmp_path / "m.toml"
    mission.write_text("[mission]\ntimeout = 100\n"
                       "segments = [{depth = 5.0, duration = 60.0}, {depth = 120.0, duration = 60.0}]\n")
    args = ["run", "--controller", "pid", "--duration", "10", "--log", str(tmp_path / "x.csv")]
    assert main([*args, "--connect", "tcp://127.0.0.1:9", "--mission", str(mission)]) == 1
    assert "max_depth = 100" in capsys.readouterr().err
    assert main([*args, "--connect", "udp://somewhere", "--setpoint", "5"]) == 1
    assert "tcp://HOST:PORT" in capsys.readouterr().err


def test_urls():
    assert parse_url("tcp://127.0.0.1:4000").port == 4000
    serial = parse_url("serial:///dev/ttyUSB0?baud=9600")
    assert (serial.kind, serial.device, serial.baud) == ("serial", "/dev/ttyUSB0", 9600)
    assert parse_url("serial:///dev/ttyS1").baud == 115200
    for bad in ("tcp://host", "tcp://host:port", "serial://dev/tty", "serial:///dev/tty?baud=fast",
                "serial:///dev/tty?parity=E", "http://x:1"):
        with pytest.raises(ValueError, match="expected"):
            parse_url(bad)


def test_the_commands_end_to_end(tmp_path, capsys):
    server = subprocess.Popen(
        [sys.executable, "-m", "drifter.cli", "sim-server", "--port", "0", "--fast", "--duration", "40",
         "--idle-exit", "10", "--fault", "pump-weak", "--fault-onset", "5", "--out", str(tmp_path / "truth")],
        stdout=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        port = int(line.split("listening on 127.0.0.1:")[1].split()[0])
        code = main(["run", "--connect", f"tcp://127.0.0.1:{port}", "--controller", "pid", "--setpoint", "3",
                     "--duration", "40", "--log", str(tmp_path / "run.csv")])
        assert server.wait(20.0) == 0
    finally:
        server.kill()
        server.stdout.close()
    out = capsys.readouterr().out
    assert code == 0 and "samples 41, answered 40" in out and "ended at the mission's end (t = 40 s" in out
    assert len(read_log(tmp_path / "run.csv")) == 41
    assert (tmp_path / "truth.csv").exists()


def test_a_serial_line_carries_the_same_run():
    master, slave = os.openpty()
    tty.setraw(slave)
    server = SimServer(P, 20.0, Sensors.default(9), options=FAST)

    def bridge():  # the pty's other end wired to the simulated drifter, once the runtime opened it
        select.select([master], [], [], 10.0)  # the runtime's first query: the port is open
        with socket.create_connection(("127.0.0.1", server.port)) as sock:
            while True:
                ready, _, _ = select.select([master, sock], [], [], 10.0)
                if not ready:
                    return
                if sock in ready:
                    data = sock.recv(4096)
                    if not data:
                        return
                    os.write(master, data)
                if master in ready:
                    os.write(sock.fileno(), os.read(master, 4096))

    with served(server) as box:
        wire = threading.Thread(target=bridge, daemon=True)
        wire.start()
        runtime = _runtime(None, "pid", 20.0, url=f"serial://{os.ttyname(slave)}?baud=115200")
        runtime.run()
        wire.join(10.0)
    os.close(master)
    os.close(slave)
    _assert_same_run(box["result"], runtime, _reference("pid", 20.0, 9))
