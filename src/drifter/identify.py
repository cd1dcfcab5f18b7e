"""Identify a drifter's parameters from its logs (paper Sec. IV-A, Fig. 6).

Only the CSV columns ``t``, ``depth`` and ``actuator`` are needed (see
:mod:`drifter.logs`); ``pump``/``valve`` flags, when present, help decide which device
ran where the flow sensor is noisy. Full discussion and measured accuracy:
``docs/identification.md``.

What the logs determine
-----------------------
Which device ran
    Per interval, from the sign of the actuator change beyond the flow-sensor noise or
    resolution (:func:`actuator_noise`, :func:`actuator_quantum`,
    :func:`actuator_modes`). The first and last interval of a run and intervals that
    moved clearly less than a neighbour are left out (the device may start or stop
    inside them), and so are whole runs slower than the device's rate (the upper
    envelope, :func:`_full_rate`): in closed-loop logs the actuator reaches its moving
    target inside most samples.
Pump rate ``k_p`` [unit/s]
    While the pump runs ``du/dt = -k_p``: common slope of ``u(t)`` over the full-rate
    pump runs (one intercept per run).
Valve ``k_pq`` and offset ``dp0``
    While the valve is open ``du/dt = k_pq sqrt(k_dp d + dp0)``: nonlinear least squares
    on the interval rates of the full-rate valve runs, started by a variable-projection
    scan over ``dp0``; when flow-sensor noise dominates (rates anticorrelated) on the
    integrated form ``u(t) = c_run + k_pq int sqrt(k_dp d + dp0) dt`` instead. (The
    straight-line fit of squared rates against depth is biased by flow-sensor noise,
    whose variance adds to every squared rate.) ``k_dp`` comes from the base
    parameters: the data fix only ``k_pq^2 k_dp`` and ``k_pq^2 dp0``. Separating
    ``k_pq`` from ``dp0`` needs valve runs over at least ``min_valve_span`` m of depth;
    otherwise ``dp0`` is kept from the base, ``k_pq`` is fitted alone and a warning
    says so.
Drag ``k`` and buoyancy gain ``k_uF``
    ``m v' = k_uF u - k v|v|`` is homogeneous in ``(m, k, k_uF)``: depth and actuator
    logs fix only ``k_uF/m`` and ``k/m``. **m is always taken from the base
    parameters**; ``k = m (k/m)``, ``k_uF = m (k_uF/m)``. The ratios are fitted by output
    error: the force balance is simulated (RK4) with the measured actuator as input and
    the simulated depth fitted to the measured one by
    :func:`scipy.optimize.least_squares`. Each log is cut into windows (60 s) with their
    own initial depth and velocity, unless a window starts at rest at the surface, so
    that an open-loop simulation of a hovering drifter cannot drift far. Between samples
    the actuator follows a zero-order hold: a device starts at the sample and runs at
    its (identified) rate until it reaches the target. The surface is modelled as in the
    plant (rest at ``d = 0`` while ``k_uF u <= 0``; a rising drifter stops there).

    A level held at terminal velocity shows only ``sqrt(k_uF u / k)``; transients (a
    dive from rest, the pump reversal) separate the two. Warnings: 95 % intervals wider
    than 10 % (inseparable); fewer than two distinct levels held (separation by
    transients alone, quadratic drag law unchecked); a residual well above the depth
    noise (:func:`depth_noise`: the model does not fit).

Confidence intervals are 95 % intervals from the linearised least-squares covariance
``s^2 (J'J)^+`` (``s^2`` the residual variance); they ignore actuator (input) noise.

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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize_scalar
from scipy.sparse import csr_matrix

from drifter.logs import DrifterLog, read_log
from drifter.params import DrifterParams
from drifter.progress import Progress, report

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

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
# Shortest constant-actuator stretch [s] that counts as a level, and the relative
# difference [-] between two levels' magnitudes for them to count as distinct.
MIN_LEVEL_TIME = 20.0
LEVEL_TOL = 0.05
# The drag fit needs the drifter to dive: this many samples deeper than this [m].
MIN_DIVE_SAMPLES = 10
MIN_DIVE_DEPTH = 0.5
# Relative 95 % half-width above which an estimate counts as poorly determined.
MAX_REL_CI = 0.10
# Largest integrator sub-step of the drag fit's RK4 [s] (drag rate 2 (k/m) |v| <~ 1 /s):
# against the exact plant, 1 s steps stay within 0.7 mm of depth up to u = 460 (0.4 mm
# at 0.5 s), far below a pressure sensor's noise, at half the cost.
MAX_SUBSTEP = 1.0
# A time step this many times the median one is a gap: the log is split there (the
# actuator path across it is unknown) and each part gets its own initial state.
GAP_FACTOR = 5.0
# A depth residual above MISFIT_FACTOR x the depth noise + MISFIT_SLACK [m] is a misfit.
MISFIT_FACTOR = 1.5
MISFIT_SLACK = 0.005


class IdentificationWarning(UserWarning):
    """The logs do not determine some parameter well (kept from the base, or loose)."""


# -- actuator modes ------------------------------------------------------------------------


def actuator_quantum(log: DrifterLog) -> float:
    """Resolution [unit] of a quantised flow sensor (e.g. 1 for integer counts), else 0.

    The largest ``q = min|du| / n`` (``n = 1..20``) of which every nonzero actuator
    change is a whole multiple; continuous readings have none.
    """
    du = np.abs(np.diff(log.actuator))
    moved = du[du > 1e-9 * max(1.0, float(np.ptp(log.actuator)))]
    if moved.size < 3:
        return 0.0
    for n in range(1, 21):
        q = float(moved.min()) / n
        steps = moved / q
        if bool(np.all(np.abs(steps - np.round(steps)) < 1e-6 + 1e-12 * steps)):
            return q
    return 0.0


def _mad_noise(log: DrifterLog) -> float:
    t, u = log.t, log.actuator
    if u.size < 3:
        return 0.0
    w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
    e = u[1:-1] - ((1.0 - w) * u[:-2] + w * u[2:])
    return float(1.4826 * np.median(np.abs(e - np.median(e))) / math.sqrt(1.5))


def actuator_noise(log: DrifterLog) -> float:
    """Robust estimate of the actuator (flow sensor) noise [unit std].

    Each sample is compared with the straight line through its two neighbours: exact for
    the piecewise-linear actuator except at the few kinks, so the median absolute
    deviation measures white noise (variance 1.5 sigma^2 at uniform sampling). A
    quantised sensor adds its rounding noise ``q / sqrt(12)``
    (:func:`actuator_quantum`), which the median does not see.
    """
    return max(_mad_noise(log), actuator_quantum(log) / math.sqrt(12.0))


def _change_tol(log: DrifterLog, rel_tol: float = 1e-9) -> float:
    """Smallest actuator change [unit] per interval that counts as the device moving:
    beyond 5 sigma of white noise; any change at all of a quantised sensor."""
    scale = max(1.0, float(np.ptp(log.actuator)))
    return max(rel_tol * scale, 5.0 * math.sqrt(2.0) * _mad_noise(log),
               0.5 * actuator_quantum(log))


def _rate_tol(log: DrifterLog) -> float:
    """Change [unit] by which two whole intervals of one run may differ by noise alone
    (5 sigma of white noise, or 1.5 quanta of a quantised sensor)."""
    return max(5.0 * math.sqrt(2.0) * _mad_noise(log), 1.5 * actuator_quantum(log))


def actuator_modes(log: DrifterLog) -> np.ndarray:
    """Which device ran in each interval: +1 valve, -1 pump, 0 idle.

    From the sign of the actuator change beyond the noise (5 sigma of a difference, see
    :func:`actuator_noise`). Where the log has a ``pump``/``valve`` flag saying a device
    ran, the flag decides unless the actuator clearly moved the other way (then the
    interval counts as idle); flags help when the flow sensor is noisy but are never
    required.

    Returns
    -------
    ndarray of int, shape (N - 1,)
    """
    du = np.diff(log.actuator)
    tol = _change_tol(log)
    mode = np.where(du > tol, 1, np.where(du < -tol, -1, 0))
    for flags, sign in ((log.valve, 1), (log.pump, -1)):
        if flags is not None:
            on = flags[:-1] == 1.0
            mode[on & (sign * du >= -tol)] = sign
            mode[on & (sign * du < -tol)] = 0
    return mode


def actuator_levels(logs: Sequence[DrifterLog], surface_tol: float = 0.1) -> list[float]:
    """Distinct magnitudes [unit] of constant actuator outputs held while submerged.

    A level is a stretch of idle intervals of at least ``MIN_LEVEL_TIME`` s with the
    drifter deeper than ``surface_tol`` m and ``u != 0``; magnitudes within ``LEVEL_TOL``
    (relative) of each other count once. Terminal speed ``~ sqrt(|u|)`` is checked only
    across distinct magnitudes.
    """
    found: list[float] = []
    for log in logs:
        mode = actuator_modes(log)
        idle = (mode == 0) & (log.depth[:-1] > surface_tol) & (log.depth[1:] > surface_tol)
        for _, first, last in _runs(idle.astype(int)):
            if log.t[last + 1] - log.t[first] < MIN_LEVEL_TIME:
                continue
            level = float(np.median(np.abs(log.actuator[first : last + 2])))
            if level > 0 and all(abs(level - f) > LEVEL_TOL * max(level, f) for f in found):
                found.append(level)
    return sorted(found)


def split_at_gaps(log: DrifterLog) -> list[DrifterLog]:
    """Parts of ``log`` between time gaps (steps > ``GAP_FACTOR`` x the median step).

    Parts shorter than 5 samples are dropped. A log without gaps is returned as is.
    """
    dt = np.diff(log.t)
    cuts = np.flatnonzero(dt > GAP_FACTOR * np.median(dt)) + 1
    if cuts.size == 0:
        return [log]
    parts = []
    for j, (lo, hi) in enumerate(zip(np.r_[0, cuts], np.r_[cuts, len(log)], strict=True)):
        if hi - lo >= 5:
            pick = {c: (None if getattr(log, c) is None else getattr(log, c)[lo:hi])
                    for c in ("pump", "valve", "velocity")}
            parts.append(DrifterLog(log.t[lo:hi], log.depth[lo:hi], log.actuator[lo:hi],
                                    name=f"{log.name}#{j + 1}", **pick))
    return parts


def _runs(mode: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of one nonzero mode: ``(sign, first interval, last interval)``."""
    runs = []
    k = 0
    n = mode.size
    while k < n:
        if mode[k] == 0:
            k += 1
            continue
        j = k
        while j + 1 < n and mode[j + 1] == mode[k]:
            j += 1
        runs.append((int(mode[k]), k, j))
        k = j + 1
    return runs


