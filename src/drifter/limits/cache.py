"""The file cache of the physical limits: one JSON file per limit."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from drifter.limits.direct import SETTINGS
from drifter.params import DrifterParams

__all__ = ["FORMAT", "cache_dir", "cache_key"]

# Bump when the formulation, the discretisation or a solver changes: invalidates the file
# cache (3: exact-gradient shooting, whose SLSQP stops at slightly different points;
# 4: the direct solve uses the plant's valve law, dp0 < 0 no longer clamped at 0).
FORMAT = 4


def cache_dir() -> Path:
    """``$DRIFTER_CACHE_DIR/limits``, or ``~/.cache/drifter/limits`` if that is not set."""
    env = os.environ.get("DRIFTER_CACHE_DIR")
    base = Path(env) if env else Path.home() / ".cache" / "drifter"
    return base / "limits"


def cache_key(r: float, band: float | None, d0: float, p: DrifterParams) -> str:
    """The file name stem of a limit's entry."""
    blob = json.dumps({"v": FORMAT, "r": r, "band": band, "d0": d0, "n1": SETTINGS.n1,
                       "n2": SETTINGS.n2, "h2": SETTINGS.h2_max, "reg": SETTINGS.reg,
                       "params": p.to_dict()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]
