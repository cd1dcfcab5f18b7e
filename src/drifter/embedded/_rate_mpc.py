"""The ``rate-mpc`` controller's constants for the generated C (``drifter_rate_mpc.c``).

:func:`constants` reads a :class:`~drifter.controllers.rate_mpc.RateMPC`'s effective
options and its model of the drifter into the macros of ``drifter_config.h``, including
the sizes of the QP workspace (``drifter_qp.c``'s ``drifter_qpb``): ``N + 1`` variables (the
rates and the overshoot slack), ``2 N`` rows (the overshoot bound and the end stops), as
many of them active at once as there are variables (a plan at an end stop holds one end-stop
row active for every interval after it reaches it).
"""

from __future__ import annotations

from typing import Any

from drifter.controllers.rate_learning import RATE_MEMORY

__all__ = ["SOURCES", "constants"]

SOURCES: tuple[str, ...] = ("drifter_qp.h", "drifter_qp.c", "drifter_rate_mpc.h", "drifter_rate_mpc.c",
                             "drifter_physics.h")

# DAQP's default primal feasibility tolerance (``daqp.solve(..., primal_tol=1e-6)``).
DAQP_PRIMAL_TOL = 1e-6
# The C solver's tolerance for an exact solve (quadprog, proxsuite).
EXACT_PRIMAL_TOL = 1e-9
# The drifter's parameters the controller's model uses.
_PARAMS = ("m", "k", "k_uF", "k_p", "k_pq", "k_dp", "dp0", "u_min", "u_max", "max_depth")


def constants(controller: Any) -> dict[str, float | int | bool]:
    """Macro names -> values for the C port of ``controller``.

    Parameters
    ----------
    controller : RateMPC
        The controller of a ``make_pilot("rate-mpc")`` pilot (or any ``RateMPC``).

    Returns
    -------
    dict
        ``DRIFTER_RATE_MPC_*`` (options, parameters) and ``DRIFTER_QP_NMAX``/``DRIFTER_QP_MMAX``.

    Raises
    ------
    ValueError
        For a controller other than ``rate-mpc``.
    """
    from drifter.controllers.rate_mpc import RateMPC

    if not isinstance(controller, RateMPC):
        raise ValueError(f"controller {getattr(controller, 'name', type(controller).__name__)!r}: the C port "
                         f"is of 'rate-mpc' ({RateMPC.__module__}.RateMPC) only")
    o, p = controller.options, controller.params
    n = int(controller.n)
    out: dict[str, float | int | bool] = {
        "DRIFTER_RATE_MPC_N": n,
        "DRIFTER_RATE_MPC_HORIZON": int(o.horizon),
        "DRIFTER_RATE_MPC_COARSE": int(o.coarse),
        "DRIFTER_RATE_MPC_DT": float(controller.dt),
        "DRIFTER_RATE_MPC_COARSE_DT": float(o.coarse_dt),
        "DRIFTER_RATE_MPC_Q": float(o.q),
        "DRIFTER_RATE_MPC_Q_TERMINAL": float(o.q_terminal),
        "DRIFTER_RATE_MPC_RHO": float(o.rho),
        "DRIFTER_RATE_MPC_OVERSHOOT_ALLOW": float(o.overshoot_allow),
        "DRIFTER_RATE_MPC_RHO_SLACK": float(o.rho_slack),
        "DRIFTER_RATE_MPC_RHO_SLACK_DOWN": float(o.rho_slack_down),
        "DRIFTER_RATE_MPC_MIN_MOVE": float(o.min_move),
        "DRIFTER_RATE_MPC_V_SCALE": float(o.v_scale),
        "DRIFTER_RATE_MPC_U_SCALE": float(o.u_scale),
        "DRIFTER_RATE_MPC_COLD_ITERATIONS": int(o.cold_iterations),
        "DRIFTER_RATE_MPC_ADAPT": bool(o.adapt),
        "DRIFTER_RATE_MPC_ADAPT_MECHANICS": bool(o.adapt_mechanics),
        # The effective margin (none without adapt) and the estimator's forgetting factor.
        "DRIFTER_RATE_MPC_RATE_MARGIN": float(controller.rate_margin),
        "DRIFTER_RATE_MPC_ASCENT_MARGIN": float(o.ascent_margin),
        "DRIFTER_RATE_MPC_FORGETTING": float(controller._estimator.forgetting),
        "DRIFTER_RATE_MPC_RATE_MEMORY": int(RATE_MEMORY),
        "DRIFTER_QP_NMAX": n + 1,
        "DRIFTER_QP_MMAX": 2 * n,
        # Room for as many active rows as variables (drifter_qpb's Schur complement): a deep
        # dive's plan at the end stop holds an end-stop row active for each interval.
        "DRIFTER_QP_ROWS_MAX": n + 1,
        # With DAQP (the default backend) its primal tolerance: a constraint violated by less
        # at the optimum of the others is left out there too (an exact solve differs from
        # DAQP's answer by up to 1e-5 unit on such samples); other backends solve exactly.
        "DRIFTER_QP_PRIMAL_TOL": DAQP_PRIMAL_TOL if o.qp_solver == "daqp" else EXACT_PRIMAL_TOL,
    }
    for name in _PARAMS:
        out[f"DRIFTER_RATE_MPC_{name.upper()}"] = float(getattr(p, name))
    return out