def _partial(log: DrifterLog, mode: np.ndarray, frac: float = 0.9) -> np.ndarray:
    """Intervals of a run that moved clearly less than a neighbour of the same run.

    There the device stopped (reached its target) or started inside the interval, e.g. a
    pump that reached ``u_c`` and was restarted at the next sample. "Clearly": by more
    than ``1 - frac`` of the neighbour's rate and more than the noise allows.
    """
    dt = np.diff(log.t)
    rate = np.abs(np.diff(log.actuator)) / dt
    same_prev = np.r_[False, mode[1:] == mode[:-1]] & (mode != 0)
    same_next = np.r_[mode[:-1] == mode[1:], False] & (mode != 0)
    ref = np.maximum(np.where(same_prev, np.r_[0.0, rate[:-1]], 0.0),
                     np.where(same_next, np.r_[rate[1:], 0.0], 0.0))
    margin = np.maximum((1.0 - frac) * ref, max(_change_tol(log), _rate_tol(log)) / dt)
    return (mode != 0) & (rate < ref - margin)


def _steady_runs(log: DrifterLog, sign: int) -> list[np.ndarray]:
    """Sample indices of each stretch in which the device ``sign`` ran all the time.

    The first and last interval of every run, and any partial interval inside one
    (see :func:`_partial`), are left out: the device may start or stop inside them.
    Every stretch returned has at least one whole interval (two samples).
    """
    mode = actuator_modes(log)
    steady = mode == sign
    steady &= np.r_[False, mode[:-1] == sign] & np.r_[mode[1:] == sign, False]
    steady &= ~_partial(log, mode)
    out = []
    for _, first, last in _runs(steady.astype(int)):
        out.append(np.arange(first, last + 2))  # samples first .. last + 1
    return out


