"""From the fits to the identification: estimates, intervals, refusals and warnings.

A parameter the logs do not determine (:mod:`drifter.identify.identifiability`) is
*refused*: kept from the base config, listed with its reason in
:attr:`Identification.unidentified`, marked in the method text and announced by one
warning naming it and the experiment that would determine it (:data:`EXPERIMENTS`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from drifter.identify.drag import BOUND_FACTOR, NAMES, DragFit
from drifter.identify.identifiability import (
    MAX_REL_CI,
    MAX_REL_WIDTH,
    Z95,
    _log_ci,
    combination_name,
)
from drifter.identify.modes import actuator_levels, depth_noise
from drifter.identify.rates import RateFit, ValveFit
from drifter.identify.simulation import MAX_SUBSTEPS
from drifter.logs import DrifterLog
from drifter.params import DrifterParams

__all__ = ["EXPERIMENTS", "IDENTIFIED", "Findings"]

# The parameters identification estimates (m and k_dp always come from the base).
IDENTIFIED = ("k", "k_uF", "k_p", "k_pq", "dp0")
# The experiment that determines each parameter.
EXPERIMENTS = {
    "k": "dives from rest and a pump reversal at several constant actuator levels: "
         "`drifter experiment` (its fig6_uNNN logs)",
    "k_p": "a pump run over several samples, e.g. from 0 to -300 units at the surface: "
           "`drifter experiment` (its flow log)",
    "k_pq": "a valve run over several samples: `drifter experiment` (its flow log)",
    "dp0": "open the valve at two well-separated depths, several metres apart: "
           "`drifter experiment` (its flow log, valve bursts at 8 m and 16 m)",
}
EXPERIMENTS["k_uF"] = EXPERIMENTS["k"]
# A depth residual above MISFIT_FACTOR x the depth noise + MISFIT_SLACK [m] is a misfit.
MISFIT_FACTOR = 1.5
MISFIT_SLACK = 0.005


@dataclass
class Findings:
    """What the fits found, gathered for :class:`~drifter.identify.result.Identification`."""

    base: DrifterParams
    values: dict[str, float] = field(default_factory=dict)
    ci: dict[str, tuple[float, float]] = field(default_factory=dict)
    method: dict[str, str] = field(default_factory=lambda: {
        "m": "from base config (not identifiable: m v' = k_uF u - k v|v| is homogeneous)",
        "k_dp": "from base config (only k_pq^2 k_dp is identifiable)",
    })
    residuals: dict[str, float] = field(default_factory=dict)
    correlation: dict[str, float] = field(default_factory=dict)
    unidentified: dict[str, str] = field(default_factory=dict)
    combinations: dict[str, tuple[float, tuple[float, float]]] = field(default_factory=dict)
    conditioning: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def refuse(self, reasons: dict[str, str], context: str = "") -> None:
        """Keep the parameters named in ``reasons`` from the base, record why (``context``:
        what the logs show instead) and warn, naming the experiment to run."""
        names = [n for n in IDENTIFIED if n in reasons]
        for name in names:
            self.values[name] = getattr(self.base, name)
            self.method[name] = f"REFUSED, from base config: {reasons[name]}"
            self.unidentified[name] = reasons[name] + (f". {context}" if context else "")
        if len(set(reasons.values())) == 1:
            why = reasons[names[0]]
        else:
            why = "; ".join(f"{n}: {reasons[n]}" for n in names)
        kept = ", ".join(f"{n} = {getattr(self.base, n):.5g}" for n in names)
        todo = "; ".join(dict.fromkeys(EXPERIMENTS[n] for n in names))
        self.notes.append(f"{' and '.join(names)} not identified: {why}"
                          + (f". {context}" if context else "")
                          + f". Kept the base value(s) {kept}. To determine "
                          f"{'them' if len(names) > 1 else 'it'}: {todo}")

    def nothing_determined(self) -> bool:
        """No parameter and no combination of parameters was determined."""
        return all(n in self.unidentified for n in IDENTIFIED) and not self.combinations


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


def add_pump(f: Findings, pump: RateFit | None) -> None:
    """The pump rate ``k_p``, or its refusal."""
    if pump is None:
        f.refuse({"k_p": "no pump run of >= 3 intervals in the logs"})
        return
    f.residuals["pump"] = pump.rms
    f.conditioning["pump"] = pump.determination.condition
    if not pump.value > 0:
        f.refuse({"k_p": f"the pump fit gave k_p = {pump.value:.4g} <= 0"})
    elif not pump.determination.complete:
        f.refuse({"k_p": f"pump runs over {pump.n} samples: {pump.determination.refused['k_p']}"})
    else:
        f.values["k_p"], f.ci["k_p"] = pump.value, pump.ci
        f.method["k_p"] = f"slope of actuator over pump runs ({pump.n} samples{_left_out(pump)})"
        f.notes.extend(_mostly_partial("pump", pump))


def add_valve(f: Findings, valve: ValveFit | None) -> None:
    """The valve's ``k_pq`` and ``dp0`` (or ``k_pq`` given the base ``dp0``), or refusals."""
    if valve is None:
        f.refuse(dict.fromkeys(("k_pq", "dp0"), "no valve run of >= 3 intervals in the logs"))
        return
    f.residuals["valve rate"] = valve.rms
    f.conditioning["valve"] = valve.determination.condition
    if not valve.k_pq > 0:
        f.refuse(dict.fromkeys(("k_pq", "dp0"), f"the valve fit gave k_pq = {valve.k_pq:.4g} <= 0"))
        return
    if not valve.determination.complete:
        why = "; ".join(valve.determination.refused.values())
        f.refuse(dict.fromkeys(("k_pq", "dp0"), f"valve runs over {valve.n} samples: {why}"))
        return
    f.values["k_pq"], f.ci["k_pq"] = valve.k_pq, valve.ci["k_pq"]
    f.method["k_pq"] = (f"valve runs, u' = k_pq sqrt(k_dp d + dp0) ({valve.n} samples"
                        f"{_left_out(valve)})")
    f.notes.extend(_mostly_partial("valve", valve))
    if not valve.dp0_fitted:
        f.method["k_pq"] += ", given dp0 from base config"
        f.refuse({"dp0": f"{valve.dp0_reason}: k_pq cannot be separated from the offset dp0; "
                  "k_pq is fitted given the base dp0 (so the valve rates logged are reproduced)"})
        return
    f.values["dp0"], f.ci["dp0"] = valve.dp0, valve.ci["dp0"]
    f.method["dp0"] = f.method["k_pq"]
    f.correlation["k_pq,dp0"] = valve.correlation
    rel = (f.ci["dp0"][1] - f.ci["dp0"][0]) / 2 / max(abs(valve.dp0), 1e-12)
    if rel > MAX_REL_CI:
        f.notes.append(
            f"valve runs cover {valve.depth_span:.3g} m of depth: k_pq and dp0 are "
            f"poorly separated (dp0 95% relative half-width {rel:.1%}); open the "
            "valve at several well-separated depths"
        )


