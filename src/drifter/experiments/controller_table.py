"""Every controller's dives r = 1..10 m (settling 2 %/5 %, overshoot, steady RMSE, switches),
with the paper's Table 1 numbers beside ours where it has them, and the settings used.

Runs on the exact plant from rest at the surface (:class:`drifter.experiments.dives.DiveProtocol`),
the metrics of :mod:`drifter.metrics`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from drifter.controllers import make_controller
from drifter.experiments.dives import DiveProtocol, dive_table, with_paper
from drifter.params import DrifterParams
from drifter.progress import Progress
from drifter.report import markdown_table
from drifter.tuning.grid import PAPER_PROCEDURE_PICKS

__all__ = ["COLUMNS", "CONTROLLERS", "run_table", "settings_table"]

CONTROLLERS = ("mccmpc", "mpc", "mpc-conservative", "dobc", "pid", "rate-mpc")
COLUMNS = [
    "controller", "r_m", "settling_2pct_s", "settling_5pct_s", "paper_settling_s", "overshoot_pct",
    "steady_rmse_m", "paper_rmse_m", "steady_p2p_m", "switches", "starts_per_h", "energy_j",
]


def run_table(
    controllers: Sequence[str] = CONTROLLERS,
    setpoints: Sequence[float] = tuple(range(1, 11)),
    duration: float = DiveProtocol.duration,
    params: DrifterParams | None = None,
    window: float = DiveProtocol.window,
    options: Mapping[str, Mapping[str, Any]] | None = None,
    paper: bool = False,
    progress: Progress | None = None,
) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """One metrics row per (controller, setpoint) dive, and the effective settings of each controller.

    Parameters
    ----------
    controllers : sequence of str
        Registered controller names.
    setpoints : sequence of float
        Dive depths [m].
    duration : float
        Dive length [s] from rest at the surface.
    params : DrifterParams, optional
        Plant and controller model (paper values by default).
    window : float
        Steady window [s] at the end of each dive for RMSE and peak-to-peak.
    options : mapping, optional
        ``make_controller`` options per controller name (on top of ``paper``'s).
    paper : bool
        Start from the settings the paper's own tuning procedure picks
        (:data:`~drifter.tuning.grid.PAPER_PROCEDURE_PICKS`) instead of the defaults.

    Returns
    -------
    rows : list of dict
        Keys of :func:`drifter.metrics.summarize` plus ``controller``, ``r_m`` and, for the
        paper's controllers, ``paper_settling_s``, ``paper_rmse_m`` and their ratios; sorted
        by setpoint, then in the order of ``controllers``.
    settings : dict
        Controller name -> every option it ran with (defaults included).
    """
    params = params or DrifterParams()
    merged = {name: {**(PAPER_PROCEDURE_PICKS.get(name, {}) if paper else {}),
                     **dict((options or {}).get(name, {}))} for name in controllers}
    unknown = sorted(set(options or {}) - set(controllers))
    if unknown:
        raise ValueError(f"options given for controllers not in the table: {unknown}")
    settings = {name: make_controller(name, params, **merged[name]).settings() for name in controllers}
    protocol = DiveProtocol(duration=duration, window=window)
    rows = with_paper(dive_table(list(controllers), list(setpoints), params, protocol,
                                 options=merged, progress=progress))
    order = list(controllers)
    rows.sort(key=lambda row: (row["r_m"], order.index(row["controller"])))
    return rows, settings


def settings_table(settings: Mapping[str, Mapping[str, Any]]) -> str:
    """The settings as a Markdown table, one row per controller."""
    return markdown_table([{"controller": name, "settings": ", ".join(
        f"{k}={v}" for k, v in opts.items())} for name, opts in settings.items()])
