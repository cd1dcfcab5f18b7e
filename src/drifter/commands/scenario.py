"""``drifter scenario``: one controller in one scenario: series, metrics and plots."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from drifter.commands.common import add_command, endurance_note, load_params, output_in, parse_options, seed
from drifter.commands.reporter import BarReporter


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.controllers import controller_names
    from drifter.estimators import estimator_names
    from drifter.pilot import pilot_preset_names

    p = add_command(subparsers, "scenario", "one controller in one scenario (sea, sensors, mission)")
    p.add_argument("name", nargs="?", help="a scenario name (see --list) or a scenario TOML file")
    p.add_argument("--list", action="store_true", help="name every known scenario and its mission")
    p.add_argument("--controller", default="rate-mpc", help=f"one of: {', '.join(controller_names())}")
    p.add_argument("--pilot", default="default", choices=pilot_preset_names(),
                   help="the pilot's configuration (a preset of drifter.pilot.PRESETS)")
    p.add_argument("--estimator", default=None, choices=estimator_names(),
                   help="the pilot's estimator (none given: the preset's, by default the bank of EKFs)")
    p.add_argument("--starts-per-hour", type=_budget, default=None, metavar="N",
                   help="the pilot's starts budget [1/h]: its hold's band adapts to it "
                        "(none given: the pilot's fixed band)")
    p.add_argument("--water-frame", action="store_true",
                   help="the setpoint moves with the water (an isopycnal): the pilot holds in its frame "
                        "(drifter.pilot.PilotOptions.water_frame)")
    p.add_argument("--backend", choices=("python", "c"), default="python",
                   help="the pilot in Python, or as generated C built on this computer (docs/embedded.md)")
    p.add_argument("--seed", type=seed, default=None,
                   help="the run's seed, reseeding the sensors' noise and the sea's random motion "
                        "(none given: the scenario's own seeds)")
    p.add_argument("--passive", action="store_true",
                   help="no pilot: the drifter left alone at the mission's first depth, neutral there")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, e.g. horizon=30 (repeatable)")
    p.add_argument("--out", type=Path, default=Path("out/scenario"), help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter.missions.scenario import load_scenario, scenario_names

    if args.list:
        for name in scenario_names():
            scenario = load_scenario(name)
            print(f"{name:16s} {scenario.duration / 3600:5.2f} h  {scenario.description}")
        return 0
    if not args.name:
        raise ValueError("name a scenario (drifter scenario --list shows them)")
    import numpy as np

    from drifter.experiments.scenarios import (
        PILOTS,
        REFERENCES,
        ScenarioRun,
        passive_run,
        simulate_run,
    )
    from drifter.io import write_json
    from drifter.missions.scenario import hold_mask, hold_metrics
    from drifter.report import format_value, save_scenario_plot

    params = load_params(args)
    bars = BarReporter()
    try:
        if args.passive:
            result, scenario = passive_run(args.name, params, progress=bars)
            label, title = "passive", "passive drifter"
        else:
            given = parse_options([f"{args.controller}.{item}" for item in args.set])
            options = given.get(args.controller, {})
            budget = {} if args.starts_per_hour is None else {"starts_per_hour": args.starts_per_hour}
            estimator = {} if args.estimator is None else {"estimator": args.estimator}
            pilot = {**PILOTS[args.pilot], **estimator, **budget, **options}
            if args.water_frame:
                pilot["pilot_options"] = {**pilot.get("pilot_options", {}), "water_frame": True}
            run = ScenarioRun(args.name, args.controller, params, args.seed, pilot, args.backend)
            result, scenario = simulate_run(run, progress=bars)
            label, title = f"{args.controller}_{args.pilot}", f"{args.controller}, {args.pilot} pilot"
    finally:
        bars.close()
    mask = hold_mask(result, scenario)
    metrics = hold_metrics(result, mask, scenario.truth(params))
    stem = output_in(args.out, f"{scenario.name}_{label}")
    files = result.save(stem)
    files.append(write_json(stem.with_name(stem.name + "_metrics.json"),
                            {"scenario": scenario.to_dict(), "controller": label, **metrics}))
    files.append(save_scenario_plot(result, mask, metrics, stem.with_name(stem.name + ".png"),
                                    f"{scenario.name}: {title}", REFERENCES))
    print(f"{scenario.name}: {scenario.description}")
    goals = _goals(scenario.goal, None if args.passive else args.starts_per_hour)
    for key, value in metrics.items():
        print(f"{key:16s} {format_value(value)}" + (f"   ({goals[key]})" if key in goals else ""))
    if "pressure_depth" in result.series:  # the metrics are the pressure's; the depth below the surface too
        below = np.percentile(np.abs(result.depth - result.setpoint)[mask], 95)
        print(f"{'depth_p95_m':16s} {format_value(float(below))}   (depth below the moving surface, "
              "not what the sensor reads)")
    print(endurance_note())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def _goals(goal: dict[str, float], budget: float | None) -> dict[str, str]:
    """The scenario's goals as printed beside its metrics: under a starts budget the starts'
    goal is the budget's (within 10 %), the others the scenario's own (set without one)."""
    out = {key: f"goal <= {limit:g}" for key, limit in goal.items()}
    if budget is not None:
        out = {key: text + ", the scenario's without a budget" for key, text in out.items()}
        out["starts_per_h"] = f"budget {budget:g}: goal <= {1.1 * budget:g}"
    return out


def _budget(text: str) -> float:
    """A starts budget [1/h]: a finite number above 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"a starts budget must be a number of starts an hour above 0, "
                                         f"got {text!r}")
    return value
