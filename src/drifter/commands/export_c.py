"""``drifter export-c``: the default pilot as portable C (docs/embedded.md), and its check on the STM32F405.

``--out DIR`` writes ``make_pilot(--controller, --params)`` as C into DIR (``--pilot``: a preset's
configuration of it, ``drifter.pilot.PRESETS``, where the C implements it); ``--check-target
DIR`` runs an exported DIR on the emulated STM32F405 (QEMU ``netduinoplus2``) on recorded
readings and prints its difference from the host build and from the Python pilot, its
instructions per step, flash, static RAM and stack.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from drifter.commands.common import add_command, load_params


def register(subparsers: argparse._SubParsersAction) -> None:
    from drifter.embedded import CONTROLLERS
    from drifter.pilot import pilot_preset_names

    p = add_command(subparsers, "export-c", "write the pilot as C for the drifter's computer, or check it",
                    description="Write the default pilot of make_pilot(--controller, --params) as C99 "
                                "into --out (docs/embedded.md); or, with --check-target DIR, run an "
                                "exported DIR on an emulated STM32F405 (QEMU netduinoplus2) and measure it.")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default=None,
                   help="the pilot's controller (none given: only with --check-target)")
    p.add_argument("--pilot", choices=pilot_preset_names(), default="default",
                   help="the pilot's preset (drifter.pilot.PRESETS); the C implements every one")
    p.add_argument("--precision", choices=("double", "single"), default="double",
                   help="drifter_real: double, or float")
    p.add_argument("--out", type=Path, default=None,
                   help="directory to write the C into (none given: only with --check-target)")
    p.add_argument("--check-target", type=Path, default=None, metavar="DIR",
                   help="run the exported DIR on the emulated STM32F405 and print its measures "
                        "(none given: export)")
    p.add_argument("--duration", type=float, default=None,
                   help="--check-target: the recorded dive and hold [s] (none given: 1500)")
    p.add_argument("--seed", type=int, default=0, help="--check-target: the recorded sensors' seed")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drifter import embedded

    if args.check_target is not None:
        if args.out is not None or args.controller is not None:
            raise ValueError("--check-target DIR checks an exported directory: "
                             "give it without --out and --controller")
        return _check(args.check_target, args.duration, args.seed)
    if args.controller is None or args.out is None:
        raise ValueError("export-c needs --controller NAME and --out DIR (or --check-target DIR)")
    from drifter.pilot import PRESETS, make_pilot

    pilot = make_pilot(args.controller, load_params(args), **PRESETS[args.pilot])  # "default": {}
    out = embedded.export_pilot(pilot, args.out, args.precision)
    files = sorted(path.name for path in out.iterdir())
    print(f"wrote the {args.controller} pilot ({args.pilot}, {args.precision}) to {out}: {', '.join(files)}")
    return 0


def _check(directory: Path, duration: float | None, seed: int) -> int:
    from drifter.embedded.check import check

    report = check(directory, duration=duration, seed=seed)
    print(report)
    return 0
