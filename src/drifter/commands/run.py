"""``drifter run``: drive a drifter (or ``drifter sim-server``) over a link with the supervised pilot."""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.commands.common import add_command, load_params, parse_options
from drifter.params import DrifterParams
from drifter.safety.supervisor import Supervisor


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.controllers import controller_names
    from drifter.estimators import estimator_names
    from drifter.pilot import DEFAULT_ESTIMATOR

    p = add_command(subparsers, "run", "drive a drifter over tcp:// or serial:// with the supervised pilot",
                    description="Drive a drifter over a link (docs/protocol.md) with the supervised pilot "
                                "(docs/hardware.md); every sample is logged in the CSV format "
                                "`drifter identify` reads.")
    p.add_argument("--connect", required=True, metavar="URL",
                   help="tcp://HOST:PORT or serial:///dev/ttyUSB0?baud=115200")
    p.add_argument("--controller", default="rate-mpc", help=f"one of: {', '.join(controller_names())}")
    goal = p.add_mutually_exclusive_group(required=True)
    goal.add_argument("--setpoint", type=float, help="depth setpoint [m] (none given: --mission)")
    goal.add_argument("--mission", help="a built-in mission or a TOML file with a [mission] table "
                      "(drifter.missions.mission; none given: --setpoint)")
    p.add_argument("--duration", type=float, required=True, help="mission time [s] of the drifter's clock")
    p.add_argument("--log", type=Path, required=True, metavar="LOG.csv",
                   help="the log (its record beside it as LOG.toml)")
    p.add_argument("--estimator", default=DEFAULT_ESTIMATOR, choices=estimator_names(),
                   help="the pilot's estimator (the default pilot's: the bank of EKFs)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, e.g. R=0.5 (repeatable)")
    p.add_argument("--backend", choices=("python", "c"), default="python",
                   help="the pilot in Python, or as generated C built on this computer (docs/embedded.md)")
    p.add_argument("--limit", action="append", default=[], metavar="KEY=VALUE",
                   help="supervisor limit, e.g. data_loss=10 (repeatable; docs/hardware.md)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.controllers import controller_names
    from drifter.estimators import estimator_names
    from drifter.missions.mission import load_mission
    from drifter.pilot import make_pilot
    from drifter.runtime import Runtime, parse_url
    from drifter.safety.supervisor import SupervisorLimits, envelope, make_supervisor

    for kind, name, known in (("controller", args.controller, controller_names()),
                              ("estimator", args.estimator, estimator_names())):
        if name not in known:
            raise ValueError(f"unknown {kind} {name!r}; known: {', '.join(known)}")
    params = load_params(args)
    target = parse_url(args.connect)
    controller = parse_options([f"{args.controller}.{item}" for item in args.set]).get(args.controller, {})
    limits = parse_options([f"limit.{item}" for item in args.limit]).get("limit", {})
    if args.mission is not None:
        mission = load_mission(args.mission)
        if mission.needs_sea:
            raise ValueError(f"mission {mission.name!r} keeps an isopycnal: a run on a drifter takes "
                             "depth targets only")
        setpoint, deepest = mission.setpoint(params=params), mission.deepest
        if mission.timeout is not None:
            limits.setdefault("mission_time", mission.timeout)
    else:
        value = _refuse_past_rating(args.setpoint, params)
        setpoint, deepest = (lambda t: value), value
    limit = envelope(params, SupervisorLimits.from_mapping("supervisor", limits))
    if deepest > limit:
        raise ValueError(f"setpoint {deepest:g} m is beyond the supervisor's depth limit {limit:g} m "
                         f"(rated depth {params.max_depth:g} m): the envelope rule would end the mission; "
                         "set --limit depth_limit=... up to the rated depth")

    def make_agent(dt: float) -> Supervisor:
        pilot = make_pilot(args.controller, params, args.estimator, dt=dt, **controller)
        if args.backend == "c":
            from drifter.embedded import compiled

            pilot = compiled(pilot)
        return make_supervisor(pilot, params, **limits)

    settings = {"connect": args.connect, "controller": args.controller, "estimator": args.estimator,
                "backend": args.backend,
                "setpoint": args.setpoint, "mission": str(args.mission) if args.mission else None,
                "duration": args.duration, "params": params.to_dict()}
    summary = Runtime(target, make_agent, setpoint, args.duration, args.log, max_depth=deepest,
                      settings=settings).run()
    ignored = {k: v for k, v in summary.counts.to_dict().items() if v}
    print(f"samples {summary.samples}, answered {summary.answered}; counts {ignored}; ended {summary.ended}")
    for event in summary.events:
        if event["action"] != "reject":
            print(f"  t={event['t']:g} s  {event['rule']}: {event['action']} ({event['reason']})")
    rejected = sum(e["action"] == "reject" for e in summary.events)
    if rejected:
        print(f"  {rejected} depth readings rejected (outliers, stuck sensor)")
    print("wrote " + ", ".join(str(f) for f in summary.files))
    return 0


def _refuse_past_rating(setpoint: float, params: DrifterParams) -> float:
    if not 0.0 <= setpoint <= params.max_depth:
        raise ValueError(f"setpoint {setpoint:g} m refused: the drifter is rated to {params.max_depth:g} m "
                         "(max_depth in --params); a setpoint is a depth in [0, max_depth] m, positive down")
    return params.check_setpoint(setpoint)
