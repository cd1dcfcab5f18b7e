"""Small dense QP backends behind one call (the qpsolvers pattern).

    minimize 0.5 z' H z + f' z   subject to   lb <= A z <= ub

DAQP is the default (fast dual active-set for small dense problems). quadprog and
proxsuite, when installed, serve as cross-checks. Each backend is a small adapter
registered only if its package imports.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["QPSolution", "available_solvers", "solve_qp"]


@dataclass(frozen=True)
class QPSolution:
    """Solution of one QP.

    Attributes
    ----------
    z : ndarray or None
        Minimizer, shape (n,); ``None`` when ``ok`` is false.
    cost : float
        ``0.5 z'Hz + f'z`` at ``z`` (``inf`` when not solved).
    ok : bool
        The solver reports an optimal solution.
    status : str
        Solver's own status, for messages.
    """

    z: np.ndarray | None
    cost: float
    ok: bool
    status: str


Backend = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], QPSolution]
_BACKENDS: dict[str, Backend] = {}


def _solution(z: np.ndarray | None, H: np.ndarray, f: np.ndarray, ok: bool, status: str) -> QPSolution:
    if not ok or z is None or not np.all(np.isfinite(z)):
        return QPSolution(None, float("inf"), False, status)
    return QPSolution(z, float(0.5 * z @ H @ z + f @ z), True, status)


try:
    import daqp

    _DAQP_STATUS = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling",
                    -3: "unbounded", -4: "iteration limit", -5: "nonconvex", -6: "overdetermined"}

    def _solve_daqp(H, f, A, lb, ub):
        sense = np.zeros(len(lb), dtype=np.int32)
        sense[lb == ub] = 5  # equality rows
        z, _, flag, _ = daqp.solve(H, f, A, ub, lb, sense)
        return _solution(np.asarray(z), H, f, flag in (1, 2), _DAQP_STATUS.get(flag, str(flag)))

    _BACKENDS["daqp"] = _solve_daqp
except ImportError:  # pragma: no cover - daqp is a declared dependency
    pass

try:
    import quadprog

    def _solve_quadprog(H, f, A, lb, ub):
        # quadprog: min 0.5 z'Gz - a'z  s.t. C'z >= b, the first meq rows equalities.
        eq = lb == ub
        lo = np.isfinite(lb) & ~eq
        hi = np.isfinite(ub) & ~eq
        C = np.vstack([A[eq], A[lo], -A[hi]])
        b = np.concatenate([lb[eq], lb[lo], -ub[hi]])
        try:
            z = quadprog.solve_qp(H, -f, C.T, b, int(eq.sum()))[0]
        except ValueError as exc:
            return _solution(None, H, f, False, str(exc))
        return _solution(z, H, f, True, "optimal")

    _BACKENDS["quadprog"] = _solve_quadprog
except ImportError:
    pass

try:
    import proxsuite

    def _solve_proxsuite(H, f, A, lb, ub):
        n = len(f)
        eq = lb == ub
        res = proxsuite.proxqp.dense.solve(
            H, f, A[eq] if eq.any() else None, lb[eq] if eq.any() else None,
            A[~eq], lb[~eq], ub[~eq], eps_abs=1e-10, eps_rel=0.0,
        )
        ok = res.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return _solution(np.asarray(res.x).reshape(n), H, f, ok, str(res.info.status))

    _BACKENDS["proxsuite"] = _solve_proxsuite
except ImportError:
    pass


def available_solvers() -> list[str]:
    """Names of the QP backends that imported on this machine."""
    return sorted(_BACKENDS)


def solve_qp(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    solver: str = "daqp",
) -> QPSolution:
    """Solve ``min 0.5 z'Hz + f'z  s.t.  lb <= A z <= ub`` (rows with ``lb == ub`` are equalities).

    Parameters
    ----------
    H : ndarray, shape (n, n)
        Symmetric positive definite Hessian.
    f : ndarray, shape (n,)
    A : ndarray, shape (m, n)
    lb, ub : ndarray, shape (m,)
        Bounds; ``-inf`` / ``inf`` for a missing side.
    solver : str
        One of :func:`available_solvers`.

    Returns
    -------
    QPSolution
        ``ok`` is false for an infeasible or failed problem; it never raises for that.
    """
    try:
        backend = _BACKENDS[solver]
    except KeyError:
        raise ValueError(f"unknown QP solver {solver!r}; available: {available_solvers()}") from None
    H = np.ascontiguousarray(H, dtype=float)
    f = np.ascontiguousarray(f, dtype=float)
    A = np.ascontiguousarray(np.atleast_2d(A), dtype=float)
    lb = np.ascontiguousarray(lb, dtype=float)
    ub = np.ascontiguousarray(ub, dtype=float)
    if np.any(lb > ub):
        return QPSolution(None, float("inf"), False, "infeasible bounds (lb > ub)")
    return backend(H, f, A, lb, ub)
