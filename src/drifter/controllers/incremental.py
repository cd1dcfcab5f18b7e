"""The incremental MPC machinery shared by MCCMPC and conventional MPC (eq. 18-21).

Model (eq. 18 in its standard form, the printed one is garbled)::

    xi(k) = [dx(k); y(k)],  dx(k) = x(k) - x(k-1),  y = Cd x = depth
    xi(k+1) = A xi(k) + B du(k),   A = [[Ad, 0], [Cd Ad, 1]],  B = [[Bd], [Cd Bd]]
    y(k) = C xi(k),                C = [0 ... 0 1]

Prediction over ``Np`` samples with ``Nc`` free moves (``du = 0`` after ``Nc``), eq. (19)::

    Y = F xi(k) + Phi dU,  F = [CA; ...; CA^Np],  Phi[i, j] = C A^(i-j) B  (i >= j)

Cost (eq. 20-21) ``J = |Rs - Y|^2 + R |dU|^2`` in the condensed form a QP solver takes:
``J = 0.5 z'Hz + f'z + c`` with ``H = 2 (Phi'Phi + R I)``, ``f = -2 Phi' e``,
``c = e'e``, ``e = Rs - F xi``.

Everything here is small dense numpy: the powers ``C A^i`` are built by doubling
(``log2 Np`` matrix products, no Python loop over ``Np``), ``Phi`` by one fancy-index of
the impulse response into a cached Toeplitz pattern. The QPs themselves go through
:class:`drifter.controllers.qp.DenseQP`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from drifter.controllers.base import ControllerOptions
from drifter.controllers.qp import MAX_QP_VARIABLES, DenseQP, QPResult
from drifter.params import DrifterParams

__all__ = [
    "MAX_HORIZON",
    "MIN_MOVE",
    "CondensedCost",
    "IncrementalMPCOptions",
    "MoveQP",
    "augment",
    "check_horizons",
    "cumulative_matrix",
    "move_scale",
    "output_rows",
    "prediction_matrices",
    "single_input_phi",
]


# The longest prediction horizon [samples]. Its work is Np x Nc a step, and the paper's
# drifter comes to rest from full speed in about 100 s: 2000 samples is over half an
# hour at 1 Hz, while 1e8 (refused) asked for terabytes.
MAX_HORIZON = 2000

def check_horizons(Np: int, Nc: int, R: float) -> None:
    """``1 <= Nc <= Np <= MAX_HORIZON`` samples, ``Nc <= MAX_QP_VARIABLES`` and a move weight
    ``R > 0``, else ``ValueError``."""
    if not 1 <= Nc <= Np:
        raise ValueError(f"horizons must satisfy 1 <= Nc <= Np, got Np={Np}, Nc={Nc}")
    if Np > MAX_HORIZON:
        raise ValueError(f"option 'Np' must be at most {MAX_HORIZON} samples "
                         f"(drifter.controllers.incremental.MAX_HORIZON), got {Np}")
    if Nc > MAX_QP_VARIABLES:
        raise ValueError(f"option 'Nc' (the QP's variables) must be at most {MAX_QP_VARIABLES} "
                         f"(drifter.controllers.qp.MAX_QP_VARIABLES), got {Nc}")
    if not (math.isfinite(R) and R > 0):
        raise ValueError(f"move weight R must be a positive finite number, got {R!r}")


def augment(Ad: np.ndarray, Bd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Incremental, output-augmented model of eq. (18) with output ``y = x[0]`` (depth).

    Parameters
    ----------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n, m) or (n,)

    Returns
    -------
    A : ndarray, shape (n + 1, n + 1)
    B : ndarray, shape (n + 1, m)
    """
    Bd = Bd.reshape(Ad.shape[0], -1)
    n, m = Bd.shape
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Ad
    A[n, :n] = Ad[0]
    A[n, n] = 1.0
    B = np.empty((n + 1, m))
    B[:n] = Bd
    B[n] = Bd[0]
    return A, B


def output_rows(A: np.ndarray, Np: int) -> np.ndarray:
    """Rows ``C A^i`` for ``i = 0..Np`` with ``C = [0 ... 0 1]``, by doubling.

    Parameters
    ----------
    A : ndarray, shape (..., s, s)
        One augmented matrix or a stack of them.
    Np : int

    Returns
    -------
    ndarray, shape (..., Np + 1, s)
    """
    s = A.shape[-1]
    K = np.zeros(A.shape[:-2] + (1, s))
    K[..., 0, s - 1] = 1.0
    P = A
    while K.shape[-2] < Np + 1:
        K = np.concatenate([K, K @ P], axis=-2)
        P = P @ P
    return K[..., : Np + 1, :]


@lru_cache(maxsize=64)
def _toeplitz(Np: int, Nc: int) -> tuple[np.ndarray, np.ndarray]:
    i = np.arange(Np)[:, None]
    j = np.arange(Nc)[None, :]
    lag = i - j
    return np.where(lag >= 0, lag, 0), lag >= 0


def single_input_phi(h: np.ndarray, Nc: int) -> np.ndarray:
    """``Phi`` (Np, Nc) of one input from its impulse response ``h[i] = C A^i B``, i < Np."""
    idx, mask = _toeplitz(len(h), Nc)
    return h[idx] * mask


