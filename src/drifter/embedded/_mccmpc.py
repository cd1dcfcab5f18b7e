"""The MCCMPC controller's constants for the generated C (``drifter_mccmpc.h``).

:func:`constants` reads a :class:`~drifter.controllers.mccmpc.MCCMPC`'s effective options and
its model of the drifter into the ``DRIFTER_MCCMPC_*`` macros of ``drifter_config.h``, and
sizes the workspace of the QP solver (``drifter_qp.c``'s ``drifter_qpb``): ``DRIFTER_QP_NMAX``
``Nc`` moves, ``DRIFTER_QP_MMAX`` ``Nc`` position rows, all of which may be active at once
(``DRIFTER_QP_ROWS_MAX``). The C implements the default reading (``literal=False``); any QP
backend is accepted, the C has its own solver (the QPs are strictly convex: one solution).
"""

from __future__ import annotations

from drifter.controllers.mccmpc import ENVELOPE_FROM, MCCMPC

__all__ = ["SOURCES", "constants"]

SOURCES: tuple[str, ...] = ("drifter_mccmpc.h", "drifter_mccmpc.c", "drifter_qp.h", "drifter_qp.c",
                             "drifter_physics.h")

# The drifter's parameters the controller's model reads, by their DrifterParams names.
_PARAMS = ("m", "k", "k_uF", "k_p", "k_pq", "k_dp", "dp0", "u_min", "u_max", "max_depth", "neutral_offset")


def constants(controller: object) -> dict[str, float | int | bool]:
    """The ``drifter_config.h`` macros of ``controller`` (an :class:`MCCMPC`).

    Raises
    ------
    ValueError
        ``controller`` is not an MCCMPC, or it runs a configuration the C does not
        implement (``literal=True``).
    """
    if not isinstance(controller, MCCMPC):
        raise ValueError(f"the C MCCMPC ports drifter.controllers.mccmpc.MCCMPC, got "
                         f"{type(controller).__name__} ({getattr(controller, 'name', '?')!r})")
    o, p = controller.options, controller.params
    if o.literal:
        raise ValueError("mccmpc option literal=True (the printed reading) has no C version; "
                         "the C implements literal=False")
    values: dict[str, float | int | bool] = {
        "DRIFTER_MCCMPC_NP": int(o.Np),
        # MCCMPC.horizon: a descent's horizon follows the pump's braking (0: Np both ways).
        "DRIFTER_MCCMPC_DESCENT_FACTOR": float(o.descent_factor),
        "DRIFTER_MCCMPC_NC": int(o.Nc),
        "DRIFTER_MCCMPC_DT": float(o.dt),
        "DRIFTER_MCCMPC_R": float(o.R),
        "DRIFTER_MCCMPC_KS": float(o.ks),
        "DRIFTER_MCCMPC_MIN_MOVE": float(o.min_move),
        "DRIFTER_MCCMPC_RATE_MARGIN": float(o.rate_margin),
        "DRIFTER_MCCMPC_ASCENT_ENVELOPE": float(o.ascent_envelope),
        "DRIFTER_MCCMPC_ENVELOPE_FROM": ENVELOPE_FROM,
        "DRIFTER_QP_NMAX": int(o.Nc),
        "DRIFTER_QP_MMAX": int(o.Nc),
        "DRIFTER_QP_ROWS_MAX": int(o.Nc),
    }
    for name in _PARAMS:
        values[f"DRIFTER_MCCMPC_{name.upper()}"] = float(getattr(p, name))
    return values
