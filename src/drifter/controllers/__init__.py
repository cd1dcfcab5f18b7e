"""Depth controllers. Every one is built by :func:`make_controller` and speaks
``reset()`` / ``step(t, x, r) -> u_c`` (see :mod:`drifter.controllers.base`)."""

from drifter.controllers import dobc, mccmpc, mpc, pid, rate_mpc  # noqa: F401  (importing registers them)
from drifter.controllers.base import (
    REGISTRY,
    Controller,
    ControllerLike,
    ControllerOptions,
    SolverFailureWarning,
    controller_names,
    make_controller,
    register_controller,
)

# CasADi is imported only when the nonlinear reference is first made.
register_controller("rate-nlp", target="drifter.controllers.rate_nlp:RateNLP")

__all__ = [
    "REGISTRY",
    "Controller",
    "ControllerLike",
    "ControllerOptions",
    "SolverFailureWarning",
    "controller_names",
    "make_controller",
    "register_controller",
]
