"""Writing the report folder: ``report.md`` and every number as CSV/JSON/TOML."""

from __future__ import annotations

import math
import platform
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from drifter._version import __version__
from drifter.experiments.reproduce import tables
from drifter.experiments.reproduce.figures import Figure
from drifter.experiments.reproduce.stages import Run
from drifter.experiments.reproduce.verdicts import VERDICTS, Verdict
from drifter.io import atomic_write, tomlable, write_json, write_rows_csv, write_toml
from drifter.metrics import DEFINITIONS
from drifter.tuning.grid import PAPER_PROCEDURE_PICKS

__all__ = ["compute_summary", "write_data", "write_markdown"]

SIMULATION = (
    "**What this simulation leaves out.** It has no measurement noise, no disturbances (no "
    "currents, waves or density changes) and exact state feedback: every controller reads the "
    "true depth, velocity and actuator state at every sample, and the plant is the exact "
    "reference plant (docs/plant.md) with the paper's parameters. Transients (settling, "
    "overshoot) can be compared with the paper; its steady-state magnitudes (RMSE, fluctuation) "
    "cannot, and their verdicts say \"not comparable\". Table 1d alone runs the same dives on "
    "what a drifter measures (noisy depth and actuator readings, no velocity sensor, an "
    "estimator in the loop); the verdicts are judged on the noise-free dives."
)


def compute_summary(compute: dict[str, Any]) -> dict[str, Any]:
    """The Fig. 17 numbers: medians and 99th percentiles [ms], their ratio, the NLP method."""
    summary = {f"{k[:-2]}_ms": 1e3 * v for k, v in compute.items() if k.endswith(("median_s", "p99_s"))}
    return {**summary, "ratio_median": compute["ratio_median"], "method": compute["method"],
            "steps": len(compute["t"])}


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    versions = {"drifter": __version__, "python": platform.python_version(), "machine": platform.platform()}
    for name in ("numpy", "scipy", "matplotlib", "daqp", "casadi"):
        try:
            versions[name] = md.version(name)
        except md.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_data(out: Path, run: Run, verdicts: Sequence[Verdict], wall: float) -> None:
    """``table1.csv/json``, ``limits.csv``, ``compute_time.json``, ``verdicts.json``,
    ``versions.json``, ``options.toml``."""
    write_rows_csv(out / "table1.csv", run.rows)
    write_json(out / "table1.json", {"rows": list(run.rows), "definitions": DEFINITIONS,
                                     "dive_duration_s": run.config.protocol.duration})
    write_rows_csv(out / "limits.csv", run.limits)
    if run.sensed_rows:
        write_rows_csv(out / "table1_sensed.csv", run.sensed_rows)
    write_json(out / "compute_time.json", compute_summary(run.compute))
    write_json(out / "verdicts.json", [asdict(v) for v in verdicts])
    write_json(out / "versions.json", {**_versions(), "wall_time_s": wall})
    write_toml(out / "options.toml", {"drifter": run.params.to_dict(),
                                      "reproduce": tomlable(asdict(run.config)),
                                      "controllers": run.settings})


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _verdict_lines(verdicts: Sequence[Verdict]) -> list[str]:
    counts = Counter(v.verdict for v in verdicts)
    lines = [
        "## Verdicts",
        "",
        "Each claim of the paper, our numbers, and the rule that turns them into the verdict "
        f"({', '.join(VERDICTS)}): " + ", ".join(f"{counts[k]} {k}" for k in VERDICTS) + ".",
        "",
        "| # | claim | verdict | evidence | rule |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {i} | {_cell(v.claim)} | **{v.verdict}** | {_cell(v.evidence)} | {_cell(v.rule)} |"
              for i, v in enumerate(verdicts, start=1)]
    return [*lines, ""]


def _settings_lines(run: Run) -> list[str]:
    pick, ran = run.tuning_pick, PAPER_PROCEDURE_PICKS["mccmpc"]
    same = all(ran.get(k) == v for k, v in pick.items())
    tuning = (f"Rerun for this drifter (Fig. 7), the Sec. IV-B procedure picks "
              f"{', '.join(f'{k} = {v:g}' for k, v in pick.items())}: "
              + ("the MCCMPC setting run here." if same else
                 "not the MCCMPC setting run here, which is the pick for the paper's drifter "
                 "(the settings are not retuned for other parameters)."))
    return [
        "## Settings",
        "",
        "The paper's controllers run with the settings the paper's own procedures pick (`drifter tune "
        "... --paper`), not with drifter's library defaults; rate-mpc (beyond the paper) with its "
        "defaults. Every effective option, as `settings()` reports it:",
        "",
        tables.settings_table(run.settings, run.defaults),
        "",
        tuning,
        "",
    ]


