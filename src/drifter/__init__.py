"""drifter: depth control of buoyancy-driven ocean drifters.

Conventions used everywhere: depth ``d`` in m, positive down (``d >= 0``); vertical
velocity in m/s, positive down; actuator output ``u`` in the bladder's own
dimensionless units, positive ``u`` makes the drifter sink; time in s; pressure in MPa.
"""

__version__ = "0.1.0"

# After __version__: the submodules import it.
from drifter.controllers import controller_names, make_controller  # noqa: E402
from drifter.params import DrifterParams  # noqa: E402
from drifter.plant import Plant, make_plant  # noqa: E402
from drifter.simulate import Result, simulate  # noqa: E402

__all__ = [
    "DrifterParams",
    "Plant",
    "Result",
    "__version__",
    "controller_names",
    "make_controller",
    "make_plant",
    "simulate",
]
