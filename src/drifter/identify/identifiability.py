"""What the logs determine: rank, conditioning and 95 % intervals of each fit.

Every fit (pump, valve, drag) is linearised at its solution. ``J`` is the Jacobian of
its residuals with respect to its parameters in relative units (``d/d ln p``; the valve
offset ``dp0``, which may be near zero, in units of the largest pressure difference
``k_dp d + dp0`` the valve ran at), the drag fit's nuisance initial states eliminated
(Schur complement). ``G = J'J`` has eigenvalues ``lam_i`` and unit eigenvectors
``w_i``; with ``s^2`` the residual variance, the combination ``prod_j p_j^(w_ij)`` of
the parameters has the 95 % relative half-width ``Z95 s / sqrt(lam_i)``.

The rule (:func:`determine`; defaults in brackets)
--------------------------------------------------
Rank and conditioning
    A direction with ``lam_i <= lam_max / MAX_CONDITION`` (1e8, i.e. singular values of
    ``J`` 1e4 apart) carries no information the finite-difference Jacobian can resolve:
    it is *absent* (infinite variance), whatever the residual. ``G = 0`` (e.g. a
    drifter that never moves) has every direction absent.
Width
    A parameter whose marginal 95 % relative half-width exceeds ``MAX_REL_WIDTH`` (0.5),
    or which has a component above ``ROUND_TOL`` (0.05, on exponents scaled to a largest
    of 1) along an absent direction, is *refused*: not estimated, kept from the base
    config, flagged with the reason and the experiment that would determine it. Between
    ``MAX_REL_CI`` (0.10) and ``MAX_REL_WIDTH`` it is estimated with a warning (loose).
What is determined
    When a parameter is refused, the directions within both limits are what the logs do
    determine: their exponents, rounded to whole numbers where within ``ROUND_TOL``
    (e.g. ``k_uF/k`` from terminal velocities), are reported with the fitted value and
    the interval they have with the rest held at its fitted value
    (:meth:`Determination.half_width`).

Confidence intervals are 95 % intervals from the linearised least-squares covariance
``s^2 G^-1`` over the present directions; they ignore actuator (input) noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "MAX_CONDITION",
    "MAX_REL_CI",
    "MAX_REL_WIDTH",
    "ROUND_TOL",
    "Z95",
    "Determination",
    "IdentifiabilityError",
    "IdentificationWarning",
    "combination_name",
    "determine",
]

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
# Relative 95 % half-width above which an estimate counts as loose (estimated, warned).
MAX_REL_CI = 0.10
# Relative 95 % half-width above which a parameter is refused (kept from the base).
MAX_REL_WIDTH = 0.5
# Largest ratio of the largest to a resolvable eigenvalue of J'J.
MAX_CONDITION = 1e8
# Exponents this close to a whole number count as it (naming, absent components).
ROUND_TOL = 0.05


class IdentificationWarning(UserWarning):
    """The logs do not determine some parameter well (kept from the base, or loose)."""


class IdentifiabilityError(ValueError):
    """The logs determine no parameter and no combination of parameters at all."""


@dataclass
class Determination:
    """What one fit's information determines (see the module docstring).

    Attributes
    ----------
    names : tuple of str
        The fit's parameters, in the order of the Jacobian's columns.
    jtj : ndarray, shape (p, p)
        ``J'J`` in relative units (nuisances eliminated).
    s2 : float
        Residual variance.
    condition : float
        ``lam_max / lam_min`` of ``J'J`` (``inf`` if singular, ``nan`` if ``J = 0``).
    half_widths : ndarray, shape (p,)
        Marginal 95 % relative half-widths (``inf`` where an absent direction enters).
    cov : ndarray, shape (p, p)
        Covariance of the relative errors over the present directions.
    refused : dict[str, str]
        Refused parameters and why.
    directions : list of ndarray, shape (p,)
        Exponents of the determined directions (largest magnitude 1, the first nonzero one
        positive, whole numbers where within ``ROUND_TOL``); filled only when something
        is refused.
    """

    names: tuple[str, ...]
    jtj: np.ndarray
    s2: float
    condition: float
    half_widths: np.ndarray
    cov: np.ndarray
    refused: dict[str, str] = field(default_factory=dict)
    directions: list[np.ndarray] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Every parameter determined."""
        return not self.refused

    def half_width(self, exponents: np.ndarray) -> float:
        """95 % relative half-width of ``prod p_j^(c_j)`` with the orthogonal complement of
        ``c`` held at its fitted value: ``Z95 s / sqrt(b'Gb)``, ``b = c / (c'c)``."""
        c = np.asarray(exponents, dtype=float)
        b = c / float(c @ c)
        info = float(b @ self.jtj @ b)
        return Z95 * math.sqrt(self.s2 / info) if info > 0 else math.inf


