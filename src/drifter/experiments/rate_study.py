"""``drifter rate-study``: rate-mpc against the physical limit, its NLP reference and model error.

Functions (each returns plain rows, one dict per line of a table; the reproduce report
calls them):

- :func:`settling_vs_limit`: dives from rest at the surface, settling (2 % and 5 %
  bands), overshoot and steady error of a controller beside the physical limit
  T*(r) (:mod:`drifter.limits`), with per-step compute time.
- :func:`side_by_side`: rate-mpc and rate-nlp on the same dives in one run: settling
  and compute time per step, and the compute ratio.
- :func:`robustness_matrix`: the plant's ``k, k_uF, k_p, k_pq`` each off by ``+-spread``
  (all 16 corners) from the controller's model.
- :func:`ascents` and :func:`profile_run`: upward steps and a multi-step profile, per-step
  settling and overshoot (ascents beside their own limit).

Definitions (those of :mod:`drifter.metrics`): settling = first sample after which
``|d - r| <= band * |r - d0|`` at every later sample; overshoot = largest excursion
beyond ``r`` in the direction of the step, % of ``|r - d0|``. Compute time = wall time of
``controller.step`` per sample (median and 99th percentile), measured on this machine
while it runs, so other load shows up in it (the p99 above all).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from drifter.controllers import make_controller
from drifter.controllers.base import Controller
from drifter.limits import minimum_time
from drifter.metrics import STEADY_WINDOW, overshoot, settling_time, timing_statistics
from drifter.params import DrifterParams, corners
from drifter.progress import Progress, report
from drifter.result import Result
from drifter.runs import RunSpec, execute

__all__ = [
    "PROFILE",
    "TimedController",
    "ascents",
    "profile_run",
    "robustness_matrix",
    "settling_vs_limit",
    "side_by_side",
]

# A staircase of ascents and dives: 1 -> 10 -> 15 -> 1 -> 0 m, dwells 300-500 s.
PROFILE: tuple[tuple[float, float], ...] = ((0.0, 1.0), (300.0, 10.0), (800.0, 15.0),
                                            (1200.0, 1.0), (1700.0, 0.0))
PROFILE_DURATION = 2100.0


class TimedController:
    """Wraps a controller (a :class:`~drifter.controllers.ControllerLike` itself) and records
    the wall time of each ``step`` [s]."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.name = inner.name
        self.params = inner.params
        self.dt = inner.dt
        self.times: list[float] = []

    @property
    def solver_failures(self) -> int:
        return self.inner.solver_failures

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()

    def reset(self) -> None:
        self.inner.reset()
        self.times = []

    def step(self, t: float, x: Any, r: float) -> float:
        t0 = time.perf_counter()
        u_c = self.inner.step(t, x, r)
        self.times.append(time.perf_counter() - t0)
        return u_c


def _dive(name: str, r: float, params: DrifterParams, truth: DrifterParams | None = None,
          duration: float = 300.0, x0: Sequence[float] | None = None,
          options: dict[str, Any] | None = None) -> tuple[Result, np.ndarray]:
    ctrl = TimedController(make_controller(name, params, **(options or {})))
    start = (0.0, 0.0, 0.0) if x0 is None else tuple(x0)
    res = execute(RunSpec(ctrl, r, duration, truth or params, params, x0=start))
    return res, np.asarray(ctrl.times)


def _step_metrics(t: np.ndarray, y: np.ndarray, r: float, y0: float) -> dict[str, float]:
    return {
        "settling_2pct_s": settling_time(t, y, r, 0.02, y0, hold=STEADY_WINDOW),
        "settling_5pct_s": settling_time(t, y, r, 0.05, y0, hold=STEADY_WINDOW),
        "overshoot_pct": overshoot(y, r, y0),
        "final_error_m": float(abs(y[-1] - r)),
    }


def _timing(times: np.ndarray) -> dict[str, float]:
    stats = timing_statistics(times)
    return {"step_median_ms": 1e3 * stats["median_s"], "step_p99_ms": 1e3 * stats["p99_s"]}


