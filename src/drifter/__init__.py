"""drifter: depth control of buoyancy-driven ocean drifters.

Conventions used everywhere: depth ``d`` in m, positive down (``d >= 0``); vertical
velocity in m/s, positive down; actuator output ``u`` in the bladder's own
dimensionless units, positive ``u`` makes the drifter sink; time in s; pressure in MPa.

The names most runs need are here: the drifter (:class:`DrifterParams`), what it meets
(:class:`Sea`, :class:`Sensors`, :func:`make_fault`, :class:`Plant`, :func:`make_plant`),
what flies it (:func:`make_controller`, :func:`make_estimator`, :func:`make_pilot`,
:func:`make_supervisor`), what it is sent to do (:class:`Mission`, :func:`load_scenario`),
the run (:class:`RunSpec` with its :class:`Agent`, built by :func:`execute`; the loop
:func:`simulate`; :class:`Result`) and its measures (:func:`summarize`).
"""

from drifter._version import __version__
from drifter.controllers import ControllerLike, controller_names, make_controller
from drifter.estimators import estimator_names, make_estimator
from drifter.metrics import summarize
from drifter.missions import Mission, load_scenario
from drifter.params import DrifterParams
from drifter.pilot import make_pilot
from drifter.plant import Plant, make_plant
from drifter.result import Result
from drifter.runs import Agent, RunSpec, execute
from drifter.safety import make_fault, make_supervisor
from drifter.sea import Sea
from drifter.sensors import Sensors
from drifter.simulate import simulate

__all__ = [
    "Agent",
    "ControllerLike",
    "DrifterParams",
    "Mission",
    "Plant",
    "Result",
    "RunSpec",
    "Sea",
    "Sensors",
    "__version__",
    "controller_names",
    "estimator_names",
    "execute",
    "load_scenario",
    "make_controller",
    "make_estimator",
    "make_fault",
    "make_pilot",
    "make_plant",
    "make_supervisor",
    "simulate",
    "summarize",
]
