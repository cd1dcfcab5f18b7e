"""Every claim of the paper that ``drifter reproduce`` judges, in report order."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from drifter.experiments.reproduce.claims_settling import SETTLING_CLAIMS
from drifter.experiments.reproduce.claims_steady import STEADY_CLAIMS
from drifter.experiments.reproduce.verdicts import Evidence, Verdict

__all__ = ["CLAIMS", "judge"]

CLAIMS = (*SETTLING_CLAIMS, *STEADY_CLAIMS)


def judge(rows: Sequence[Mapping[str, Any]], limit_rows: Sequence[Mapping[str, Any]],
          compute: Mapping[str, Any], duration: float) -> list[Verdict]:
    """A verdict per claim on our metrics rows, limits and compute times (``duration``: dive length [s])."""
    evidence = Evidence.of(rows, limit_rows, compute, duration)
    return [claim(evidence) for claim in CLAIMS]