def settling_vs_limit(
    setpoints: Sequence[float] = tuple(range(1, 11)),
    params: DrifterParams | None = None,
    controller: str = "rate-mpc",
    duration: float = 300.0,
    options: dict[str, Any] | None = None,
    progress: Progress | None = None,
    timing: bool = True,
) -> list[dict[str, Any]]:
    """Dives from rest at the surface beside the physical limit.

    ``timing=False`` leaves out the compute-time columns (wall-clock, so they differ from
    run to run; everything else is deterministic).

    Returns
    -------
    list of dict
        Per setpoint: ``r_m``, ``T_2pct_s``/``T_5pct_s``/``T_rest_s`` (limits),
        ``settling_2pct_s``, ``settling_5pct_s``, ``margin_2pct_s`` (settling - T*2%),
        ``within_2s`` (margin <= 2 s), ``within_2s_sampled`` (settled by the first sample
        at or after T* + 2 s), ``overshoot_pct``, ``final_error_m``, ``steady_p2p_m``
        (last 50 s), ``switches`` and the per-step compute time.
    """
    p = params or DrifterParams()
    rows = []
    for i, r in enumerate(setpoints):
        res, times = _dive(controller, float(r), p, duration=duration, options=options)
        lim = {k: minimum_time(float(r), b, p).T
               for k, b in (("T_2pct_s", 0.02), ("T_5pct_s", 0.05), ("T_rest_s", None))}
        m = _step_metrics(res.t, res.depth, float(r), 0.0)
        margin = m["settling_2pct_s"] - lim["T_2pct_s"]
        tail = res.depth[res.t >= res.t[-1] - 50.0]
        rows.append({
            "controller": controller, "r_m": float(r), **lim, **m,
            "margin_2pct_s": margin, "within_2s": bool(margin <= 2.0),
            "within_2s_sampled": bool(m["settling_2pct_s"] <= math.ceil(lim["T_2pct_s"] + 2.0)),
            "steady_p2p_m": float(tail.max() - tail.min()),
            "switches": int(np.nansum(res.switches)), **(_timing(times) if timing else {}),
        })
        report(progress, f"{controller} dives", i + 1, len(setpoints))
    return rows


