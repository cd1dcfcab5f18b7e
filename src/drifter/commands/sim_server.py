"""``drifter sim-server``: the simulated drifter (exact plant, sensor models, faults) on a TCP port.

``--out`` saves the run on every way out: its end, ``--idle-exit``, SIGTERM or Ctrl-C (the
run until then; exit 130 for a signal, as every command interrupted).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from drifter.commands.common import add_command, load_params, seed


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.safety.faults import fault_names

    p = add_command(subparsers, "sim-server", "serve the simulated drifter over the line protocol",
                    description="Serve the exact plant with the sensor models over the line protocol "
                                "(docs/protocol.md), one client at a time; `drifter run` drives it.")
    p.add_argument("--port", type=int, required=True, help="TCP port (0: a free one, printed)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind")
    p.add_argument("--fast", action="store_true",
                   help="as fast as the runtime answers (the clock stands still without a client); "
                        "without it, in real time")
    p.add_argument("--fault", action="append", default=[], choices=fault_names(), metavar="NAME",
                   help=f"a fault from --fault-onset on (repeatable): {', '.join(fault_names())}")
    p.add_argument("--fault-onset", type=float, default=60.0, help="onset of the faults [s]")
    p.add_argument("--duration", type=float, default=86400.0, help="the drifter's run [s of its clock]")
    p.add_argument("--dt", type=float, default=1.0, help="sample time [s]")
    p.add_argument("--sensors", choices=("default", "ideal"), default="default",
                   help="default: 1 cm depth noise, 2 mm resolution, 0.5 unit flow noise; ideal: the truth")
    p.add_argument("--seed", type=seed, default=None,
                   help="the run's seed, reseeding the sensors' noise and the random faults "
                        "(none given: their own seeds, the sensors' 0)")
    p.add_argument("--reply-timeout", type=float, default=None,
                   help="longest wait for a command [s] (none given: 10 s with --fast, else dt/2)")
    p.add_argument("--link-timeout", type=float, default=10.0,
                   help="drifter time [s] without a valid command before it ascends on its own")
    p.add_argument("--idle-exit", type=float, default=None,
                   help="stop after this long [s] without a client (none given: never)")
    p.add_argument("--out", type=Path, default=None,
                   help="save the run (truth, readings, commands) as OUT.csv and OUT.toml, however "
                        "the server ends: its run over, idle, SIGTERM or Ctrl-C (none given: not saved)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.runtime import ServerOptions, ServerStopped, SimServer
    from drifter.safety.faults import make_fault
    from drifter.seeding import seed_run
    from drifter.sensors import Sensors

    params = load_params(args)
    sensors = Sensors.default() if args.sensors == "default" else Sensors.ideal()
    faults = [make_fault(name, onset=args.fault_onset) for name in args.fault]
    if args.seed is not None:
        sensors, _, faults = seed_run(args.seed, sensors=sensors, faults=faults)
    options = ServerOptions(host=args.host, port=args.port, fast=args.fast, reply_timeout=args.reply_timeout,
                            link_timeout=args.link_timeout, idle_exit=args.idle_exit)
    server = SimServer(params, args.duration, sensors, faults, args.dt, options=options)
    print(f"listening on {args.host}:{server.port} ({'fast' if args.fast else 'real time'}, "
          f"dt {args.dt:g} s, faults: {', '.join(args.fault) or 'none'})", flush=True)
    with _signals_stop(server) as signalled:
        try:
            result = server.run()
        except ServerStopped as exc:
            why = f"{signalled[0]} received" if signalled else str(exc)
            print(f"stopped at t = {exc.result.t[-1]:g} s: {why}; counts {server.counts.to_dict()}")
            _save(exc.result, args.out)
            if signalled:
                raise KeyboardInterrupt from None  # the command line's way out for a signal
            return 0
    print(f"run over at t = {result.t[-1]:g} s; counts {server.counts.to_dict()}")
    _save(result, args.out)
    return 0


@contextlib.contextmanager
def _signals_stop(server: Any) -> Iterator[list[str]]:
    """SIGTERM and SIGINT stop ``server`` (its run then ends at its next sample, saved) rather
    than interrupt wherever it is; yields the names of the signals received."""
    received: list[str] = []

    def stop(signum: int, frame: object) -> None:
        received.append(signal.Signals(signum).name)
        server.stop()

    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield received
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _save(result: Any, out: Path | None) -> None:
    if out is not None:
        print("wrote " + ", ".join(str(f) for f in result.save(out)), flush=True)