def _protocol_lines(run: Run, wall: float) -> list[str]:
    p = run.config.protocol
    unsettled = [f"{row['controller']} at r = {row['r_m']:g} m ({band})" for row in run.rows
                 for key, band in (("settling_2pct_s", "2 %"), ("settling_5pct_s", "5 %"))
                 if math.isinf(row[key])]
    return [
        f"Made by `drifter reproduce` (drifter {__version__}) in {wall:.1f} s wall time. Dives from rest "
        f"at the surface, {p.duration:g} s at dt = {p.dt:g} s on the `{p.plant}` plant, the same length "
        "for every controller so that the steady windows match. "
        + (f"Not settled within {p.duration:g} s: {', '.join(unsettled)}." if unsettled
           else f"Every dive settled within {p.duration:g} s in both bands."),
        "Every number here is also in `table1.csv`/`.json`, `table1_sensed.csv`, `limits.csv`, "
        "`compute_time.json`, "
        "`verdicts.json`; the parameters and options in `options.toml`, the versions in `versions.json`.",
        "",
    ]


def _definition_lines(run: Run) -> list[str]:
    w = run.config.protocol.window
    return [
        "## Metric definitions",
        "",
        *[f"- **{k}**: {v}" for k, v in DEFINITIONS.items()],
        f"- steady window W = hold time H = {w:g} s (the last {w:g} s of each dive).",
        "- T*: minimum time under the actuator's rate limits (`drifter limits`): to enter and stay in "
        "the 2 % / 5 % band, and to come to rest at r.",
        "",
    ]


def _table_lines(run: Run) -> list[str]:
    setpoints, duration = run.config.setpoints, run.config.protocol.duration
    c = compute_summary(run.compute)
    return [
        "## Table 1a: steady-state RMSE [mm], ours beside the paper's (not comparable: see the top)",
        "",
        tables.rmse_table(run.rows, setpoints),
        "",
        "## Table 1b: settling time [s], 2 % / 5 % band, beside the paper's and the physical limit T*",
        "",
        tables.settling_table(run.rows, run.limits, setpoints, duration),
        "",
        "## Table 1c: overshoot, steady peak-to-peak, reversals, actuator travel, starts per hour, energy",
        "",
        tables.transient_table(run.rows, setpoints),
        "",
        *_sensed_lines(run),
        "## Compute time per step (Fig. 17)",
        "",
        f"MCCMPC (three QPs): median {c['mccmpc_median_ms']:.3g} ms, p99 {c['mccmpc_p99_ms']:.3g} ms; "
        f"generic NLP ({c['method']}): median {c['nlp_median_ms']:.3g} ms; ratio {c['ratio_median']:.3g}x, "
        f"measured on the same {c['steps']} states of one MCCMPC dive to 10 m, alone on the machine.",
        "",
    ]


def _sensed_lines(run: Run) -> list[str]:
    if not run.sensed_rows:
        return []
    return [
        "## Table 1d: the same dives on what a drifter measures",
        "",
        "Each controller, with the settings above, in drifter's pilot (`make_pilot(..., "
        "estimator=\"ekf\", hold=False)`) on the default sensors (1 cm depth noise, 2 mm "
        "resolution, 0.5 unit flow-sensor noise; no velocity sensor; seed 0), beside the "
        "noise-free dives. The pilot's hold, which cuts the starts, is studied in "
        "`drifter sensing-study` (docs/sensing.md).",
        "",
        tables.sensed_table(run.rows, run.sensed_rows, run.config.setpoints, run.config.protocol.duration),
        "",
    ]


def _relative(path: Path, out: Path) -> str:
    return path.relative_to(out).as_posix()


def _figure_lines(out: Path, figures: Sequence[Figure]) -> list[str]:
    lines = ["## Figures", ""]
    for figure in figures:
        lines += [f"### {figure.title}", "", f"![{figure.title}]({_relative(figure.image, out)})", ""]
        notes = [figure.caption] if figure.caption else []
        if figure.data:
            notes.append("data: " + ", ".join(f"[{p.name}]({_relative(p, out)})" for p in figure.data))
        if notes:
            lines += ["; ".join(notes) + ".", ""]
    return lines


def write_markdown(out: Path, run: Run, verdicts: Sequence[Verdict], figures: Sequence[Figure],
                   wall: float) -> Path:
    """``report.md``: the caveats, the verdicts, the settings, the tables, the figures."""
    omissions = run.config.omissions()
    lines = ["# drifter reproduce: the paper's validation (Sec. IV)", "", SIMULATION, ""]
    if omissions:
        lines += ["**Reduced run.** This report leaves out " + "; ".join(omissions)
                  + ". The full run (`drifter reproduce` without `--quick`) has them.", ""]
    lines += _protocol_lines(run, wall)
    lines += _verdict_lines(verdicts)
    lines += _settings_lines(run)
    lines += _definition_lines(run)
    lines += _table_lines(run)
    lines += _figure_lines(out, figures)
    return atomic_write(out / "report.md", "\n".join(lines))
