"""Tables and figures from results: Markdown tables, figure files, the standard result plot;
docstring text made fit for a terminal."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drifter.io import atomic_path

__all__ = ["format_value", "introduction", "markdown_table", "plain_text", "save_figure", "save_result_plot",
           "save_tradeoff"]

# :role:`target`, :role:`title <target>`, :role:`~a.b.name`; ``literal``; **strong**; *emphasis*
# (a lone * between spaces, as in 2 * 3, is no markup).
_ROLE = re.compile(r":[a-z:]+:`([^`<]*?)\s*(?:<[^`>]*>)?`")
_LITERAL = re.compile(r"``(.+?)``", re.S)
_STRONG = re.compile(r"\*\*(\S(?:.*?\S)?)\*\*", re.S)
_EMPHASIS = re.compile(r"(?<![\w*])\*(\S(?:[^*]*?\S)?)\*(?![\w*])")


def plain_text(rst: str) -> str:
    """reStructuredText markup as a terminal shows it: roles by their text (``~a.b.c`` as
    ``c``), literals, strong and emphasis without their marks."""

    def role(match: re.Match[str]) -> str:
        text = match.group(1)
        return text.rsplit(".", 1)[-1] if text.startswith("~") else text

    text = _ROLE.sub(role, rst)
    text = _LITERAL.sub(r"\1", text)
    text = _STRONG.sub(r"\1", text)
    return _EMPHASIS.sub(r"\1", text)


def introduction(doc: str) -> str:
    """The paragraph after a module docstring's title, as plain text; a paragraph that ends
    with a colon brings the list it announces along (so no sentence is cut)."""
    paragraphs = doc.strip().split("\n\n")
    taken = paragraphs[1:2]
    if not taken:  # a title alone
        return ""
    for paragraph in paragraphs[2:]:
        if not taken[-1].rstrip().endswith(":"):
            break
        taken.append(paragraph)
    return plain_text("\n\n".join(taken))


def format_value(value: Any, digits: int = 4) -> str:
    """A number as a short string (``inf`` stays ``inf``); other values as ``str``."""
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if math.isinf(value) or math.isnan(value):
        return str(value)
    return f"{value:.{digits}g}"


def markdown_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> str:
    """Rows of dicts as a GitHub Markdown table (columns default to the first row's keys)."""
    if not rows:
        return ""
    columns = list(columns or rows[0].keys())
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(format_value(row.get(c, "")) for c in columns) + " |" for row in rows]
    return "\n".join(lines)


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically (never a truncated image) and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or None)
    finally:
        plt.close(fig)
    return path


def save_tradeoff(curves: dict[str, tuple[Sequence[float], Sequence[float]]], path: str | Path,
                  title: str = "") -> Path:
    """p95 error [m] against starts per hour, one curve per water: one image file.

    ``curves`` maps a label to ``(starts_per_h, p95_m)``, points of equal length, joined
    in their order (that of the setting swept); log-log: the trade-off spans decades.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for label, (starts, p95) in curves.items():
        ax.plot(np.asarray(starts, dtype=float), 1e3 * np.asarray(p95, dtype=float), "o-", label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):  # plain numbers at 1-2-3-5 steps: no crowded minor labels
        low, high = axis.get_view_interval()
        steps = [m * 10.0**e for e in range(-3, 6) for m in (1, 2, 3, 5) if low <= m * 10.0**e <= high]
        axis.set_major_locator(FixedLocator(steps))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("starts per hour of hold [1/h]")
    ax.set_ylabel("p95 of |d - r| [mm]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def save_result_plot(result: Any, path: str | Path, title: str = "", until: float | None = None) -> Path:
    """Depth with setpoint, actuator with target, pump/valve duty: one image file.

    ``until`` [s] limits the time axis to ``[0, until]`` (default: the whole run).
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    result.plot(axes)
    axes[0].set_title(title)
    if until is not None:
        axes[-1].set_xlim(0.0, until)
    fig.tight_layout()
    return save_figure(fig, path)


def save_scenario_plot(result: Any, mask: Any, metrics: Mapping[str, Any], path: str | Path, title: str = "",
                       references: Mapping[str, float] | None = None) -> Path:
    """A scenario run: depth, setpoint and p95 band; the error histogram; the actuator; its starts.

    ``mask`` marks the hold samples (bool per sample); ``references`` are half-widths [m]
    of field platforms' bands, drawn as dashed lines on the histogram.
    """
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.asarray(result.t) / 60.0
    depth, r = np.asarray(result.depth), np.asarray(result.setpoint)
    # The metrics are of the pressure depth; under surface waves it differs from the depth.
    measured = np.asarray(result.series.get("pressure_depth", depth))
    band = metrics["p95_m"]
    fig = plt.figure(figsize=(10, 7))
    grid = fig.add_gridspec(2, 3)
    ax_d = fig.add_subplot(grid[0, :2])
    swell = not np.array_equal(measured, depth)
    if swell:
        ax_d.plot(t, depth, color="C1", lw=0.6, alpha=0.7, label="depth below the surface")
    ax_d.plot(t, measured, lw=0.8, label="pressure depth" if swell else "depth")
    ax_d.plot(t, r, "k--", lw=0.8, label="setpoint")
    ax_d.fill_between(t, r - band, r + band, where=mask, color="C2", alpha=0.2,
                      label=f"p95 band +-{band:.3g} m")
    if "water_velocity" in result.series:
        heave = np.asarray(result.series["heave"])
        ax_d.plot(t, r + heave, color="C7", lw=0.6, alpha=0.7, label="passive water parcel")
    ax_d.invert_yaxis()
    ax_d.set_ylabel("depth [m]")
    ax_d.legend(loc="best", fontsize=7)
    ax_d.set_title(title)
    ax_h = fig.add_subplot(grid[0, 2])
    err = (measured - r)[mask]
    ax_h.hist(err, bins=60, color="C0")
    for i, (name, half) in enumerate((references or {}).items()):
        for sign in (-1, 1):
            ax_h.axvline(sign * half, color=f"C{i + 3}", ls="--", lw=0.8, label=name if sign > 0 else None)
    ax_h.set_xlabel("depth error over the hold [m]")
    ax_h.legend(fontsize=7)
    ax_u = fig.add_subplot(grid[1, :2], sharex=ax_d)
    ax_u.plot(t, result.actuator, lw=0.8, label="actuator")
    ax_u.step(t, result.u_c, where="post", lw=0.6, alpha=0.7, label="target")
    ax_u.set_ylabel("actuator [unit]")
    ax_u.set_xlabel("time [min]")
    ax_u.legend(fontsize=7)
    ax_s = fig.add_subplot(grid[1, 2])
    starts = np.nan_to_num(np.asarray(result.starts))
    ax_s.plot(t, np.cumsum(starts), color="C3")
    ax_s.set_xlabel("time [min]")
    ax_s.set_ylabel("pump and valve starts")
    ax_s.set_title(f"{metrics['starts_per_h']:.0f} starts/h over the hold", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
