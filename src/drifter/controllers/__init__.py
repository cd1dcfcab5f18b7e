"""Depth controllers. Every one is built by :func:`make_controller` and speaks
``reset()`` / ``step(t, x, r) -> u_c`` (see :mod:`drifter.controllers.base`)."""

from drifter.controllers import dobc, mccmpc, mpc, pid, rate_mpc, rate_nlp  # noqa: F401  (importing registers them)
from drifter.controllers.base import (
    Controller,
    controller_names,
    make_controller,
    register_controller,
)

__all__ = ["Controller", "controller_names", "make_controller", "register_controller"]
