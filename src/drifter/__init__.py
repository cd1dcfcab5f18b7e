"""drifter: depth control of buoyancy-driven ocean drifters.

Conventions used everywhere: depth ``d`` in m, positive down (``d >= 0``); vertical
velocity in m/s, positive down; actuator output ``u`` in the bladder's own
dimensionless units, positive ``u`` makes the drifter sink; time in s; pressure in MPa.
"""

__version__ = "0.1.0"

from drifter.params import DrifterParams

__all__ = ["DrifterParams", "__version__"]
