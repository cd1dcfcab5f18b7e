"""Round-trip latency of one exchange between a drifter and the runtime, on loopback TCP.

Run: ``python benchmarks/bench_runtime.py [--samples N]``. A scripted drifter (this
process) sends a sample sentence and waits for the command; the runtime (a thread of this
process, as ``drifter run`` runs it) decodes it, steps its supervised pilot, logs the row
and answers. The time from the sample's send to the command's arrival is one exchange;
printed are its median and p99 for each pilot, beside a bare socket echo of the same
bytes (the loopback's own floor), and the fast loop's throughput (``drifter run`` against
the simulated drifter of ``drifter sim-server --fast``, samples per second of wall
clock). The machine is shared: the numbers are this machine's, now.
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import statistics
import threading
import time

import numpy as np

from drifter import DrifterParams, make_pilot
from drifter.runtime import Runtime, RuntimeOptions, ServerOptions, SimServer, parse_url
from drifter.runtime.protocol import Command, Counts, Hello, LineFramer, Sample, encode, read_messages
from drifter.safety.supervisor import make_supervisor
from drifter.sensors import Sensors

P = DrifterParams()


def _percentiles(times: list[float]) -> tuple[float, float]:
    ms = np.array(times) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 99))


def _exchanges(sock: socket.socket, n: int) -> list[float]:
    """Send ``n`` samples one at a time; the time [s] each command took to come back."""
    framer = LineFramer(Counts())
    times = []
    for k in range(n + 1):
        line = encode(Sample(k, float(k), 5.0 + 0.001 * k, 10.0))
        start = time.perf_counter()
        sock.sendall(line)
        if k == n:
            return times  # the mission's end: not answered
        while not any(isinstance(m, Command) for m in read_messages(framer, sock.recv(4096))):
            pass
        times.append(time.perf_counter() - start)
    return times


def runtime_latency(controller: str, n: int) -> list[float]:
    """Exchange times [s] with the runtime driving ``controller`` under the supervisor."""
    listener = socket.create_server(("127.0.0.1", 0))

    def make_agent(dt: float):  # noqa: ANN202 - a supervisor
        return make_supervisor(make_pilot(controller, P, dt=dt), P)

    runtime = Runtime(parse_url(f"tcp://127.0.0.1:{listener.getsockname()[1]}"), make_agent,
                      lambda t: 5.0, float(n), None, options=RuntimeOptions(grace=60.0, link_timeout=30.0))
    thread = threading.Thread(target=runtime.run, daemon=True)
    thread.start()
    sock, _ = listener.accept()
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.sendall(encode(Hello(1, 1.0, 100.0, "bench")))
    times = _exchanges(sock, n)
    thread.join(30.0)
    sock.close()
    listener.close()
    return times


def echo_latency(n: int) -> list[float]:
    """Exchange times [s] with a bare echo of the bytes (no protocol, no pilot)."""
    listener = socket.create_server(("127.0.0.1", 0))

    def echo() -> None:
        conn, _ = listener.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with contextlib.suppress(ConnectionError), conn:  # the drifter leaves without reading the last
            while data := conn.recv(4096):
                conn.sendall(encode(Command(0, 1.0)) if b"\n" in data else b"")

    thread = threading.Thread(target=echo, daemon=True)
    thread.start()
    sock = socket.create_connection(("127.0.0.1", listener.getsockname()[1]))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    times = _exchanges(sock, n)
    sock.close()
    thread.join(5.0)
    listener.close()
    return times


def fast_loop(controller: str, duration: float) -> float:
    """Samples per wall second of the runtime against the fast simulated drifter."""
    server = SimServer(P, duration, Sensors.default(0), options=ServerOptions(fast=True))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()

    def make_agent(dt: float):  # noqa: ANN202 - a supervisor
        return make_supervisor(make_pilot(controller, P, dt=dt), P)

    start = time.perf_counter()
    Runtime(parse_url(f"tcp://127.0.0.1:{server.port}"), make_agent, lambda t: 5.0, duration).run()
    elapsed = time.perf_counter() - start
    thread.join(10.0)
    return duration / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=2000, help="exchanges per measurement")
    args = parser.parse_args()
    print(f"{'exchange':38s} {'median ms':>10s} {'p99 ms':>10s}")
    median, p99 = _percentiles(echo_latency(args.samples))
    print(f"{'bare TCP echo (loopback floor)':38s} {median:10.3f} {p99:10.3f}")
    for controller in ("pid", "rate-mpc"):
        median, p99 = _percentiles(runtime_latency(controller, args.samples))
        print(f"{'runtime, supervised ' + controller + ' + ekf':38s} {median:10.3f} {p99:10.3f}")
    for controller in ("pid", "rate-mpc"):
        rate = statistics.median(fast_loop(controller, 600.0) for _ in range(3))
        print(f"fast loop, {controller}: {rate:,.0f} samples/s (drifter run vs sim-server --fast, 600 s)")


if __name__ == "__main__":
    main()
