"""A verdict per claim of the paper, each by a rule stated beside it.

Vocabulary (:data:`VERDICTS`): *reproduced*, *not reproduced*, *contradicted* (our
numbers show the opposite), *not comparable* (our simulation cannot speak to it, with the
reason). Three principles hold for every rule:

(a) a quantitative claim off by more than a factor :data:`OFF_MAX` in either direction is
    never reproduced (the rules' tolerances are tighter: :data:`CLOSE`);
(b) the paper's steady-state magnitudes (RMSE values, fluctuation amplitudes) are not
    comparable with this noise-free simulation (:data:`NOT_COMPARABLE`);
(c) relative claims among controllers are judged on our own numbers, by strict
    comparison: no tie margin.

The claims themselves are in :mod:`~drifter.experiments.reproduce.claims`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["CLOSE", "NOT_COMPARABLE", "OFF_MAX", "VERDICTS", "Evidence", "Verdict", "close"]

VERDICTS = ("reproduced", "not reproduced", "contradicted", "not comparable")
REPRODUCED, NOT_REPRODUCED, CONTRADICTED, NOT_COMPARABLE_VERDICT = VERDICTS

# "Within 25 %": ours / paper in [1 / CLOSE, CLOSE].
CLOSE = 1.25
# Principle (a): no rule reproduces a quantitative claim off by more than this factor.
OFF_MAX = 3.0

NOT_COMPARABLE = (
    "not comparable: this simulation has no measurement noise, no disturbances and exact state "
    "feedback, and the paper does not say what produces its steady-state error; that error is "
    "dominated by effects absent here, so its size cannot be checked against ours"
)


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper, judged on our numbers by ``rule``."""

    claim: str
    verdict: str
    evidence: str
    rule: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")


@dataclass(frozen=True)
class Evidence:
    """Our numbers, as the rules read them.

    Attributes
    ----------
    rows : mapping
        ``(controller, r) ->`` metrics row (:func:`drifter.metrics.summarize` keys plus
        the paper's ``paper_settling_s``, ``paper_rmse_m`` where Table 1 has them).
    limits : mapping
        ``r ->`` limit row (``T_2pct_s``, ``T_5pct_s``, ``T_rest_s``).
    compute : mapping
        Fig. 17 summary: ``mccmpc_median_ms``, ``mccmpc_p99_ms``, ``nlp_median_ms``,
        ``ratio_median``, ``method``.
    duration : float
        Dive length T [s]: a settling time of ``inf`` is "not settled within T".
    """

    rows: Mapping[tuple[str, float], Mapping[str, Any]]
    limits: Mapping[float, Mapping[str, Any]]
    compute: Mapping[str, Any]
    duration: float

    @classmethod
    def of(cls, rows: Sequence[Mapping[str, Any]], limit_rows: Sequence[Mapping[str, Any]],
           compute: Mapping[str, Any], duration: float) -> Evidence:
        return cls({(row["controller"], float(row["r_m"])): row for row in rows},
                   {float(row["r_m"]): row for row in limit_rows}, compute, duration)

    @property
    def setpoints(self) -> list[float]:
        """Every setpoint run [m]."""
        return sorted({r for _, r in self.rows})

    @property
    def paper_setpoints(self) -> list[float]:
        """The setpoints run that Table 1 has [m]."""
        return [r for r in self.setpoints if "paper_settling_s" in self.rows.get(("mccmpc", r), {})]

    def value(self, name: str, r: float, key: str) -> float:
        return float(self.rows[name, r][key])

    def seconds(self, value: float) -> str:
        """A settling time as text with its unit: ``inf`` is "not settled within T s"."""
        return f"{value:.4g} s" if math.isfinite(value) else f"not settled within {self.duration:g} s"


def close(ours: float, theirs: float) -> bool:
    """``ours`` within a factor :data:`CLOSE` of ``theirs`` (> 0)."""
    return theirs > 0 and math.isfinite(ours) and 1 / CLOSE <= ours / theirs <= CLOSE


def ratio(a: float, b: float) -> float:
    """``a / b`` of two settling times; NaN when neither has settled."""
    if math.isinf(a) and math.isinf(b):
        return math.nan
    return a / b if b > 0 else math.inf


def mm(value_m: float) -> str:
    """A length [m] as millimetres."""
    return f"{value_m * 1e3:.3g} mm"


def depths(values: Sequence[float]) -> str:
    return ", ".join(f"{v:g}" for v in values)