@dataclass
class _Stretch:
    """Samples over which one device ran without a visible stop (see _steady_runs)."""

    t: np.ndarray
    d: np.ndarray
    u: np.ndarray
    noise: float  # actuator noise of its log [unit]

    @property
    def rate(self) -> float:
        """Mean rate of change [unit/s], signed."""
        return float((self.u[-1] - self.u[0]) / (self.t[-1] - self.t[0]))

    @property
    def rate_std(self) -> float:
        """Standard deviation of :attr:`rate` from actuator noise [unit/s]."""
        return math.sqrt(2.0) * self.noise / float(self.t[-1] - self.t[0])


def _stretches(logs: Sequence[DrifterLog], sign: int) -> list[_Stretch]:
    """Steady runs of device ``sign`` that moved the actuator (a valve flagged open that
    passes no oil, ``k_dp d + dp0 <= 0``, tells nothing about its rate)."""
    out = []
    for log in logs:
        noise, tol = actuator_noise(log), _change_tol(log)
        for idx in _steady_runs(log, sign):
            if sign * (log.actuator[idx[-1]] - log.actuator[idx[0]]) > tol:
                out.append(_Stretch(log.t[idx], log.depth[idx], log.actuator[idx], noise))
    return out


def _full_rate(stretches: list[_Stretch], expected: np.ndarray, frac: float) -> list[bool]:
    """Which stretches ran at the full device rate: the upper envelope.

    A device that reaches its target inside every sample (closed-loop logs: the
    controller moves ``u_c`` a little each sample) moves steadily but slower than its
    rate, and no neighbouring interval shows it. The device rate is the fastest
    consistent movement: ``expected`` [unit/s] holds each stretch's rate relative to a
    common coefficient; the reference is the largest ratio less 4 sigma of its noise,
    and a stretch is kept if its ratio plus 4 sigma reaches ``frac`` of it.
    """
    ratio = np.array([abs(s.rate) for s in stretches]) / expected
    spread = np.array([s.rate_std for s in stretches]) / expected
    # 4 sigma below: the largest of many short noisy stretches must not set the bar.
    ref = float(np.max(ratio - 4.0 * spread))
    return list(ratio + 4.0 * spread >= frac * ref)


# -- pump ----------------------------------------------------------------------------------


@dataclass
class RateFit:
    """A fitted rate with its 95 % interval, residual RMS [unit], sample count and the
    number of runs rejected as partial."""

    value: float
    ci: tuple[float, float]
    rms: float
    n: int
    rejected: int = 0  # runs left out as slower than the device rate (partial samples)
    rejected_samples: int = 0  # samples in those runs


def fit_pump(logs: Sequence[DrifterLog]) -> RateFit | None:
    """Pump rate ``k_p`` [unit/s]: common slope of ``u(t)`` over the full-rate pump runs.

    Pump runs that moved clearly slower than the fastest (below 90 %, beyond noise:
    stopped inside every sample, see :func:`_full_rate`) are left out. Returns None
    when the logs hold no pump run of at least 3 intervals.
    """
    stretches = _stretches(logs, -1)
    if not stretches:
        return None
    keep = _full_rate(stretches, np.ones(len(stretches)), 0.9)
    used = [s for s, k in zip(stretches, keep, strict=True) if k]
    tc = [s.t - s.t.mean() for s in used]
    uc = [s.u - s.u.mean() for s in used]
    n_runs = len(tc)
    tcat, ucat = np.concatenate(tc), np.concatenate(uc)
    sxx = float(tcat @ tcat)
    slope = float(tcat @ ucat) / sxx
    resid = ucat - slope * tcat
    dof = max(1, tcat.size - n_runs - 1)
    s2 = float(resid @ resid) / dof
    half = Z95 * math.sqrt(s2 / sxx)
    k_p = -slope
    return RateFit(k_p, (k_p - half, k_p + half), math.sqrt(float(resid @ resid) / tcat.size),
                   int(tcat.size), len(stretches) - len(used),
                   sum(s.t.size for s in stretches) - int(tcat.size))


# -- valve ---------------------------------------------------------------------------------


@dataclass
class ValveFit:
    """Fitted valve ``k_pq`` [unit/s/sqrt(MPa)] and ``dp0`` [MPa] with 95 % intervals,
    RMS residual of the interval rates [unit/s] and the number of samples used."""

    k_pq: float
    dp0: float
    ci: dict[str, tuple[float, float]]
    rms: float
    n: int
    depth_span: float
    dp0_fitted: bool
    correlation: float
    rejected: int = 0  # runs left out as slower than the valve rate (partial samples)
    rejected_samples: int = 0  # samples in those runs


def fit_valve(
    logs: Sequence[DrifterLog],
    k_dp: float,
    dp0_base: float,
    min_span: float = 2.0,
) -> ValveFit | None:
    """Valve coefficient and pressure offset from every valve run.

    Parameters
    ----------
    logs : sequence of DrifterLog
    k_dp : float
        Depth-pressure conversion [MPa/m], known (sea water).
    dp0_base : float
        Offset [MPa] used when the valve runs cover less than ``min_span`` m of depth.
    min_span : float
        Depth range [m] the valve runs must cover to fit ``dp0`` too.

    Returns None when the logs hold no valve run of at least 3 intervals.
    """
    stretches = _stretches(logs, 1)
    if not stretches:
        return None
    # Full-rate valve runs: the upper envelope of the rates relative to sqrt(pressure),
    # first with the base offset (looser, 80 %), then with the fitted one (90 %).
    keep = _full_rate(stretches, _valve_shape(stretches, k_dp, dp0_base), 0.8)
    for _ in range(5):
        used = [s for s, k in zip(stretches, keep, strict=True) if k]
        fit = _fit_valve_runs(used, k_dp, dp0_base, min_span)
        new = _full_rate(stretches, _valve_shape(stretches, k_dp, fit.dp0), 0.9)
        if new == keep:
            break
        keep = new
    fit.rejected = len(stretches) - len(used)
    fit.rejected_samples = sum(s.t.size for s in stretches) - sum(s.t.size for s in used)
    return fit


