"""The report's tables: Table 1 in three parts, the settings, beside the paper and the limit.

Lengths are in millimetres; a settling time of ``inf`` reads "not settled within T s".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from drifter.experiments.paper import PAPER_CONTROLLERS
from drifter.experiments.reproduce.config import CONTROLLERS, EXTRA_CONTROLLERS
from drifter.report import format_value, markdown_table
from drifter.tuning.grid import PAPER_MPC_GRID, PAPER_NP_RANGE

__all__ = ["WHY", "rmse_table", "sensed_table", "settings_table", "settling_table", "transient_table"]

# Why a controller runs with other settings than the library defaults.
WHY = {
    "mccmpc": ("the paper's Sec. IV-B procedure (dives only, Np in "
               f"{min(PAPER_NP_RANGE)}..{max(PAPER_NP_RANGE)}) picks these; the defaults are tuned on "
               f"dives and ascents (longer horizon: with Np <= {max(PAPER_NP_RANGE)} an ascent "
               "rises through its setpoint to the surface), docs/controllers.md"),
    "mpc": (f"the best of the paper's grid Np {PAPER_MPC_GRID['Np']}, Nc {PAPER_MPC_GRID['Nc']}, "
            f"R {PAPER_MPC_GRID['R']} on the dives (Sec. IV-C); the defaults are tuned on dives and "
            "ascents, docs/controllers.md"),
    "dobc": ("the design before ascents were judged (omega_c = omega_o / 5); the default "
             "omega_c = omega_o / 10 keeps the ascents from surfacing, docs/controllers.md"),
    "pid": "the paper's Ziegler-Nichols gains (Sec. IV-C), which are the defaults",
    "rate-mpc": "beyond the paper: the library defaults",
}


def seconds(value: float, duration: float) -> str:
    """A settling time [s]; ``inf`` as "not settled within ``duration`` s"."""
    return format_value(value) if math.isfinite(value) else f"not settled within {duration:g} s"


def millimetres(value_m: float) -> str:
    return format_value(value_m * 1e3)


def _by(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, float], Mapping[str, Any]]:
    return {(row["controller"], row["r_m"]): row for row in rows}


def rmse_table(rows: Sequence[Mapping[str, Any]], setpoints: Sequence[float]) -> str:
    """Table 1a: steady-state RMSE [mm], ours beside the paper's."""
    by = _by(rows)
    out = []
    for r in setpoints:
        line: dict[str, Any] = {"r [m]": r}
        for name in CONTROLLERS:
            row = by[name, r]
            line[f"{name}"] = millimetres(row["steady_rmse_m"])
            if name in PAPER_CONTROLLERS:
                line[f"{name} paper"] = millimetres(row["paper_rmse_m"]) if "paper_rmse_m" in row else ""
        out.append(line)
    return markdown_table(out)


def settling_table(rows: Sequence[Mapping[str, Any]], limit_rows: Sequence[Mapping[str, Any]],
                   setpoints: Sequence[float], duration: float) -> str:
    """Table 1b: settling time [s] in the 2 % / 5 % band beside the paper's and the limit T*."""
    by = _by(rows)
    limits = {row["r_m"]: row for row in limit_rows}
    out = []
    for r in setpoints:
        lim = limits[r]
        line: dict[str, Any] = {"r [m]": r, "T* 2 %": lim["T_2pct_s"], "T* 5 %": lim["T_5pct_s"],
                                "T* rest": lim["T_rest_s"]}
        for name in CONTROLLERS:
            row = by[name, r]
            line[f"{name} 2 % / 5 %"] = (f"{seconds(row['settling_2pct_s'], duration)} / "
                                         f"{seconds(row['settling_5pct_s'], duration)}")
            if name in PAPER_CONTROLLERS:
                line[f"{name} paper"] = row.get("paper_settling_s", "")
        for name in EXTRA_CONTROLLERS:
            line[f"{name} 2 % - T* 2 %"] = by[name, r]["settling_2pct_s"] - lim["T_2pct_s"]
        out.append(line)
    return markdown_table(out)


def transient_table(rows: Sequence[Mapping[str, Any]], setpoints: Sequence[float]) -> str:
    """Table 1c: overshoot, steady peak-to-peak, switches, actuator travel, starts, energy per dive."""
    by = _by(rows)
    out = [{"r [m]": r, "controller": name, "overshoot [%]": by[name, r]["overshoot_pct"],
            "steady peak-to-peak [mm]": millimetres(by[name, r]["steady_p2p_m"]),
            "pump/valve reversals": by[name, r]["switches"],
            "actuator travel [unit]": by[name, r]["travel_unit"],
            "starts/h (steady)": by[name, r]["starts_per_h"],
            "energy [J]": by[name, r]["energy_j"]}
           for r in setpoints for name in CONTROLLERS]
    return markdown_table(out)


def settings_table(settings: Mapping[str, Mapping[str, Any]],
                   defaults: Mapping[str, Mapping[str, Any]]) -> str:
    """Every controller's effective settings, what differs from the library default, and why."""
    out = []
    for name, effective in settings.items():
        differs = [f"{k} {format_value(v)} (default {format_value(defaults[name].get(k))})"
                   for k, v in effective.items() if defaults[name].get(k) != v]
        out.append({"controller": name,
                    "settings (every effective option)": ", ".join(
                        f"{k}={format_value(v)}" for k, v in effective.items()),
                    "differs from the library default": "; ".join(differs) or "none",
                    "why": WHY.get(name, "")})
    return markdown_table(out)


def sensed_table(rows: Sequence[Mapping[str, Any]], sensed: Sequence[Mapping[str, Any]],
                 setpoints: Sequence[float], duration: float) -> str:
    """Table 1d: the dives on the sensors' readings beside the noise-free ones."""
    by, noisy = _by(rows), _by(sensed)
    out = []
    for r in setpoints:
        for name in CONTROLLERS:
            a, b = by[name, r], noisy[name, r]
            out.append({"r [m]": r, "controller": name,
                        "2 % settling [s]": seconds(b["settling_2pct_s"], duration),
                        "noise-free": seconds(a["settling_2pct_s"], duration),
                        "steady RMSE [mm]": millimetres(b["steady_rmse_m"]),
                        "noise-free RMSE [mm]": millimetres(a["steady_rmse_m"]),
                        "p95 [mm]": millimetres(b["steady_p95_m"]),
                        "overshoot [%]": b["overshoot_pct"],
                        "starts/h": b["starts_per_h"], "noise-free starts/h": a["starts_per_h"],
                        "energy [J]": b["energy_j"], "surfaced": b["surfaced"]})
    return markdown_table(out)
