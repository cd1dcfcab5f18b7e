"""The ``drifter`` command's subcommands: one thin module each, no logic of their own.

Each module has ``register(subparsers)``, which adds its subparser with ``func(args) -> int``.
Only these modules parse arguments and print; the library returns values and reports
progress through the callback of :mod:`drifter.progress`.
"""

# In the order ``drifter --help`` lists them.
COMMANDS = (
    "reproduce",
    "simulate",
    "table",
    "tune",
    "limits",
    "rate_study",
    "sensing_study",
    "scenario",
    "scenarios",
    "figures_model",
    "experiment",
    "identify",
    "run",
    "export_c",
    "sim_server",
    "fault_table",
    "campaign",
    "campaign_report",
)
