"""Identify a drifter's parameters from its logs (paper Sec. IV-A, Fig. 6).

Only the CSV columns ``t``, ``depth`` and ``actuator`` are needed (see
:mod:`drifter.logs`); ``pump``/``valve`` flags, when present, help decide which device
ran where the flow sensor is noisy. Full discussion and measured accuracy:
``docs/identification.md``.

Layout
------
:mod:`~drifter.identify.modes`
    Which device ran in each interval (actuator noise, resolution, runs, levels, gaps).
:mod:`~drifter.identify.rates`
    Pump rate ``k_p``; valve coefficient ``k_pq`` and offset ``dp0``.
:mod:`~drifter.identify.drag`
    ``k/m`` and ``k_uF/m`` by an output-error fit of the depth (batch RK4).
:mod:`~drifter.identify.identifiability`
    Covariances and 95 % intervals.
:mod:`~drifter.identify.result`
    :class:`Identification`: estimates, intervals, summary text and plot.

What the logs determine
-----------------------
``m`` never: ``m v' = k_uF u - k v|v|`` is homogeneous in ``(m, k, k_uF)``, so **m is
always taken from the base parameters** and ``k = m (k/m)``, ``k_uF = m (k_uF/m)``.
``k_dp`` never on its own: the valve data fix only ``k_pq^2 k_dp`` and ``k_pq^2 dp0``.
A level held at terminal velocity shows only ``sqrt(k_uF u / k)``; transients (a dive
from rest, the pump reversal) separate the two. Warnings: 95 % intervals wider than
10 % (inseparable); fewer than two distinct levels held (separation by transients
alone, quadratic drag law unchecked); a residual well above the depth noise
(:func:`depth_noise`: the model does not fit).

Deviations from the paper
-------------------------
The paper calibrated ``k_uF`` separately (bladder volume change per unit) and fitted only
``k`` to the Fig. 6 curves; here both come from the depth record, given ``m``. The paper
gives no estimator or uncertainty: those here are ours.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drifter.identify.drag import DragFit, fit_drag, simulate_depth
from drifter.identify.identifiability import MAX_REL_CI, Z95, IdentificationWarning, _log_ci
from drifter.identify.modes import (
    GAP_FACTOR,
    actuator_levels,
    actuator_modes,
    actuator_noise,
    actuator_quantum,
    depth_noise,
    split_at_gaps,
)
from drifter.identify.rates import RateFit, ValveFit, fit_pump, fit_valve
from drifter.identify.result import Identification
from drifter.logs import DrifterLog, read_log
from drifter.params import DrifterParams
from drifter.progress import Progress

__all__ = [
    "DragFit",
    "Identification",
    "IdentificationWarning",
    "RateFit",
    "ValveFit",
    "actuator_levels",
    "actuator_modes",
    "actuator_noise",
    "actuator_quantum",
    "depth_noise",
    "fit_drag",
    "fit_pump",
    "fit_valve",
    "identify",
    "simulate_depth",
    "split_at_gaps",
]

# The drag fit needs the drifter to dive: this many samples deeper than this [m].
MIN_DIVE_SAMPLES = 10
MIN_DIVE_DEPTH = 0.5
# A depth residual above MISFIT_FACTOR x the depth noise + MISFIT_SLACK [m] is a misfit.
MISFIT_FACTOR = 1.5
MISFIT_SLACK = 0.005


def _left_out(fit: RateFit | ValveFit) -> str:
    return f"; {fit.rejected} slower run(s) left out as partial" if fit.rejected else ""


def _mostly_partial(device: str, fit: RateFit | ValveFit) -> list[str]:
    """A warning when the runs left out as slower outnumber the ones used."""
    if fit.rejected_samples <= fit.n:
        return []
    return [f"most {device} samples ({fit.rejected_samples} of {fit.rejected_samples + fit.n}) "
            f"moved slower than the fastest {device} runs and were left out: either the "
            "actuator stopped inside most samples (closed-loop log; the rate then rests on "
            f"{fit.n} samples) or the {device} rate varies (are all logs from one drifter?)"]


def _drag_results(drag: DragFit, logs: Sequence[DrifterLog], base: DrifterParams,
                  surface_tol: float, values: dict, ci: dict, method: dict, residuals: dict,
                  correlation: dict) -> list[str]:
    """Map the fitted ratios to ``k``, ``k_uF`` (times the given m); return warnings."""
    notes = []
    values["k"], values["k_uF"] = drag.b * base.m, drag.a * base.m
    sb, sa = math.sqrt(max(drag.cov_log[1, 1], 0)), math.sqrt(max(drag.cov_log[0, 0], 0))
    ci["k"], ci["k_uF"] = _log_ci(values["k"], sb), _log_ci(values["k_uF"], sa)
    method["k"] = method["k_uF"] = "output-error fit of depth (k/m, k_uF/m), times m from config"
    residuals["depth"] = drag.rms
    for j, (log, rms) in enumerate(zip(logs, drag.rms_per_log, strict=True)):
        key = f"depth:{log.name}"
        residuals[key if key not in residuals else f"{key}[{j}]"] = rms  # names may repeat
    correlation["k,k_uF"] = drag.correlation
    if not max(sa, sb) * Z95 <= MAX_REL_CI:
        notes.append(
            "the logs cannot separate the drag k from the buoyancy gain k_uF: 95% relative "
            f"half-widths k {Z95 * sb:.1%}, k_uF {Z95 * sa:.1%} (correlation "
            f"{drag.correlation:+.5f}). Only the terminal-velocity ratio k_uF/k is "
            "determined; log transients (dives from rest, pump reversals), e.g. "
            "`drifter experiment`."
        )
    floor = depth_noise(logs)
    if drag.rms > MISFIT_FACTOR * floor + MISFIT_SLACK:
        notes.append(
            f"the fit leaves {drag.rms:.3g} m RMS of depth unexplained, against a depth "
            f"noise of about {floor:.3g} m (sample-to-sample scatter): the model "
            "m v' = k_uF u - k v|v| does not describe these logs well (check units, the "
            "depth sign, the actuator's sign and zero; see the plot)"
        )
    levels = actuator_levels(logs, surface_tol)
    if len(levels) < 2:
        notes.append(
            f"the submerged logs hold {len(levels)} constant actuator level(s) "
            f"{[round(u, 3) for u in levels]}: k and k_uF are separated by the acceleration "
            "transients alone and the quadratic drag law (terminal speed ~ sqrt(|u|)) is not "
            "checked across levels; log several levels (`drifter experiment` uses five)"
        )
    return notes


def identify(
    logs: Sequence[DrifterLog | str | Path],
    base_params: DrifterParams | None = None,
    *,
    min_valve_span: float = 2.0,
    surface_tol: float = 0.1,
    window: float = 60.0,
    progress: Progress | None = None,
) -> Identification:
    """Estimate ``k``, ``k_uF``, ``k_p``, ``k_pq`` and ``dp0`` from drifter logs.

    Parameters
    ----------
    logs : sequence of DrifterLog or CSV paths
    base_params : DrifterParams, optional
        Supplies ``m``, ``k_dp``, the actuator limits, start values, and every value the
        logs cannot determine (paper values by default).
    min_valve_span : float
        Depth range [m] valve runs must cover to fit the offset ``dp0``.
    surface_tol, window : float
        See :func:`fit_drag`.
    progress : Progress, optional
        Told of the fit's progress.

    Returns
    -------
    Identification
    """
    base = base_params if base_params is not None else DrifterParams()
    if not window >= 10.0:
        raise ValueError(f"window must be >= 10 s (or inf), got {window!r}")
    logs = [log if isinstance(log, DrifterLog) else read_log(log) for log in logs]
    if not logs:
        raise ValueError("identify needs at least one log")
    notes: list[str] = []
    parts = [part for log in logs for part in split_at_gaps(log)]
    if len(parts) != len(logs):
        notes.append(f"time gaps (> {GAP_FACTOR:g} x the median step) split the logs into "
                     f"{len(parts)} parts, each with its own initial state")
    logs = parts
    if not logs:
        raise ValueError("identify: no part of the logs has 5 samples between time gaps")
    lo = min(float(log.actuator.min()) for log in logs)
    hi = max(float(log.actuator.max()) for log in logs)
    if lo < base.u_min or hi > base.u_max:
        notes.append(f"the logged actuator spans [{lo:.4g}, {hi:.4g}], beyond the configured "
                     f"limits [{base.u_min:.4g}, {base.u_max:.4g}], which are kept: set u_min/"
                     "u_max in --params")
    values: dict[str, float] = {}
    ci: dict[str, tuple[float, float]] = {}
    method = {
        "m": "from base config (not identifiable: m v' = k_uF u - k v|v| is homogeneous)",
        "k_dp": "from base config (only k_pq^2 k_dp is identifiable)",
    }
    residuals: dict[str, float] = {}
    correlation: dict[str, float] = {}

    pump = fit_pump(logs)
    if pump is not None and not pump.value > 0:
        notes.append(f"the pump fit gave k_p = {pump.value:.4g} <= 0; ignored")
        pump = None
    if pump is None:
        values["k_p"] = base.k_p
        method["k_p"] = "from base config: no pump run of >= 3 intervals in the logs"
        notes.append("k_p not identified (no pump run in the logs); kept the base value")
    else:
        values["k_p"], ci["k_p"] = pump.value, pump.ci
        method["k_p"] = f"slope of actuator over pump runs ({pump.n} samples{_left_out(pump)})"
        notes.extend(_mostly_partial("pump", pump))
        residuals["pump"] = pump.rms

    valve = fit_valve(logs, base.k_dp, base.dp0, min_span=min_valve_span)
    if valve is not None and not valve.k_pq > 0:
        notes.append(f"the valve fit gave k_pq = {valve.k_pq:.4g} <= 0; ignored")
        valve = None
    if valve is None:
        values["k_pq"], values["dp0"] = base.k_pq, base.dp0
        method["k_pq"] = method["dp0"] = "from base config: no valve run of >= 3 intervals"
        notes.append("k_pq and dp0 not identified (no valve run in the logs); kept the base values")
    else:
        values["k_pq"], values["dp0"] = valve.k_pq, valve.dp0
        ci.update(valve.ci)
        residuals["valve rate"] = valve.rms
        method["k_pq"] = (f"valve runs, u' = k_pq sqrt(k_dp d + dp0) ({valve.n} samples"
                          f"{_left_out(valve)})")
        notes.extend(_mostly_partial("valve", valve))
        if valve.dp0_fitted:
            method["dp0"] = method["k_pq"]
            correlation["k_pq,dp0"] = valve.correlation
            rel = (ci["dp0"][1] - ci["dp0"][0]) / 2 / max(abs(valve.dp0), 1e-12)
            if rel > MAX_REL_CI:
                notes.append(
                    f"valve runs cover {valve.depth_span:.3g} m of depth: k_pq and dp0 are "
                    f"poorly separated (dp0 95% relative half-width {rel:.1%}); open the "
                    "valve at several well-separated depths"
                )
        else:
            method["dp0"] = "from base config: valve runs at a single depth"
            notes.append(
                f"valve runs cover only {valve.depth_span:.3g} m of depth (< {min_valve_span} m): "
                "k_pq cannot be separated from the offset dp0, which was kept from the base "
                "config; open the valve at >= 2 well-separated depths"
            )
    if sum(int(np.sum(log.depth > MIN_DIVE_DEPTH)) for log in logs) < MIN_DIVE_SAMPLES:
        drag = None
        values["k"], values["k_uF"] = base.k, base.k_uF
        method["k"] = method["k_uF"] = "from base config: the drifter never dives in the logs"
        notes.append(f"k and k_uF not identified (fewer than {MIN_DIVE_SAMPLES} samples deeper "
                     f"than {MIN_DIVE_DEPTH} m); kept the base values")
    else:
        # The identified rates place the actuator's stops inside samples for the simulation.
        rates = base.replace(k_p=values["k_p"], k_pq=values["k_pq"], dp0=values["dp0"])
        drag = fit_drag(logs, base, surface_tol=surface_tol, progress=progress, rates=rates,
                        window=window)
        notes.extend(_drag_results(drag, logs, base, surface_tol, values, ci, method,
                                   residuals, correlation))

    for note in notes:
        warnings.warn(note, IdentificationWarning, stacklevel=2)
    params = base.replace(**values)
    simulated = drag.simulated if drag is not None else []
    return Identification(params, ci, residuals, notes, method, list(logs), simulated,
                          correlation)
