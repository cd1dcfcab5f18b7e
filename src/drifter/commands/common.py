"""Pieces every subcommand shares: the help format, ``--params``, ``--set`` options, the reporter."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from drifter.params import DrifterParams

__all__ = ["HelpFormatter", "add_command", "load_params", "needs_extra", "options_file", "output_in",
           "parse_options", "seed"]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help texts show their defaults (an option without one says what happens in its text);
    descriptions keep their line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None:
            return action.help or ""
        return super()._get_help_string(action)


def add_command(subparsers: argparse._SubParsersAction, name: str, help: str,
                description: str | None = None, params: bool = True) -> argparse.ArgumentParser:
    """A subparser with the house help format and, unless ``params=False``, ``--params``.

    ``help`` is plain text: argparse %-formats a subcommand's summary in ``drifter --help``,
    so a literal ``%`` ("95 % intervals") is escaped here rather than by every caller.
    """
    parser = subparsers.add_parser(name, help=help.replace("%", "%%"), description=description or help,
                                   formatter_class=HelpFormatter)
    if params:
        parser.add_argument("--params", type=Path, default=None,
                            help="drifter TOML with a [drifter] table (default: the paper's drifter)")
    return parser


def _integer(text: str, least: int, below: str) -> int:
    """``text`` as an integer >= ``least``, or an argparse usage error (``below``: what a
    too-small one is told)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {least}, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{below}, got {value}")
    return value


def seed(text: str) -> int:
    """An argparse ``type`` for a seed: an integer >= 0 (what NumPy's generators take), so a
    bad one is a usage error naming its option."""
    return _integer(text, 0, "must be an integer >= 0")


def count(text: str) -> int:
    """An argparse ``type`` for a count of runs or draws: an integer >= 1."""
    return _integer(text, 1, "must be at least 1")


def output_in(out: Path, name: str) -> Path:
    """``out / name`` for an output whose ``name`` comes from an input (a scenario's name, a
    controller's): refused unless it is one plain file name, so the output stays in ``out``."""
    if Path(name).name != name or name in ("", ".", ".."):
        raise ValueError(f"output name {name!r} is not a plain file name: it would be written outside {out}")
    return out / name


def load_params(args: argparse.Namespace) -> DrifterParams:
    """The drifter of ``--params``, or the paper's."""
    path = getattr(args, "params", None)
    return DrifterParams.from_toml(path) if path else DrifterParams()


@contextlib.contextmanager
def needs_extra(extra: str) -> Iterator[None]:
    """Imports inside need drifter's optional ``extra``: a missing module is a clear error."""
    try:
        yield
    except ModuleNotFoundError as exc:
        raise ValueError(f"this needs drifter's {extra!r} extra (missing module {exc.name!r}): "
                         f"pip install 'drifter[{extra}]'") from None


def options_file(path: Path | None, controller: str) -> dict[str, Any]:
    """The ``[controller]`` table of an options TOML (``{}`` without a file)."""
    if path is None:
        return {}
    from drifter.io import read_toml

    tables = read_toml(path)
    if controller not in tables or not isinstance(tables[controller], dict):
        raise ValueError(f"{path}: no [{controller}] table of options "
                         f"(it has: {', '.join(tables) or 'none'})")
    return tables[controller]


def parse_options(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["mccmpc.R=0.5", "mccmpc.literal=true"]`` -> ``{"mccmpc": {"R": 0.5, "literal": True}}``."""
    options: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        name, dot, option = key.rpartition(".")
        if not (sep and dot and name and option):
            raise ValueError(f"--set expects NAME.KEY=VALUE, got {item!r}")
        options.setdefault(name, {})[option] = _value(item, text)
    return options


def _value(item: str, text: str) -> Any:
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    raise ValueError(f"--set {item!r}: value must be a number or true/false")


def write_tables(out: Path | None, tables: dict[str, list[dict[str, Any]]], prefix: str = "") -> None:
    """Each table as ``out/PREFIXNAME.json`` and ``.csv`` (nothing when ``out`` is None)."""
    from drifter.io import write_json, write_rows_csv

    if out is None:
        return
    for name, rows in tables.items():
        write_json(out / f"{prefix}{name}.json", rows)
        write_rows_csv(out / f"{prefix}{name}.csv", rows)


def endurance_note() -> str:
    """What ``endurance_h`` means, with the battery it assumes."""
    from drifter.energy import EnergyModel

    return (f"endurance_h: the hours a {EnergyModel().battery_wh:g} Wh battery lasts at the hold's actuator "
            "energy (EnergyModel.battery_wh, an assumption: the actuator alone)")
