"""What the logs determine: covariances and 95 % intervals of the fits.

Confidence intervals are 95 % intervals from the linearised least-squares covariance
``s^2 (J'J)^+`` (``s^2`` the residual variance); they ignore actuator (input) noise.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MAX_REL_CI", "Z95", "IdentificationWarning"]

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
# Relative 95 % half-width above which an estimate counts as poorly determined.
MAX_REL_CI = 0.10


class IdentificationWarning(UserWarning):
    """The logs do not determine some parameter well (kept from the base, or loose)."""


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


def _log_ci(value: float, sigma_log: float) -> tuple[float, float]:
    """95 % interval of a positive estimate whose logarithm has std ``sigma_log``."""
    half = min(Z95 * sigma_log, 700.0)  # exp overflows beyond ~709: the interval is (0, inf)
    return (value * math.exp(-half), value * math.exp(half))