def _valve_shape(stretches: list[_Stretch], k_dp: float, dp0: float) -> np.ndarray:
    """Mean ``sqrt(k_dp d + dp0)`` over each stretch: its valve rate per unit ``k_pq``."""
    return np.array([max(float(np.mean(np.sqrt(np.maximum(k_dp * s.d + dp0, 0.0)))), 1e-9)
                     for s in stretches])


def _fit_valve_runs(used: list[_Stretch], k_dp: float, dp0_base: float,
                    min_span: float) -> ValveFit:
    """Least squares on the interval rates: ``du/dt = k_pq (sqrt(k_dp d_k + dp0) +
    sqrt(k_dp d_k+1 + dp0)) / 2`` (trapezoid over the interval's two depth samples)."""
    rate = np.concatenate([np.diff(s.u) / np.diff(s.t) for s in used])
    d_a = np.concatenate([s.d[:-1] for s in used])
    d_b = np.concatenate([s.d[1:] for s in used])
    run = np.concatenate([np.full(s.t.size - 1, j) for j, s in enumerate(used)])
    depths = np.concatenate([s.d for s in used])
    span = float(np.ptp(depths))
    fit_dp0 = span >= min_span
    # The valve moved at every sample used, so k_dp d + dp0 > 0 there: dp0 > dp_low.
    dp_low = -k_dp * float(depths.min())
    rows = (rate, d_a, d_b, k_dp)
    dp0_start = _profile_dp0(*rows, dp_low) if fit_dp0 else dp0_base

    def residual(z: np.ndarray) -> np.ndarray:
        dp0 = z[1] if fit_dp0 else dp0_base
        return z[0] * _valve_shape_rows(d_a, d_b, k_dp, dp0) - rate

    k_pq0 = _valve_slope(*rows, dp0_start)
    z0 = np.array([k_pq0, dp0_start] if fit_dp0 else [k_pq0])
    lower = np.array([-np.inf, dp_low] if fit_dp0 else [-np.inf])
    sol = least_squares(residual, z0, bounds=(lower, np.inf), x_scale="jac")
    same_run = run[1:] == run[:-1]
    e = sol.fun
    rho = float(e[1:][same_run] @ e[:-1][same_run]) / max(float(e @ e), 1e-300)
    if rho < -0.2:
        # Differences of a noisy flow sensor are anticorrelated (rho -> -0.5): the
        # integrated form u = c_run + k_pq int sqrt(k_dp d + dp0) dt then has white
        # residuals, ten times smaller errors and an honest interval.
        sol = least_squares(_integrated_residual(used, k_dp, dp0_base, fit_dp0), sol.x,
                            bounds=(lower, np.inf), x_scale="jac")
        cov = _covariance(sol.jac, sol.fun, depths.size - len(used))
    else:
        # Neighbouring rates share a depth sample, so depth noise correlates them:
        # widen the white-noise covariance by the lag-1 factor 1 + 2 rho.
        cov = _covariance(sol.jac, e, e.size) * max(1.0, 1.0 + 2.0 * rho)
    k_pq = float(sol.x[0])
    dp0 = float(sol.x[1]) if fit_dp0 else dp0_base
    ci = {"k_pq": _sym_ci(k_pq, cov[0, 0])}
    corr = math.nan
    if fit_dp0:
        ci["dp0"] = _sym_ci(dp0, cov[1, 1])
        corr = _corr(cov, 0, 1)
    rms = math.sqrt(float(np.mean(residual(sol.x) ** 2)))  # of the rates [unit/s]
    return ValveFit(k_pq, dp0, ci, rms, int(depths.size), span, fit_dp0, corr)


def _integrated_residual(used: list[_Stretch], k_dp: float, dp0_base: float, fit_dp0: bool):
    """Residual of ``u(t) = c_run + k_pq int sqrt(k_dp d + dp0) dt`` over each stretch,
    with every run's offset ``c_run`` eliminated (centred per run: its least-squares
    value for any ``k_pq``, ``dp0``)."""
    def residual(z: np.ndarray) -> np.ndarray:
        dp0 = z[1] if fit_dp0 else dp0_base
        out = []
        for s in used:
            root = np.sqrt(np.maximum(k_dp * s.d + dp0, 0.0))
            integral = np.r_[0.0, np.cumsum(0.5 * (root[1:] + root[:-1]) * np.diff(s.t))]
            err = z[0] * integral - s.u
            out.append(err - err.mean())
        return np.concatenate(out)

    return residual


def _valve_shape_rows(d_a: np.ndarray, d_b: np.ndarray, k_dp: float, dp0: float) -> np.ndarray:
    """Mean of ``sqrt(k_dp d + dp0)`` at an interval's two depths (valve rate / k_pq)."""
    return 0.5 * (np.sqrt(np.maximum(k_dp * d_a + dp0, 0.0))
                  + np.sqrt(np.maximum(k_dp * d_b + dp0, 0.0)))


def _valve_slope(rate: np.ndarray, d_a: np.ndarray, d_b: np.ndarray, k_dp: float,
                 dp0: float) -> float:
    """For a fixed ``dp0``: the least-squares ``k_pq`` (a line through the origin)."""
    x = _valve_shape_rows(d_a, d_b, k_dp, dp0)
    den = float(x @ x)
    return float(x @ rate) / den if den > 0 else 0.0


