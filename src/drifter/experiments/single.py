"""One closed-loop run of a named controller, its metrics, and the files ``drifter simulate`` writes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drifter.io import write_json
from drifter.metrics import DEFINITIONS, summarize
from drifter.params import DrifterParams
from drifter.progress import Progress
from drifter.report import save_result_plot
from drifter.result import Result
from drifter.runs import Agent, RunSpec, execute

__all__ = ["single_run", "write_single_run"]


def single_run(
    controller: str,
    setpoint: float,
    duration: float,
    params: DrifterParams | None = None,
    dt: float = 1.0,
    plant: str = "exact",
    window: float = 200.0,
    options: dict[str, Any] | None = None,
    progress: Progress | None = None,
) -> tuple[Result, dict[str, float]]:
    """A dive of ``controller`` from rest at the surface to ``setpoint`` [m], and its metrics."""
    spec = RunSpec(Agent(controller, options or {}), setpoint, duration, params or DrifterParams(),
                   x0=(0.0, 0.0, 0.0), dt=dt, plant=plant)
    result = execute(spec, progress)
    return result, summarize(result, setpoint, window=window)


def write_single_run(result: Result, metrics: dict[str, float], stem: str | Path) -> list[Path]:
    """``stem.csv`` + ``stem.toml`` (the run), ``stem.metrics.json``, ``stem.png``."""
    stem = Path(stem)
    files = result.save(stem)
    files.append(write_json(stem.with_name(stem.name + ".metrics.json"),
                            {"metrics": metrics, "definitions": DEFINITIONS}))
    name = result.meta.get("controller", {}).get("name", "run")
    r = float(result.setpoint[-1])
    files.append(save_result_plot(result, stem.with_name(stem.name + ".png"), f"{name}, r = {r:g} m"))
    return files