def side_by_side(
    setpoints: Sequence[float] = (3.0, 10.0),
    params: DrifterParams | None = None,
    duration: float = 150.0,
    repeats: int = 3,
    progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """rate-mpc and rate-nlp on the same dives, alternately in one run.

    Each dive is run ``repeats`` times per controller, alternating QP and NLP; the compute
    figures are the best (smallest) median and p99 over the repeats: the machine is shared,
    and the best run is the one least disturbed by other processes. The closed loop is
    deterministic, so the settling figures are those of every repeat.

    Returns
    -------
    list of dict
        Per setpoint: settling and overshoot of both, their compute time per step
        (median, p99) and ``ratio_median`` = NLP median / QP median.
    """
    p = params or DrifterParams()
    rows = []
    for i, r in enumerate(setpoints):
        runs: dict[str, list[tuple[Result, np.ndarray]]] = {"qp": [], "nlp": []}
        for _ in range(max(1, repeats)):
            for tag, name in (("qp", "rate-mpc"), ("nlp", "rate-nlp")):
                runs[tag].append(_dive(name, float(r), p, duration=duration))
        row: dict[str, Any] = {"r_m": float(r), "T_2pct_s": minimum_time(float(r), 0.02, p).T}
        for tag, results in runs.items():
            m = _step_metrics(results[0][0].t, results[0][0].depth, float(r), 0.0)
            row[f"{tag}_settling_2pct_s"] = m["settling_2pct_s"]
            row[f"{tag}_overshoot_pct"] = m["overshoot_pct"]
            stats = [timing_statistics(t) for _, t in results]
            row[f"{tag}_median_ms"] = min(1e3 * s["median_s"] for s in stats)
            row[f"{tag}_p99_ms"] = min(1e3 * s["p99_s"] for s in stats)
        row["ratio_median"] = row["nlp_median_ms"] / row["qp_median_ms"]
        rows.append(row)
        report(progress, "rate-mpc vs rate-nlp", i + 1, len(setpoints))
    return rows


def robustness_matrix(
    setpoints: Sequence[float] = (3.0, 10.0),
    spread: float = 0.2,
    params: DrifterParams | None = None,
    duration: float = 400.0,
    progress: Progress | None = None,
    options: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The plant's ``k, k_uF, k_p, k_pq`` each scaled by ``1 +- spread`` (16 corners).

    The controller (rate-mpc with ``options``) keeps the nominal model ``params``; the
    plant is the scaled one.

    Returns
    -------
    list of dict
        Per setpoint and corner: the four factors, settling (2 %, 5 %), overshoot,
        final error and ``ok`` (settled, overshoot <= 2 %).
    """
    p = params or DrifterParams()
    plants = corners(spread)
    rows = []
    n, i = len(setpoints) * len(plants), 0
    for r in setpoints:
        for factors in plants:
            truth = p.scaled(factors)
            res, _ = _dive("rate-mpc", float(r), p, truth=truth, duration=duration,
                           options=options)
            m = _step_metrics(res.t, res.depth, float(r), 0.0)
            ok = math.isfinite(m["settling_2pct_s"]) and m["overshoot_pct"] <= 2.0
            rows.append({"r_m": float(r), **{f"{k}_factor": f for k, f in factors.items()},
                         **m, "ok": bool(ok)})
            i += 1
            report(progress, "robustness", i, n)
    return rows


def ascents(
    pairs: Sequence[tuple[float, float]] = ((10.0, 1.0), (5.0, 2.0), (15.0, 1.0), (10.0, 0.0)),
    params: DrifterParams | None = None,
    duration: float = 400.0,
    progress: Progress | None = None,
    timing: bool = True,
) -> list[dict[str, Any]]:
    """Upward steps from rest at depth ``d0`` to ``r``, beside their limit (``r > 0``).

    ``timing=False`` leaves out the (run-to-run varying) compute-time columns.

    The limit of a step to the surface is not computed: the physical drifter stops at
    the surface (the plant's inelastic stop), which the limit's "rest at r" does not
    model.
    """
    p = params or DrifterParams()
    rows = []
    for i, (d0, r) in enumerate(pairs):
        res, times = _dive("rate-mpc", float(r), p, duration=duration, x0=[d0, 0.0, 0.0])
        m = _step_metrics(res.t, res.depth, float(r), float(d0))
        t_star = minimum_time(float(r), 0.02, p, d0=float(d0)).T if r > 0 else math.nan
        rows.append({"d0_m": float(d0), "r_m": float(r), "T_2pct_s": t_star, **m,
                     "margin_2pct_s": m["settling_2pct_s"] - t_star,
                     **(_timing(times) if timing else {})})
        report(progress, "ascents", i + 1, len(pairs))
    return rows


def profile_run(
    profile: Sequence[tuple[float, float]] = PROFILE,
    duration: float = PROFILE_DURATION,
    params: DrifterParams | None = None,
    controller: str = "rate-mpc",
) -> tuple[list[dict[str, Any]], Result]:
    """A setpoint profile (``(t_start, depth)`` pairs); metrics per step.

    Returns
    -------
    rows : list of dict
        Per step: ``t_start_s``, ``from_m``, ``to_m``, settling (relative to the step's
        start), overshoot, error at the end of the dwell.
    result : Result
        The whole run.
    """
    p = params or DrifterParams()
    ctrl = TimedController(make_controller(controller, p))
    res = execute(RunSpec(ctrl, list(profile), duration, p, x0=(0.0, 0.0, 0.0)))
    rows = []
    for i, (t0, r) in enumerate(profile):
        t1 = profile[i + 1][0] if i + 1 < len(profile) else duration
        sel = (res.t >= t0) & (res.t <= t1)
        y, t = res.depth[sel], res.t[sel] - t0
        if abs(y[0] - r) < 1e-9:
            continue  # no step (already there)
        m = _step_metrics(t, y, float(r), float(y[0]))
        rows.append({"t_start_s": float(t0), "from_m": float(y[0]), "to_m": float(r), **m})
    return rows, res