def _profile_dp0(rate: np.ndarray, d_a: np.ndarray, d_b: np.ndarray, k_dp: float,
                 dp_low: float) -> float:
    """Start value of ``dp0``: minimise the residual over ``dp0`` with ``k_pq``
    eliminated (variable projection), on a log grid of ``dp0 - dp_low``.

    (A straight-line fit of squared rates against depth would be simpler but is biased
    by flow-sensor noise, which adds its variance to every squared rate.)
    """
    def ssr(dp0: float) -> float:
        k_pq = _valve_slope(rate, d_a, d_b, k_dp, dp0)
        return float(np.sum((k_pq * _valve_shape_rows(d_a, d_b, k_dp, dp0) - rate) ** 2))

    excess = np.geomspace(1e-6, 10.0, 57)
    costs = [ssr(dp_low + e) for e in excess]
    j = int(np.argmin(costs))
    lo, hi = excess[max(j - 1, 0)], excess[min(j + 1, excess.size - 1)]
    best = minimize_scalar(lambda e: ssr(dp_low + e), bounds=(lo, hi), method="bounded")
    return dp_low + float(best.x)


# -- drag and buoyancy: output error ----------------------------------------------------------


@dataclass
class _LogGrid:
    """One window of a log prepared for simulation: its K intervals and K + 1 samples.

    The actuator over interval k is ``u0[k] + du[k] * min(theta / phi[k], 1)`` for the
    fraction ``theta`` of the interval: linear when ``phi = 1``, a ramp that stops at
    ``phi`` otherwise (see :func:`_actuator_path`).
    """

    dt: np.ndarray  # (K,) interval lengths [s]
    u0: np.ndarray  # (K,) actuator at the interval start [unit]
    du: np.ndarray  # (K,) actuator change over the interval [unit]
    phi: np.ndarray  # (K,) fraction of the interval the device ran, in (0, 1]
    d_meas: np.ndarray  # (K + 1,)
    free_start: bool  # initial depth and velocity fitted (else at rest at the surface)
    d0: float
    v0: float
    log_index: int

    @property
    def u_max(self) -> float:
        """Largest actuator magnitude in the window [unit]."""
        return float(np.max(np.abs(np.r_[self.u0, self.u0[-1:] + self.du[-1:]])))

    def stages(self, ns: int) -> np.ndarray:
        """Actuator at the start, middle and end of each of ``ns`` RK4 sub-steps per
        interval, shape (K, ns, 3) [unit]."""
        theta = (np.arange(ns)[:, None] + np.array([0.0, 0.5, 1.0])[None, :]).ravel() / ns
        g = np.minimum(theta[None, :] / self.phi[:, None], 1.0)
        return (self.u0[:, None] + self.du[:, None] * g).reshape(-1, ns, 3)


def _actuator_path(log: DrifterLog, rates: DrifterParams) -> np.ndarray:
    """Fraction ``phi`` (K,) of each interval during which the actuator moved.

    The target is held from each sample on (zero-order hold), so a device starts at the
    sample and runs at its rate (``rates.k_p``, or ``rates.valve_rate`` at the mean depth
    of the interval) until it reaches the target, then stands still. An interval that
    moved less than the rate allows ramps for ``phi < 1`` of it and holds after; one that
    moved as much (or more: rate error or noise) is linear (``phi = 1``).
    """
    dt, du = np.diff(log.t), np.diff(log.actuator)
    mode = actuator_modes(log)
    mid = np.maximum(0.5 * (log.depth[1:] + log.depth[:-1]), 0.0)
    valve = rates.k_pq * np.sqrt(np.maximum(rates.k_dp * mid + rates.dp0, 0.0))
    full = np.where(mode == 1, valve, np.where(mode == -1, rates.k_p, 0.0)) * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(full > 0, np.abs(du) / full, 1.0)
    phi = np.where((mode != 0) & (phi < 0.99), phi, 1.0)
    return np.clip(phi, 1e-6, 1.0)


def _prepare(log: DrifterLog, surface_tol: float, rates: DrifterParams, window: float,
             log_index: int = 0) -> list[_LogGrid]:
    """Cut ``log`` into windows of about ``window`` s, each ready for simulation."""
    dt, du, phi = np.diff(log.t), np.diff(log.actuator), _actuator_path(log, rates)
    grids = []
    for lo, hi in _window_bounds(log.t, window):
        # At rest at the surface: floating there (u <= 0), or starting the log there (a
        # log begins with the drifter still). Later, at the surface with u > 0, it may
        # already be leaving (slowly: depth stays < surface_tol for seconds), so those
        # windows get a free start like any other.
        at_rest = log.depth[lo] < surface_tol and (lo == 0 or log.actuator[lo] <= 0.0)
        v0 = 0.0
        if not at_rest:
            if log.velocity is not None and np.isfinite(log.velocity[lo]):
                v0 = float(log.velocity[lo])
            else:
                m = min(6, hi - lo)
                v0 = float(np.polyfit(log.t[lo:lo + m] - log.t[lo], log.depth[lo:lo + m], 1)[0])
        d0 = 0.0 if at_rest else float(max(log.depth[lo], 0.0))
        k = slice(lo, hi - 1)
        grids.append(_LogGrid(dt[k], log.actuator[k], du[k], phi[k], log.depth[lo:hi].copy(),
                              not at_rest, d0, v0, log_index))
    return grids


def _window_bounds(t: np.ndarray, window: float) -> list[tuple[int, int]]:
    """Consecutive sample ranges ``[lo, hi)`` of about ``window`` s (at least 5 samples;
    a short tail joins the window before it)."""
    n = t.size
    if not math.isfinite(window):
        return [(0, n)]
    edges = [0]
    while True:
        nxt = int(np.searchsorted(t, t[edges[-1]] + window))
        nxt = max(nxt, edges[-1] + 5)
        if n - nxt < 5:
            break
        edges.append(nxt)
    return list(zip(edges, edges[1:] + [n], strict=True))


