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
:mod:`~drifter.identify.simulation`
    The force balance driven by a log's actuator: windows, actuator path, batch RK4.
:mod:`~drifter.identify.drag`
    ``k/m`` and ``k_uF/m`` by an output-error fit of the depth (bounded search).
:mod:`~drifter.identify.identifiability`
    The rule deciding what each fit determines (rank, conditioning, interval widths).
:mod:`~drifter.identify.findings`
    From the fits to estimates, intervals, refusals and warnings.
:mod:`~drifter.identify.result`
    :class:`Identification`: estimates, intervals, summary text and plot.

What the logs determine
-----------------------
``m`` never: ``m v' = k_uF u - k v|v|`` is homogeneous in ``(m, k, k_uF)``, so **m is
always taken from the base parameters** and ``k = m (k/m)``, ``k_uF = m (k_uF/m)``.
``k_dp`` never on its own: the valve data fix only ``k_pq^2 k_dp`` and ``k_pq^2 dp0``.
A level held at terminal velocity shows only ``sqrt(k_uF u / k)``; transients (a dive
from rest, the pump reversal) separate the two. A parameter the logs do not determine
(95 % relative half-width above 50 %, or a direction of its fit's information matrix
beyond a condition number of 1e8: :mod:`~drifter.identify.identifiability`) is refused:
kept from the base, listed in :attr:`Identification.unidentified` with its reason, and
warned about with the experiment that would determine it; what the logs do determine
instead (e.g. ``k_uF/k``) is in :attr:`Identification.combinations`. If they determine
nothing at all, :class:`IdentifiabilityError` (a ``ValueError``). Other warnings: 95 %
intervals wider than 10 % (loose); fewer than two distinct levels held (separation by
transients alone, quadratic drag law unchecked); a residual well above the depth noise
(:func:`depth_noise`: the model does not fit).

Deviations from the paper
-------------------------
The paper calibrated ``k_uF`` separately (bladder volume change per unit) and fitted only
``k`` to the Fig. 6 curves; here both come from the depth record, given ``m``. The paper
gives no estimator or uncertainty: those here are ours.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drifter.identify.drag import DragFit, fit_drag
from drifter.identify.findings import Findings, add_drag, add_pump, add_valve
from drifter.identify.identifiability import IdentifiabilityError, IdentificationWarning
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
from drifter.identify.simulation import simulate_depth
from drifter.logs import DrifterLog, read_log
from drifter.params import DrifterParams
from drifter.progress import Progress

__all__ = [
    "DragFit",
    "IdentifiabilityError",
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

    A parameter the logs do not determine is refused: kept from ``base_params``, listed
    in :attr:`Identification.unidentified` and announced by an
    :class:`IdentificationWarning` naming the experiment that would determine it (rule:
    :mod:`drifter.identify.identifiability`).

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

    Raises
    ------
    IdentifiabilityError
        The logs determine no parameter and no combination of parameters.
    LogError
        A log file cannot be read (see :func:`drifter.logs.read_log`).
    """
    base = base_params if base_params is not None else DrifterParams()
    if not window >= 10.0:
        raise ValueError(f"window must be >= 10 s (or inf), got {window!r}")
    logs = [log if isinstance(log, DrifterLog) else read_log(log) for log in logs]
    if not logs:
        raise ValueError("identify needs at least one log")
    found = Findings(base)
    parts = [part for log in logs for part in split_at_gaps(log)]
    if len(parts) != len(logs):
        found.notes.append(f"time gaps (> {GAP_FACTOR:g} x the median step) split the logs into "
                           f"{len(parts)} parts, each with its own initial state")
    logs = parts
    if not logs:
        raise ValueError("identify: no part of the logs has 5 samples between time gaps")
    lo = min(float(log.actuator.min()) for log in logs)
    hi = max(float(log.actuator.max()) for log in logs)
    if lo < base.u_min or hi > base.u_max:
        found.notes.append(f"the logged actuator spans [{lo:.4g}, {hi:.4g}], beyond the "
                           f"configured limits [{base.u_min:.4g}, {base.u_max:.4g}], which are "
                           "kept: set u_min/u_max in --params")
    add_pump(found, fit_pump(logs))
    add_valve(found, fit_valve(logs, base.k_dp, base.dp0, min_span=min_valve_span))
    drag = None
    if sum(int(np.sum(log.depth > MIN_DIVE_DEPTH)) for log in logs) < MIN_DIVE_SAMPLES:
        found.refuse(dict.fromkeys(("k", "k_uF"), f"the drifter never dives in the logs (fewer "
                                   f"than {MIN_DIVE_SAMPLES} samples deeper than "
                                   f"{MIN_DIVE_DEPTH:g} m)"))
    elif all(float(np.ptp(log.depth)) == 0.0 for log in logs):
        # no motion at all: the fit would have no speed to bound its initial states by
        found.refuse(dict.fromkeys(("k", "k_uF"), "the depth is the same at every sample of every "
                                   "log: the drifter never moves"))
    else:
        # The identified rates place the actuator's stops inside samples for the simulation.
        rates = base.replace(**{n: found.values[n] for n in ("k_p", "k_pq", "dp0")})
        drag = fit_drag(logs, base, surface_tol=surface_tol, progress=progress, rates=rates,
                        window=window)
        add_drag(found, drag, logs, surface_tol)
    if found.nothing_determined():
        raise IdentifiabilityError(
            "the logs determine no parameter of the drifter: "
            + "; ".join(f"{n}: {r}" for n, r in found.unidentified.items())
            + ". Log the identification protocol (`drifter experiment` shows it on the "
            "simulated plant): dives from rest at several constant actuator levels with a "
            "pump reversal, a pump run, and valve openings at two well-separated depths"
        )
    for note in found.notes:
        warnings.warn(note, IdentificationWarning, stacklevel=2)
    return Identification(
        base.replace(**found.values), found.ci, found.residuals, found.notes, found.method,
        list(logs), drag.simulated if drag is not None else [], found.correlation,
        unidentified=found.unidentified, combinations=found.combinations,
        conditioning=found.conditioning,
    )
