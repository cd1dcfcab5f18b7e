"""Pump and valve rates from the runs in which each device moved the actuator.

Pump rate ``k_p`` [unit/s]
    While the pump runs ``du/dt = -k_p``: common slope of ``u(t)`` over the full-rate
    pump runs (one intercept per run).
Valve ``k_pq`` and offset ``dp0``
    While the valve is open ``du/dt = f(d)`` (:func:`drifter.physics.valve_rate`):
    nonlinear least squares on the interval rates of the full-rate valve runs, started
    by a variable-projection scan over ``dp0``; when flow-sensor noise dominates (rates
    anticorrelated) on the integrated form ``u(t) = c_run + int f(d) dt`` instead. (The
    straight-line fit of squared rates against depth is biased by flow-sensor noise,
    whose variance adds to every squared rate.) ``k_dp`` comes from the base
    parameters: the data fix only ``k_pq^2 k_dp`` and ``k_pq^2 dp0``. Separating
    ``k_pq`` from ``dp0`` needs valve runs over at least ``min_span`` m of depth;
    otherwise ``dp0`` is kept from the base and ``k_pq`` is fitted alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from drifter.identify.identifiability import Z95, Determination, _corr, _sym_ci, determine
from drifter.identify.modes import _full_rate, _Stretch, _stretches
from drifter.logs import DrifterLog
from drifter.physics import valve_pressure, valve_rate

__all__ = ["RateFit", "ValveFit", "fit_pump", "fit_valve"]


@dataclass
class RateFit:
    """A fitted rate with its 95 % interval, residual RMS [unit], sample count, what the
    logs determine of it and the number of runs rejected as partial."""

    value: float
    ci: tuple[float, float]
    rms: float
    n: int
    determination: Determination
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
    found = determine(("k_p",), np.array([[k_p * k_p * sxx]]), s2)  # d resid / d ln k_p
    return RateFit(k_p, (k_p - half, k_p + half), math.sqrt(float(resid @ resid) / tcat.size),
                   int(tcat.size), found, len(stretches) - len(used),
                   sum(s.t.size for s in stretches) - int(tcat.size))


# -- valve ---------------------------------------------------------------------------------


@dataclass
class ValveFit:
    """Fitted valve ``k_pq`` [unit/s/sqrt(MPa)] and ``dp0`` [MPa] with 95 % intervals,
    RMS residual of the interval rates [unit/s], the number of samples used and what
    the logs determine (``dp0_reason``: why ``dp0`` was kept from the base, if it was)."""

    k_pq: float
    dp0: float
    ci: dict[str, tuple[float, float]]
    rms: float
    n: int
    depth_span: float
    dp0_fitted: bool
    correlation: float
    determination: Determination
    dp0_reason: str = ""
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
    return np.array([max(float(np.mean(valve_rate(s.d, 1.0, k_dp, dp0))), 1e-9)
                     for s in stretches])


def _fit_valve_runs(used: list[_Stretch], k_dp: float, dp0_base: float,
                    min_span: float) -> ValveFit:
    """``k_pq`` and ``dp0`` if the runs span ``min_span`` m of depth and the fit determines
    both (:func:`~drifter.identify.identifiability.determine`); else ``k_pq`` alone, the
    offset held at ``dp0_base``."""
    span = float(np.ptp(np.concatenate([s.d for s in used])))
    if span < min_span:
        return replace(_solve_valve(used, k_dp, dp0_base, False),
                       dp0_reason=f"valve runs cover only {span:.3g} m of depth (< {min_span:g} m)")
    both = _solve_valve(used, k_dp, dp0_base, True)
    if both.determination.complete:
        return both
    why = "; ".join(f"{n}: {r}" for n, r in both.determination.refused.items())
    return replace(_solve_valve(used, k_dp, dp0_base, False),
                   dp0_reason=f"valve runs over {span:.3g} m of depth do not separate k_pq "
                   f"from dp0 ({why})")


def _solve_valve(used: list[_Stretch], k_dp: float, dp0_base: float, fit_dp0: bool) -> ValveFit:
    """Least squares on the interval rates: ``du/dt = (f(d_k) + f(d_k+1)) / 2``
    (:func:`drifter.physics.valve_rate`, trapezoid over the interval's two depth samples),
    ``dp0`` fitted or held at ``dp0_base``."""
    rate = np.concatenate([np.diff(s.u) / np.diff(s.t) for s in used])
    d_a = np.concatenate([s.d[:-1] for s in used])
    d_b = np.concatenate([s.d[1:] for s in used])
    run = np.concatenate([np.full(s.t.size - 1, j) for j, s in enumerate(used)])
    depths = np.concatenate([s.d for s in used])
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
        # integrated form u = c_run + int f(d) dt then has white residuals, ten times
        # smaller errors and an honest interval.
        sol = least_squares(_integrated_residual(used, k_dp, dp0_base, fit_dp0), sol.x,
                            bounds=(lower, np.inf), x_scale="jac")
        s2 = float(sol.fun @ sol.fun) / max(1, depths.size - len(used) - sol.x.size)
    else:
        # Neighbouring rates share a depth sample, so depth noise correlates them:
        # widen the white-noise variance by the lag-1 factor 1 + 2 rho.
        s2 = float(e @ e) / max(1, e.size - sol.x.size) * max(1.0, 1.0 + 2.0 * rho)
    k_pq = float(sol.x[0])
    dp0 = float(sol.x[1]) if fit_dp0 else dp0_base
    # Relative units: d/d ln k_pq, and dp0 in units of the largest pressure difference
    # the valve ran at (dp0 itself may be near zero or negative).
    scale = np.array([abs(k_pq), valve_pressure(float(depths.max()), k_dp, dp0)][:sol.x.size])
    jac = sol.jac * scale
    found = determine(("k_pq", "dp0")[:sol.x.size], jac.T @ jac, s2)
    cov = found.cov * np.outer(scale, scale)
    ci = {"k_pq": _sym_ci(k_pq, cov[0, 0])}
    corr = math.nan
    if fit_dp0:
        ci["dp0"] = _sym_ci(dp0, cov[1, 1])
        corr = _corr(cov, 0, 1)
    rms = math.sqrt(float(np.mean(residual(sol.x) ** 2)))  # of the rates [unit/s]
    return ValveFit(k_pq, dp0, ci, rms, int(depths.size), float(np.ptp(depths)), fit_dp0, corr,
                    found)


def _integrated_residual(used: list[_Stretch], k_dp: float, dp0_base: float, fit_dp0: bool):
    """Residual of ``u(t) = c_run + int f(d) dt`` over each stretch,
    with every run's offset ``c_run`` eliminated (centred per run: its least-squares
    value for any ``k_pq``, ``dp0``)."""
    def residual(z: np.ndarray) -> np.ndarray:
        dp0 = z[1] if fit_dp0 else dp0_base
        out = []
        for s in used:
            root = valve_rate(s.d, 1.0, k_dp, dp0)
            integral = np.r_[0.0, np.cumsum(0.5 * (root[1:] + root[:-1]) * np.diff(s.t))]
            err = z[0] * integral - s.u
            out.append(err - err.mean())
        return np.concatenate(out)

    return residual


def _valve_shape_rows(d_a: np.ndarray, d_b: np.ndarray, k_dp: float, dp0: float) -> np.ndarray:
    """Mean of ``sqrt(k_dp d + dp0)`` at an interval's two depths (valve rate / k_pq)."""
    return 0.5 * (valve_rate(d_a, 1.0, k_dp, dp0) + valve_rate(d_b, 1.0, k_dp, dp0))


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