def _exponents(w: np.ndarray) -> np.ndarray:
    """A direction as exponents: largest magnitude 1, the first nonzero one positive,
    near-whole numbers rounded (``(-0.7, 0.7)`` -> ``(1, -1)``)."""
    c = w / abs(w[int(np.argmax(np.abs(w)))])
    whole = np.round(c)
    c = np.where(np.abs(c - whole) <= ROUND_TOL, whole, c)
    return (c if c[np.flatnonzero(c)[0]] > 0 else -c) + 0.0  # + 0.0: no -0.0


def determine(names: Sequence[str], jtj: np.ndarray, s2: float) -> Determination:
    """Apply the identifiability rule to one fit.

    Parameters
    ----------
    names : sequence of str
        Parameter names, one per column of the relative Jacobian.
    jtj : ndarray, shape (p, p)
        ``J'J`` in relative units (nuisances eliminated).
    s2 : float
        Residual variance.

    Returns
    -------
    Determination
    """
    names = tuple(names)
    jtj = 0.5 * (jtj + jtj.T)
    if not np.all(np.isfinite(jtj)):
        raise ValueError(f"non-finite information matrix for {names}")
    lam, w = np.linalg.eigh(jtj)
    lam_max = float(lam.max())
    present = lam > lam_max / MAX_CONDITION if lam_max > 0 else np.zeros(lam.size, bool)
    condition = (lam_max / float(lam.min()) if lam.min() > 0 else math.inf) if lam_max > 0 \
        else math.nan
    inv = np.where(present, 1.0 / np.where(present, lam, 1.0), 0.0)
    cov = s2 * (w * inv) @ w.T
    touched = np.zeros(len(names), bool)
    for i in np.flatnonzero(~present):
        touched |= np.abs(_exponents(w[:, i])) > 0
    half = np.where(touched, math.inf, Z95 * np.sqrt(np.maximum(np.diag(cov), 0.0)))
    result = Determination(names, jtj, s2, condition, half, cov)
    for j, name in enumerate(names):
        if touched[j]:
            result.refused[name] = "the logs carry no information on it (rank deficient)"
        elif half[j] > MAX_REL_WIDTH:
            result.refused[name] = (f"95% relative half-width {half[j]:.0%} > "
                                    f"{MAX_REL_WIDTH:.0%}")
    if result.refused:
        width = Z95 * np.sqrt(s2 * inv)
        keep = present & (width <= MAX_REL_WIDTH)
        result.directions = [_exponents(w[:, i]) for i in np.flatnonzero(keep)]
    return result


def combination_name(names: Sequence[str], exponents: np.ndarray) -> str:
    """``("k_uF", "k"), (1, -1)`` -> ``"k_uF/k"``; other exponents as ``"a^0.8 b^-1"``."""
    terms = [(n, float(e)) for n, e in zip(names, exponents, strict=True) if e != 0.0]
    if len(terms) == 2 and terms[0][1] == 1.0 and terms[1][1] == -1.0:
        return f"{terms[0][0]}/{terms[1][0]}"
    return " ".join(n if e == 1.0 else f"{n}^{e:.3g}" for n, e in terms)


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