def _substeps(grids: Sequence[_LogGrid], which: np.ndarray, a: np.ndarray, b: np.ndarray,
              v0: np.ndarray) -> int:
    """RK4 sub-steps per interval: at most ``MAX_SUBSTEP`` s, and ``h * lambda <= 1``
    for the drag's rate ``lambda = 2 b |v|``. ``|v|`` never exceeds the larger of
    ``|v0|`` and the terminal speed at the largest ``|u|`` (drag slows anything faster),
    so the bound holds for the whole run: RK4 stays accurate and stable for any
    parameters the optimiser tries."""
    max_dt = max(float(np.max(grids[i].dt)) for i in set(which.tolist()))
    umax = np.array([grids[i].u_max for i in which])
    lam = np.max(np.maximum(2.0 * b * np.abs(v0), 2.0 * np.sqrt(a * b * umax)))
    return int(min(64, max(math.ceil(max_dt / MAX_SUBSTEP - 1e-9),
                           math.ceil(max_dt * lam - 1e-9), 1)))


def _simulate_batch(
    grids: Sequence[_LogGrid],
    which: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    d0: np.ndarray,
    v0: np.ndarray,
) -> list[np.ndarray]:
    """Simulate many (window, parameter) pairs at once; returns each one's depths [m].

    ``which[j]`` is the window index of batch member j, ``a = k_uF/m`` [N/unit/kg],
    ``b = k/m`` [1/m]; ``d0``, ``v0`` initial depth [m] and velocity [m/s]. Fixed-step
    RK4 with the surface as a constraint (``d < 0`` -> ``d = 0, v = 0``). Windows are
    padded to a common length with zero-length steps, so one loop serves all.
    """
    ns = _substeps(grids, which, a, b, v0)
    lengths = np.array([grids[i].dt.size for i in which])
    kmax = int(lengths.max())
    nb = which.size
    h = np.zeros((kmax, nb))
    au = np.zeros((kmax, ns, 3, nb))
    stages = {i: grids[i].stages(ns) for i in set(which.tolist())}
    for j, i in enumerate(which):
        n = lengths[j]
        h[:n, j] = grids[i].dt / ns
        au[:n, :, :, j] = a[j] * stages[i]
    d, v = d0.astype(float).copy(), v0.astype(float).copy()
    out = np.empty((kmax + 1, nb))
    out[0] = d
    for k in range(kmax):
        hk = h[k]
        for s in range(ns):
            a0, a1, a2 = au[k, s]
            k1 = a0 - b * v * np.abs(v)
            v2 = v + 0.5 * hk * k1
            k2 = a1 - b * v2 * np.abs(v2)
            v3 = v + 0.5 * hk * k2
            k3 = a1 - b * v3 * np.abs(v3)
            v4 = v + hk * k3
            k4 = a2 - b * v4 * np.abs(v4)
            d = d + hk / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + hk / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            above = d < 0.0
            d = np.where(above, 0.0, d)
            v = np.where(above, 0.0, v)
        out[k + 1] = d
    return [out[: lengths[j] + 1, j] for j in range(nb)]


class _DragProblem:
    """Output-error least squares in ``z = [ln a, ln b, (d0, v0) per free window]``.

    Each log is cut into windows with their own initial state (unless a window starts
    at rest at the surface): an open-loop simulation of a hovering drifter drifts with
    the smallest model or input error, and windows keep that drift short.
    """

    def __init__(self, logs: Sequence[DrifterLog], surface_tol: float,
                 rates: DrifterParams, window: float) -> None:
        self.n_logs = len(logs)
        self.grids = [g for i, log in enumerate(logs)
                      for g in _prepare(log, surface_tol, rates, window, i)]
        self.free = [i for i, g in enumerate(self.grids) if g.free_start]
        self.n_obs = sum(g.d_meas.size for g in self.grids)
        self.offsets = np.cumsum([0] + [g.d_meas.size for g in self.grids])

    def start(self, a: float, b: float) -> np.ndarray:
        nuis = [x for i in self.free for x in (self.grids[i].d0, self.grids[i].v0)]
        return np.array([math.log(a), math.log(b), *nuis])

    def _unpack(self, z: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
        d0 = np.array([g.d0 for g in self.grids])
        v0 = np.array([g.v0 for g in self.grids])
        for j, i in enumerate(self.free):
            d0[i], v0[i] = z[2 + 2 * j], z[3 + 2 * j]
        return math.exp(z[0]), math.exp(z[1]), d0, v0

    def depths(self, z: np.ndarray) -> list[np.ndarray]:
        """Simulated depth of every window at parameters ``z``."""
        a, b, d0, v0 = self._unpack(z)
        n = len(self.grids)
        which = np.arange(n)
        return _simulate_batch(self.grids, which, np.full(n, a), np.full(n, b), d0, v0)

    def log_depths(self, z: np.ndarray) -> list[np.ndarray]:
        """Simulated depth of every log (its windows joined)."""
        sims = self.depths(z)
        return [np.concatenate([s for s, g in zip(sims, self.grids, strict=True)
                                if g.log_index == i]) for i in range(self.n_logs)]

    def residual(self, z: np.ndarray) -> np.ndarray:
        sims = self.depths(z)
        return np.concatenate([s - g.d_meas for s, g in zip(sims, self.grids, strict=True)])

    def jacobian(self, z: np.ndarray) -> csr_matrix:
        """Forward differences, all perturbations in one batched simulation; sparse.

        A window's initial state moves only that window's depths, so perturbing every
        window's ``d0`` at once (and then every ``v0``) yields all nuisance columns.
        """
        a, b, d0, v0 = self._unpack(z)
        n = len(self.grids)
        eps = 1e-6
        which = np.tile(np.arange(n), 5)
        aa = np.full(5 * n, a)
        aa[n:2 * n] *= math.exp(eps)
        bb = np.full(5 * n, b)
        bb[2 * n:3 * n] *= math.exp(eps)
        dd = np.concatenate([d0, d0, d0, d0 + eps, d0])
        vv = np.concatenate([v0, v0, v0, v0, v0 + eps])
        sims = _simulate_batch(self.grids, which, aa, bb, dd, vv)
        base = np.concatenate(sims[:n])
        rows, cols, vals = [], [], []
        for col in (0, 1):
            column = (np.concatenate(sims[(col + 1) * n:(col + 2) * n]) - base) / eps
            rows.append(np.arange(self.n_obs))
            cols.append(np.full(self.n_obs, col))
            vals.append(column)
        for j, i in enumerate(self.free):
            lo, hi = self.offsets[i], self.offsets[i + 1]
            for col, k in ((2 + 2 * j, 3), (3 + 2 * j, 4)):
                rows.append(np.arange(lo, hi))
                cols.append(np.full(hi - lo, col))
                vals.append((sims[k * n + i] - base[lo:hi]) / eps)
        return csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(self.n_obs, z.size))

    def global_covariance(self, z: np.ndarray, resid: np.ndarray) -> np.ndarray:
        """Covariance of ``(ln a, ln b)``: ``s^2`` times the top-left block of
        ``(J'J)^+``, by the Schur complement over the windows' 2 x 2 nuisance blocks."""
        jac = self.jacobian(z).tocsc()
        g = jac[:, :2].toarray()
        info = g.T @ g
        for j, i in enumerate(self.free):
            lo, hi = self.offsets[i], self.offsets[i + 1]
            nj = jac[lo:hi, 2 + 2 * j:4 + 2 * j].toarray()
            cross = g[lo:hi].T @ nj
            info -= cross @ np.linalg.pinv(nj.T @ nj) @ cross.T
        s2 = float(resid @ resid) / max(1, self.n_obs - z.size)
        return s2 * np.linalg.pinv(info)

    def grid_start(self, a: float, b: float, factor: float = 4.0, n: int = 7) -> tuple[float, float]:
        """Best ``(a, b)`` on a log-spaced grid around ``(a, b)``, nuisances at their guesses."""
        grid = np.exp(np.linspace(-math.log(factor), math.log(factor), n))
        pairs = [(a * fa, b * fb) for fa in grid for fb in grid]
        nw = len(self.grids)
        which = np.tile(np.arange(nw), len(pairs))
        aa = np.repeat([p[0] for p in pairs], nw)
        bb = np.repeat([p[1] for p in pairs], nw)
        d0 = np.tile([g.d0 for g in self.grids], len(pairs))
        v0 = np.tile([g.v0 for g in self.grids], len(pairs))
        sims = _simulate_batch(self.grids, which, aa, bb, d0, v0)
        costs = np.array([
            sum(float(np.sum((sims[p * nw + i] - g.d_meas) ** 2)) for i, g in enumerate(self.grids))
            for p in range(len(pairs))
        ])
        return pairs[int(np.argmin(np.where(np.isfinite(costs), costs, np.inf)))]


