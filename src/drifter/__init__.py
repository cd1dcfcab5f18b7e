"""drifter: depth control of buoyancy-driven ocean drifters.

Conventions used everywhere: depth ``d`` in m, positive down (``d >= 0``); vertical
velocity in m/s, positive down; actuator output ``u`` in the bladder's own
dimensionless units, positive ``u`` makes the drifter sink; time in s; pressure in MPa.
"""

from drifter._version import __version__
from drifter.controllers import ControllerLike, controller_names, make_controller
from drifter.estimators import estimator_names, make_estimator
from drifter.params import DrifterParams
from drifter.pilot import make_pilot
from drifter.plant import Plant, make_plant
from drifter.result import Result
from drifter.safety.supervisor import make_supervisor
from drifter.simulate import simulate

__all__ = [
    "ControllerLike",
    "DrifterParams",
    "Plant",
    "Result",
    "__version__",
    "controller_names",
    "estimator_names",
    "make_controller",
    "make_estimator",
    "make_pilot",
    "make_plant",
    "make_supervisor",
    "simulate",
]