def add_drag(f: Findings, drag: DragFit, logs: Sequence[DrifterLog], surface_tol: float) -> None:
    """``k`` and ``k_uF`` (times the base ``m``), or their refusal and what is determined."""
    m = f.base.m
    f.residuals["depth"] = drag.rms
    for j, (log, rms) in enumerate(zip(logs, drag.rms_per_log, strict=True)):
        key = f"depth:{log.name}"
        f.residuals[key if key not in f.residuals else f"{key}[{j}]"] = rms  # names may repeat
    found = drag.determination
    f.conditioning["drag"] = found.condition
    method = "output-error fit of depth (k/m, k_uF/m), times m from config"
    if drag.bound:
        _bounded_drag(f, drag)
    elif found.complete:
        sa, sb = (math.sqrt(max(found.cov[i, i], 0.0)) for i in (0, 1))
        f.values["k_uF"], f.values["k"] = drag.a * m, drag.b * m
        f.ci["k_uF"], f.ci["k"] = _log_ci(drag.a * m, sa), _log_ci(drag.b * m, sb)
        f.method["k"] = f.method["k_uF"] = method
        f.correlation["k,k_uF"] = drag.correlation
        if max(sa, sb) * Z95 > MAX_REL_CI:
            f.notes.append(
                "the logs separate the drag k from the buoyancy gain k_uF only loosely: 95% "
                f"relative half-widths k {Z95 * sb:.1%}, k_uF {Z95 * sa:.1%} (correlation "
                f"{drag.correlation:+.5f}); log transients (dives from rest, pump reversals), "
                "e.g. `drifter experiment`"
            )
    else:
        _partial_drag(f, drag, method)
    _drag_checks(f, drag, logs, surface_tol)


