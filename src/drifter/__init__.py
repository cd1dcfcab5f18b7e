"""drifter: depth control of buoyancy-driven ocean drifters.

Conventions used everywhere: depth ``d`` in m, positive down (``d >= 0``); vertical
velocity in m/s, positive down; actuator output ``u`` in the bladder's own
dimensionless units, positive ``u`` makes the drifter sink; time in s; pressure in MPa.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# Public names and the modules that define them, imported on first use so that
# ``import drifter`` stays light and the submodules can import ``__version__``.
_EXPORTS = {
    "DrifterParams": "drifter.params",
    "Plant": "drifter.plant",
    "make_plant": "drifter.plant",
    "make_controller": "drifter.controllers",
    "controller_names": "drifter.controllers",
    "simulate": "drifter.simulate",
    "Result": "drifter.simulate",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'drifter' has no attribute {name!r}")