@dataclass
class DragFit:
    """Fitted ``a = k_uF/m`` and ``b = k/m`` with the covariance of ``(ln a, ln b)``."""

    a: float
    b: float
    cov_log: np.ndarray  # (2, 2)
    correlation: float
    rms: float
    rms_per_log: list[float]
    simulated: list[np.ndarray]
    n: int
    cost_evaluations: int
    windows: int


def fit_drag(
    logs: Sequence[DrifterLog],
    base: DrifterParams,
    surface_tol: float = 0.1,
    progress: Progress | None = None,
    rates: DrifterParams | None = None,
    window: float = 60.0,
) -> DragFit:
    """Output-error fit of ``k_uF/m`` and ``k/m`` to the depth records.

    Parameters
    ----------
    logs : sequence of DrifterLog
    base : DrifterParams
        Start values (``base.k_uF / base.m``, ``base.k / base.m``) for a coarse grid
        search (factors 1/4 .. 4) that precedes the least-squares fit.
    surface_tol : float
        A window whose first depth [m] is below this starts at rest at the surface if it
        starts the log or its actuator is <= 0; other windows get their initial depth
        (bounded >= 0) and velocity fitted.
    progress : Progress, optional
        Told of the fit's progress.
    rates : DrifterParams, optional
        Pump and valve rates (``k_p``, ``k_pq``, ``k_dp``, ``dp0``) used to place the
        stop inside a sample where the actuator reached its target (``base`` if None).
    window : float
        Length [s] of the windows each log is cut into, each with its own initial state
        unless it starts at rest at the surface (``inf``: one window per log).
    """
    problem = _DragProblem(logs, surface_tol, rates if rates is not None else base, window)
    report(progress, "drag fit", 0, None)
    a0, b0 = problem.grid_start(base.k_uF / base.m, base.k / base.m)
    z0 = problem.start(a0, b0)
    lower = np.full(z0.size, -np.inf)
    lower[2::2] = 0.0  # initial depths: the drifter is never above the surface
    sol = least_squares(problem.residual, z0, jac=problem.jacobian, bounds=(lower, np.inf),
                        method="trf", x_scale="jac", xtol=1e-8, ftol=1e-6)
    cov = problem.global_covariance(sol.x, sol.fun)
    sims = problem.log_depths(sol.x)
    per_log = [math.sqrt(float(np.mean((s - log.depth) ** 2)))
               for s, log in zip(sims, logs, strict=True)]
    report(progress, "drag fit", int(sol.nfev), int(sol.nfev))
    return DragFit(
        a=math.exp(sol.x[0]),
        b=math.exp(sol.x[1]),
        cov_log=cov,
        correlation=_corr(cov, 0, 1),
        rms=math.sqrt(float(np.mean(sol.fun**2))),
        rms_per_log=per_log,
        simulated=sims,
        n=problem.n_obs,
        cost_evaluations=int(sol.nfev),
        windows=len(problem.grids),
    )


def simulate_depth(
    log: DrifterLog, params: DrifterParams, d0: float | None = None, v0: float | None = None
) -> np.ndarray:
    """Depth [m] at the log's samples, simulated with the log's actuator as input.

    ``d0``/``v0`` default to the log's first depth (0 at the surface) and a velocity
    estimated from its first samples (0 at rest at the surface).
    """
    grid = _prepare(log, 0.1, params, math.inf)[0]
    d = np.array([grid.d0 if d0 is None else d0])
    v = np.array([grid.v0 if v0 is None else v0])
    a, b = np.array([params.k_uF / params.m]), np.array([params.k / params.m])
    return _simulate_batch([grid], np.array([0]), a, b, d, v)[0]


