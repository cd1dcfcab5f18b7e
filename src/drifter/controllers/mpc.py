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
A failed QP holds the actuator (``u_c = x3``) under the failure policy of
:meth:`drifter.controllers.base.Controller.solver_failed`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drifter.controllers.base import Controller, register_controller
from drifter.controllers.incremental import (
    CondensedCost,
    IncrementalMPCOptions,
    MoveQP,
    augment,
    move_scale,
    output_rows,
    single_input_phi,
)
from drifter.controllers.qp import QPResult
from drifter.model import discretize_chain, jacobian
from drifter.physics import SIGMOID_STEEPNESS

__all__ = ["ConservativeMPCOptions", "ConventionalMPC", "ConservativeMPC", "MPCOptions"]

VALVE, PUMP = 1, -1
KS = SIGMOID_STEEPNESS  # sigmoid steepness of the smoothed submodels (the paper's)


@dataclass(frozen=True)
class MPCOptions(IncrementalMPCOptions):
    """Options of ``"mpc"``: those of every incremental MPC
    (:class:`~drifter.controllers.incremental.IncrementalMPCOptions`).

    The defaults are the picks of ``drifter tune mpc`` (:func:`drifter.tuning.grid.tune_mpc`):
    the best ``(Np, Nc, R)`` of the grid ``Np in {20, 25, 30, 60, 90}`` (the paper's 20-30
    widened: with ``Np <= 30`` every setting surfaces on an ascent from 10 m to 2 m),
    ``Nc in [3, 10]``, ``R in [0.2, 1]``, judged on dives and ascents.
    """

    Np: int = 90
    Nc: int = 10
    R: float = 0.6


@dataclass(frozen=True)
class ConservativeMPCOptions(MPCOptions):
    """Options of ``"mpc-conservative"``: those of :class:`MPCOptions`, defaults of
    ``drifter tune mpc-conservative``."""

    Np: int = 60
    Nc: int = 10
    R: float = 0.2


@register_controller("mpc")
class ConventionalMPC(Controller):
    """Single-input incremental MPC with a direction-switched submodel (method 1, ``"mpc"``).

    Options: :class:`MPCOptions`. :class:`ConservativeMPC` always predicts with the valve
    submodel (method 2).
    """

    name = "mpc"
    Options = MPCOptions
    switched = True

    def _setup(self) -> None:
        self._qp = MoveQP(self.options.Nc, self.options.qp_solver)

    def _drop_warm_start(self) -> None:
        self._qp.drop_warm_start()

    def _reset(self) -> None:
        self._x_prev: np.ndarray | None = None
        self._u_prev: float | None = None
        self._direction = VALVE

    def _solve(self, x: np.ndarray, xi: np.ndarray, r: float, direction: int) -> QPResult:
        p, o = self.params, self.options
        rate = p.valve_rate(x[0]) if direction == VALVE else p.k_p
        Ac, _ = jacobian(x, x[2], x[2], p, KS)
        Ad, Bd = discretize_chain(Ac[1, 1], Ac[1, 2], 0.5 * KS * rate, self.dt)
        A, B = augment(Ad, Bd)
        K = output_rows(A, o.Np)
        Phi = single_input_phi(K[:-1] @ B[:, 0], o.Nc)
        cost = CondensedCost.build(Phi, r - K[1:] @ xi, o.R / move_scale(p, self.dt) ** 2)
        step = rate * self.dt
        return self._qp.solve(cost.H, cost.f, -step, step, p.u_min - self._u_prev, p.u_max - self._u_prev)

    def _step(self, t: float, x: np.ndarray, r: float) -> float:
        x3 = x[2]
        if self._u_prev is None:
            self._u_prev = x3
        dx = np.zeros(3) if self._x_prev is None else x - self._x_prev
        xi = np.append(dx, x[0])
        direction = self._direction if self.switched else VALVE
        res = self._solve(x, xi, r, direction)
        if res.ok and self.switched:
            wants = VALVE if self._u_prev + res.z[0] >= x3 else PUMP
            if wants != direction:
                direction = wants
                res = self._solve(x, xi, r, direction)
        self._x_prev = x.copy()
        if not res.ok:
            self._u_prev = x3
            return self.solver_failed(f"QP failed ({res.status}) at x = {x.tolist()}", x)
        u_c = self._u_prev + res.z[0]
        if abs(u_c - x3) < self.options.min_move:
            u_c = x3
        self._direction = VALVE if u_c >= x3 else PUMP
        self._u_prev = u_c
        return u_c


@register_controller("mpc-conservative")
class ConservativeMPC(ConventionalMPC):
    """Conventional MPC predicting with the smaller-gain (valve) submodel always (method 2).

    Options: :class:`ConservativeMPCOptions`.
    """

    name = "mpc-conservative"
    Options = ConservativeMPCOptions
    switched = False