def _bounded_drag(f: Findings, drag: DragFit) -> None:
    """Refuse ``k`` and ``k_uF`` of a fit that ended at its search bound; at a bound on
    the transients' speed, report the terminal-velocity ratio ``k_uF/k`` if determined,
    its interval widened by the shift the ratio would take were the bound lifted."""
    pulled = drag.pull > Z95 * Z95
    beyond = "the logs ask for " + ("faster" if drag.bound == "fast" else "slower") + " ones still"
    reason = {
        "fast": "the fit ran into its upper bound on the speed of the transients (the smaller "
                f"of a factor {BOUND_FACTOR:g} above the base config's and {MAX_SUBSTEPS} RK4 "
                "sub-steps per sample interval): "
                + (f"{beyond} (the drifter reaches its terminal velocity within a sample, or "
                   "the base config is far from this drifter)" if pulled else
                   "the logs show no transient (the drifter at its terminal velocity throughout)"),
        "slow": "the fit ran into its lower bound on the speed of the transients (a factor "
                f"{BOUND_FACTOR:g} below the base config's): "
                + (f"{beyond} (the base config is far from this drifter)" if pulled else
                   "the logs show no transient (the drifter at its terminal velocity throughout)"),
        "ratio": f"the terminal velocities put k_uF/k beyond its search bound (a factor "
                 f"{BOUND_FACTOR ** 2:g} from the base config's): the base config is far from "
                 "this drifter, or the actuator's unit, sign or zero differ",
    }[drag.bound]
    context = ""
    half = drag.determination.half_width(np.array([1.0, -1.0])) + abs(drag.ratio_shift)
    if drag.bound != "ratio" and half <= MAX_REL_WIDTH:
        value = drag.a / drag.b
        lo, hi = _log_ci(value, half / Z95)
        f.combinations["k_uF/k"] = (value, (lo, hi))
        context = (f"The logs show only terminal velocities sqrt(k_uF u / k); they determine "
                   f"k_uF/k = {value:.5g}, 95% CI [{lo:.5g}, {hi:.5g}]")
    f.refuse(dict.fromkeys(NAMES, reason), context)


def _partial_drag(f: Findings, drag: DragFit, method: str) -> None:
    """Refuse what the drag fit does not determine; estimate or report the rest."""
    found, m = drag.determination, f.base.m
    for j, name in enumerate(NAMES):
        if name not in found.refused:
            value = (drag.a, drag.b)[j] * m
            f.values[name] = value
            f.ci[name] = _log_ci(value, math.sqrt(max(found.cov[j, j], 0.0)))
            f.method[name] = method
    determined = []
    for c in found.directions:
        if np.count_nonzero(c) == 1 and NAMES[int(np.argmax(np.abs(c)))] not in found.refused:
            continue  # a parameter estimated above
        value = float(np.prod(np.array([drag.a * m, drag.b * m]) ** c))
        name = combination_name(NAMES, c)
        lo, hi = _log_ci(value, found.half_width(c) / Z95)
        f.combinations[name] = (value, (lo, hi))
        determined.append(f"{name} = {value:.5g}, 95% CI [{lo:.5g}, {hi:.5g}]")
    context = ""
    if "k_uF/k" in f.combinations:
        context = ("The logs show only terminal velocities sqrt(k_uF u / k), not the transients "
                   "that separate k from k_uF")
    if determined:
        context += ("; they" if context else "The logs") + " determine " + "; ".join(determined)
    f.refuse({n: found.refused[n] for n in NAMES if n in found.refused}, context)


def _drag_checks(f: Findings, drag: DragFit, logs: Sequence[DrifterLog],
                 surface_tol: float) -> None:
    """Warnings on the drag fit: a residual above the depth noise; a single level held
    behind estimates of k and k_uF."""
    floor = depth_noise(logs)
    if drag.rms > MISFIT_FACTOR * floor + MISFIT_SLACK:
        f.notes.append(
            f"the fit leaves {drag.rms:.3g} m RMS of depth unexplained, against a depth "
            f"noise of about {floor:.3g} m (sample-to-sample scatter): the model "
            "m v' = k_uF u - k v|v| does not describe these logs well (check units, the "
            "depth sign, the actuator's sign and zero; see the plot)"
        )
    levels = actuator_levels(logs, surface_tol)
    if len(levels) < 2 and "k" not in f.unidentified:
        f.notes.append(
            f"the submerged logs hold {len(levels)} constant actuator level(s) "
            f"{[round(u, 3) for u in levels]}: k and k_uF are separated by the acceleration "
            "transients alone and the quadratic drag law (terminal speed ~ sqrt(|u|)) is not "
            "checked across levels; log several levels (`drifter experiment` uses five)"
        )
