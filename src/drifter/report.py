"""Tables and figures from results: Markdown tables, figure files, the standard result plot."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from drifter.io import atomic_path

__all__ = ["format_value", "markdown_table", "save_figure", "save_result_plot"]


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