def prediction_matrices(
    A: np.ndarray, B: np.ndarray, Np: int, Nc: int
) -> tuple[np.ndarray, np.ndarray]:
    """``F`` and ``Phi`` of eq. (19).

    Parameters
    ----------
    A : ndarray, shape (s, s)
    B : ndarray, shape (s, m)
    Np, Nc : int
        Prediction and control horizons, ``1 <= Nc <= Np``.

    Returns
    -------
    F : ndarray, shape (Np, s)
    Phi : ndarray, shape (Np, Nc * m)
        Columns in the paper's order ``[du(k) (m inputs), du(k+1), ...]``.
    """
    if not 1 <= Nc <= Np:
        raise ValueError(f"horizons must satisfy 1 <= Nc <= Np, got Np={Np}, Nc={Nc}")
    K = output_rows(A, Np)
    h = K[:-1] @ B  # (Np, m)
    m = B.shape[1]
    Phi = np.stack([single_input_phi(h[:, j], Nc) for j in range(m)], axis=2)
    return K[1:], Phi.reshape(Np, Nc * m)


# Smallest actuator move the MPC controllers and DOBC issue [unit]: below it they hold the
# actuator. The exact simulation would otherwise count 1e-12-unit corrections at rest as
# pump/valve reversals (see docs/controllers.md).
MIN_MOVE = 0.01


def move_scale(params: DrifterParams, dt: float) -> float:
    """Unit of the moves in the cost's ``R`` term: one sample of pumping, ``k_p dt`` [unit].

    The weight ``R`` of eq. (20) multiplies ``(du / move_scale)^2``: the paper's range
    ``R in [0.2, 1]`` then means a move of one pump-sample costs as much as 0.2-1 m of
    depth error in one predicted sample. (In raw units, ``R`` per unit^2, that range
    suppresses braking and every controller overshoots by 30-100 %.)
    """
    return params.k_p * dt


@dataclass(frozen=True)
class IncrementalMPCOptions(ControllerOptions):
    """Options every incremental MPC (MCCMPC, conventional MPC) has.

    Attributes
    ----------
    Np, Nc : int
        Prediction and control horizons [samples], ``1 <= Nc <= Np``.
    R : float
        Weight on the input moves in eq. (20), per squared move measured in pump-samples
        (:func:`move_scale`) [m^2].
    min_move : float
        Smallest actuator move issued [unit]; a smaller optimal move holds the actuator.
        0 disables.
    qp_solver : str
        QP backend (:func:`drifter.controllers.qp.available_solvers`).
    dt : float
        Sample time [s].
    """

    Np: int = 30
    Nc: int = 10
    R: float = 1.0
    min_move: float = MIN_MOVE
    qp_solver: str = "daqp"

    def validate(self) -> None:
        check_horizons(self.Np, self.Nc, self.R)
        self.check_positive("min_move", allow_zero=True)


@lru_cache(maxsize=64)
def cumulative_matrix(Nc: int) -> np.ndarray:
    """Lower-triangular ones (Nc, Nc): ``u(k+i) = u(k-1) + (L dU)_i``."""
    return np.tril(np.ones((Nc, Nc)))


@dataclass(frozen=True)
class CondensedCost:
    """``J(z) = |e - Phi z|^2 + R |z|^2 + c_extra`` as ``0.5 z'Hz + f'z + const``.

    Attributes
    ----------
    H : ndarray, shape (n, n)
    f : ndarray, shape (n,)
    const : float
        ``e'e + c_extra``.
    """

    H: np.ndarray
    f: np.ndarray
    const: float

    @classmethod
    def build(cls, Phi: np.ndarray, e: np.ndarray, R: float, c_extra: float = 0.0) -> CondensedCost:
        n = Phi.shape[1]
        H = 2.0 * (Phi.T @ Phi)
        H.flat[:: n + 1] += 2.0 * R
        return cls(H, -2.0 * (Phi.T @ e), float(e @ e) + c_extra)

    def cost(self, z: np.ndarray) -> float:
        return float(0.5 * z @ self.H @ z + self.f @ z + self.const)


class MoveQP:
    """The QP of an incremental MPC over ``Nc`` moves ``z`` (built once, solved every step).

    ``move_lo <= z_i <= move_hi`` on every move and ``pos_lo <= (L z)_i <= pos_hi`` on
    every position after a move (``L`` = :func:`cumulative_matrix`: the position is
    ``u(k-1) + (L z)_i``), through :class:`~drifter.controllers.qp.DenseQP`.
    """

    def __init__(self, Nc: int, solver: str = "daqp") -> None:
        self.n = int(Nc)
        self.L = cumulative_matrix(self.n)
        self.qp = DenseQP(self.n, solver, equalities=False)
        self._lower = np.empty(2 * self.n)
        self._upper = np.empty(2 * self.n)

    def solve(self, H: np.ndarray, f: np.ndarray, move_lo: float, move_hi: float, pos_lo: float,
              pos_hi: float) -> QPResult:
        n = self.n
        self._lower[:n], self._upper[:n] = move_lo, move_hi
        self._lower[n:], self._upper[n:] = pos_lo, pos_hi
        return self.qp.solve(H, f, self._lower, self._upper, self.L)

    def drop_warm_start(self) -> None:
        self.qp.drop_warm_start()