# -- statistics helpers ------------------------------------------------------------------------


def _covariance(jac: np.ndarray, resid: np.ndarray, n_obs: int) -> np.ndarray:
    """``s^2 (J'J)^+`` with ``s^2 = SSR / (n - p)``; pseudo-inverse for flat directions."""
    p = jac.shape[1]
    s2 = float(resid @ resid) / max(1, n_obs - p)
    return s2 * np.linalg.pinv(jac.T @ jac)


def _corr(cov: np.ndarray, i: int, j: int) -> float:
    denom = math.sqrt(max(cov[i, i] * cov[j, j], 0.0))
    return float(cov[i, j] / denom) if denom > 0 else math.nan


def _sym_ci(value: float, var: float) -> tuple[float, float]:
    half = Z95 * math.sqrt(max(var, 0.0))
    return (value - half, value + half)


# -- the whole identification ------------------------------------------------------------------


@dataclass
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    params : DrifterParams
        Base parameters with every identified value replaced.
    ci : dict[str, tuple[float, float]]
        95 % confidence interval of each identified parameter.
    residuals : dict[str, float]
        RMS residuals: ``depth`` [m] overall and ``depth:<log name>`` per log, ``pump``
        [unit] of the pump line fit, ``valve rate`` [unit/s] of the valve fit.
    warnings : list[str]
        What the logs could not determine well (also issued as IdentificationWarning).
    method : dict[str, str]
        How each parameter was obtained.
    logs : list[DrifterLog]
    simulated : list[ndarray]
        Fitted depth of each log [m] (empty if the drag fit was skipped).
    correlation : dict[str, float]
        Correlation of paired estimates (``k,k_uF`` and ``k_pq,dp0``).
    """

    params: DrifterParams
    ci: dict[str, tuple[float, float]]
    residuals: dict[str, float]
    warnings: list[str]
    method: dict[str, str]
    logs: list[DrifterLog] = field(repr=False, default_factory=list)
    simulated: list[np.ndarray] = field(repr=False, default_factory=list)
    correlation: dict[str, float] = field(default_factory=dict)

    def summary(self, base: DrifterParams | None = None) -> str:
        """A plain-text table: estimate, 95 % interval, base value, method."""
        lines = [f"{'param':6s} {'estimate':>12s} {'95% CI':>27s} {'base':>10s}  method"]
        for name in ("m", "k", "k_uF", "k_p", "k_pq", "k_dp", "dp0"):
            value = getattr(self.params, name)
            lo_hi = self.ci.get(name)
            ci = f"[{lo_hi[0]:.5g}, {lo_hi[1]:.5g}]" if lo_hi else "-"
            ref = f"{getattr(base, name):.5g}" if base is not None else ""
            lines.append(f"{name:6s} {value:12.5g} {ci:>27s} {ref:>10s}  {self.method.get(name, '')}")
        units = {"pump": " unit", "valve rate": " unit/s"}
        lines.append("residual RMS: " + ", ".join(
            f"{k} {v:.4g}{units.get(k, ' m')}" for k, v in self.residuals.items()))
        for key, value in self.correlation.items():
            lines.append(f"correlation of estimates {key}: {value:+.4f}")
        lines.extend(f"warning: {w}" for w in self.warnings)
        return "\n".join(lines)

    def plot(self, path: str | Path) -> Path:
        """Measured vs simulated depth with the actuator (left) and the depth residual
        (right) of every log, saved as PNG."""
        import matplotlib.pyplot as plt

        from drifter.report import save_figure

        n = len(self.logs)
        fig, axes = plt.subplots(n, 2, figsize=(12, 2.6 * n + 0.6), squeeze=False,
                                 gridspec_kw={"width_ratios": [2, 1]})
        sims = self.simulated or [None] * n
        for (ax, res), log, sim in zip(axes, self.logs, sims, strict=True):
            ax.plot(log.t, log.depth, ".", ms=2, color="0.4", label="measured depth")
            if sim is not None:
                ax.plot(log.t, sim, "-", lw=1.2, color="C0", label="simulated (identified)")
                res.plot(log.t, 100.0 * (log.depth - sim), ".", ms=2, color="C3")
            res.axhline(0.0, color="k", lw=0.6)
            res.set_ylabel("measured - sim. [cm]")
            ax.invert_yaxis()
            ax.set_ylabel("depth [m]")
            ax.set_title(log.name, fontsize="small")
            twin = ax.twinx()
            twin.plot(log.t, log.actuator, "-", lw=0.8, color="C1")
            twin.set_ylabel("actuator [unit]", color="C1")
            ax.legend(loc="lower left", fontsize="x-small")
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 1].set_xlabel("time [s]")
        fig.tight_layout()
        return save_figure(fig, path, dpi=100)


def depth_noise(logs: Sequence[DrifterLog]) -> float:
    """Robust estimate [m] of the white depth noise pooled over ``logs``: the median
    deviation of each depth from the line through its neighbours (the motion itself
    curves that line by ``a dt^2 / 4``, a few mm in transients and none elsewhere)."""
    dev = []
    for log in logs:
        t, d = log.t, log.depth
        w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
        dev.append(d[1:-1] - ((1.0 - w) * d[:-2] + w * d[2:]))
    e = np.concatenate(dev)
    return float(1.4826 * np.median(np.abs(e - np.median(e))) / math.sqrt(1.5))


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


def _log_ci(value: float, sigma_log: float) -> tuple[float, float]:
    """95 % interval of a positive estimate whose logarithm has std ``sigma_log``."""
    half = min(Z95 * sigma_log, 700.0)  # exp overflows beyond ~709: the interval is (0, inf)
    return (value * math.exp(-half), value * math.exp(half))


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
