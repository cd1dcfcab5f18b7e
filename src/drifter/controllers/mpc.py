"""Conventional MPC (Sec. III-A): one input ``u_c``, a prediction submodel per direction.

``"mpc"`` (the paper's comparison, method 1) predicts with the valve submodel (eq. 9)
when the move goes up (``u_c >= x3``) and with the pump submodel (eq. 10) otherwise.
``"mpc-conservative"`` (method 2) always predicts with the smaller-gain submodel, the
valve's. Both use the incremental machinery of MCCMPC
(:mod:`drifter.controllers.incremental`) with bounds ``u_min <= u_c <= u_max`` on every
move and no direction or rate constraints: they do not model the complementarity,
which is the point of the comparison.

The single-input submodel (a choice: eq. 9-10 as printed have no input in the actuator row)
--------------------------------------------------------------------------------------------
The actuator row of eq. (9) is ``x3' = f(d)`` while the valve runs and the actuator
stops at its target. As a single-input prediction model: the actuator tracks ``u_c``
at that direction's rate. Smoothing the switch as eq. (15) does,
``x3' = f(d) S(u_c - x3)`` with ``ks = 100``, and linearizing at ``u_c = x3`` gives a
lag of pole ``-ks f(d) / 2`` (about -56 /s): the target is reached within the sample;
the rate is a linear constraint ``|du_c| <= f(d) dt`` on every predicted move. The
pump submodel (eq. 10) is the same with ``k_p``. So the valve submodel believes the
actuator moves at the valve's rate in both directions (timid when it has to brake),
the pump submodel at the pump's rate in both directions (over-bold when it has to
sink): the "control extremes" of Sec. III-A. A first-order lag ``(u_c - x3) / tau``
without a rate bound was tried during development and rejected: its speed grows with
the size of the command, so the MPC issues targets far beyond what the rate-limited
actuator can follow, and the dives to 10 m oscillated instead of settling.

As in MCCMPC, a move smaller than ``min_move`` (0.01 unit) holds the actuator instead.
A failed QP holds the actuator (``u_c = x3``) with a ``warnings.warn``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from drifter.controllers.base import Controller, register_controller
from drifter.controllers.incremental import (
    MIN_MOVE,
    CondensedCost,
    augment,
    check_horizons,
    cumulative_matrix,
    move_scale,
    output_rows,
    single_input_phi,
    solve_box_rows,
)
from drifter.model import discretize_chain, jacobian
from drifter.params import DrifterParams

__all__ = ["ConventionalMPC", "MPC_DEFAULTS", "MPC_CONSERVATIVE_DEFAULTS"]

# Defaults chosen by ``drifter tune mpc`` and ``drifter tune mpc-conservative``
# (drifter.experiments.tuning.tune_mpc): the best (Np, Nc, R) of the grid
# Np in {20, 25, 30, 60, 90} (the paper's 20-30 widened: with Np <= 30 every setting
# surfaces on an ascent from 10 m to 2 m), Nc in [3, 10], R in [0.2, 1], judged on
# dives and ascents.
MPC_DEFAULTS = {"Np": 90, "Nc": 10, "R": 0.6}
MPC_CONSERVATIVE_DEFAULTS = {"Np": 60, "Nc": 10, "R": 0.2}

VALVE, PUMP = 1, -1
KS = 100.0  # sigmoid steepness of the smoothed submodels (the paper's)


class ConventionalMPC(Controller):
    """Single-input incremental MPC with a direction-switched (or fixed) submodel.

    Parameters
    ----------
    params : DrifterParams
    Np, Nc : int
        Prediction and control horizons [samples].
    R : float
        Move weight [m^2/unit^2].
    switched : bool
        True: submodel by direction (method 1, ``"mpc"``); False: always the valve
        submodel (method 2, ``"mpc-conservative"``).
    min_move : float
        Smallest actuator move issued [unit]; smaller ones hold the actuator (as MCCMPC).
    dt : float
        Sample time [s].
    """

    def __init__(
        self,
        params: DrifterParams,
        Np: int,
        Nc: int,
        R: float,
        switched: bool = True,
        min_move: float = MIN_MOVE,
        dt: float = 1.0,
    ) -> None:
        Np, Nc, R = check_horizons(Np, Nc, R)
        if not (math.isfinite(min_move) and min_move >= 0):
            raise ValueError(f"min_move must be a finite number >= 0, got {min_move!r}")
        self.Np, self.Nc, self.R, self.switched = Np, Nc, float(R), bool(switched)
        self.min_move = float(min_move)
        super().__init__(params, dt)

    def reset(self) -> None:
        self._x_prev: np.ndarray | None = None
        self._u_prev: float | None = None
        self._direction = VALVE

    def _solve(self, x: np.ndarray, xi: np.ndarray, r: float, direction: int) -> np.ndarray | None:
        p = self.params
        rate = p.valve_rate(x[0]) if direction == VALVE else p.k_p
        Ac, _ = jacobian(x, x[2], x[2], p, KS)
        Ad, Bd = discretize_chain(Ac[1, 1], Ac[1, 2], 0.5 * KS * rate, self.dt)
        A, B = augment(Ad, Bd)
        K = output_rows(A, self.Np)
        Phi = single_input_phi(K[:-1] @ B[:, 0], self.Nc)
        cost = CondensedCost.build(Phi, r - K[1:] @ xi, self.R / move_scale(p, self.dt) ** 2)
        n = self.Nc
        step = rate * self.dt
        z, _ = solve_box_rows(
            cost.H, cost.f, np.full(n, -step), np.full(n, step), cumulative_matrix(n),
            np.full(n, p.u_min - self._u_prev), np.full(n, p.u_max - self._u_prev),
        )
        return z

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        x3 = x[2]
        if self._u_prev is None:
            self._u_prev = x3
        dx = np.zeros(3) if self._x_prev is None else x - self._x_prev
        xi = np.append(dx, x[0])
        direction = self._direction if self.switched else VALVE
        z = self._solve(x, xi, r, direction)
        if z is not None and self.switched:
            wants = VALVE if self._u_prev + z[0] >= x3 else PUMP
            if wants != direction:
                direction = wants
                z = self._solve(x, xi, r, direction)
        self._x_prev = x.copy()
        if z is None:
            warnings.warn(
                f"{self.name}: QP failed at x = {x.tolist()}; holding the actuator (u_c = x3)",
                RuntimeWarning, stacklevel=3,
            )
            self._u_prev = x3
            return x3
        u_c = self._u_prev + z[0]
        if abs(u_c - x3) < self.min_move:
            u_c = x3
        self._direction = VALVE if u_c >= x3 else PUMP
        self._u_prev = u_c
        return u_c


@register_controller("mpc")
def _make_mpc(params: DrifterParams, **options: float) -> ConventionalMPC:
    ctrl = ConventionalMPC(params, **{**MPC_DEFAULTS, **options}, switched=True)
    ctrl.name = "mpc"
    return ctrl


@register_controller("mpc-conservative")
def _make_mpc_conservative(params: DrifterParams, **options: float) -> ConventionalMPC:
    ctrl = ConventionalMPC(params, **{**MPC_CONSERVATIVE_DEFAULTS, **options}, switched=False)
    ctrl.name = "mpc-conservative"
    return ctrl
