"""The one boundary between drifter and QP solvers: a small dense QP, solved and warm-started.

    minimize 0.5 z' H z + f' z   subject to   lower <= [z; A z] <= upper

The first ``n`` entries of ``lower``/``upper`` bound the variables themselves, the rest
the rows of ``A`` (DAQP's layout). A missing side is ``-inf`` / ``inf``
(:data:`INFINITY`); rows with ``lower == upper`` are equalities.

:class:`DenseQP` is built once per controller (one per problem of a step) and solved
every step with new data; it warm-starts each solve from the previous multipliers (or
from ones the caller shifted) and reports every way a solve can fail the same way:
``QPResult.ok`` false with a status, for an exception in the solver, an infeasible
problem, an iteration limit, or a "solved" answer that does not answer the problem: not
finite, not of length ``n``, outside the bounds by more than :data:`FEASIBILITY_TOL`, or
not a KKT point within :data:`STATIONARITY_TOL` (checked with the backend's multipliers
when it gives them, else with least-squares multipliers of the active bounds). After a
failure the warm start is dropped. What a controller then does is its failure policy
(:meth:`drifter.controllers.base.Controller.solver_failed`).

Backends are small adapters in a registry (the qpsolvers pattern): DAQP, the default,
a dual active-set method for small dense problems; quadprog and proxsuite, registered
when installed, serve as cross-checks. :func:`register_backend` adds one (also how the
tests inject faults).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FEASIBILITY_TOL",
    "INFINITY",
    "MAX_QP_VARIABLES",
    "STATIONARITY_TOL",
    "Backend",
    "DenseQP",
    "QPResult",
    "available_solvers",
    "register_backend",
    "solve_qp",
]

INFINITY = np.inf

# A "solved" answer may miss a bound ``b`` by at most FEASIBILITY_TOL * (1 + |b|). The
# backends meet bounds to 1e-6 or better (DAQP's primal tolerance, quadprog and proxsuite
# tighter); 1e-5 leaves them margin and still refuses any answer a controller could not use.
FEASIBILITY_TOL = 1e-5
# The gradient ``H z + f`` an answer's multipliers leave unbalanced, relative to
# 1 + max(|H z|, |f|) (infinity norms). Active-set and interior backends leave 1e-9 or less.
STATIONARITY_TOL = 1e-6
# The most variables a controller's QP may have (checked when its options are read). A
# dense QP holds H (n x n) and rows (a few n x n) and a solve costs about n^3: at 1000
# variables tens of MB and about a second a step, past which no loop keeps up.
MAX_QP_VARIABLES = 1000


@dataclass(frozen=True)
class QPResult:
    """One solve.

    Attributes
    ----------
    z : ndarray or None
        Minimizer, shape (n,); ``None`` when ``ok`` is false.
    ok : bool
        An optimum was found and is finite.
    status : str
        The solver's status, or what went wrong.
    duals : ndarray or None
        Multipliers of the bounds and rows (for a warm start), when the backend gives them.
    """

    z: np.ndarray | None
    ok: bool
    status: str
    duals: np.ndarray | None = None

    def cost(self, H: np.ndarray, f: np.ndarray) -> float:
        """``0.5 z'Hz + f'z`` at the solution (``inf`` when not solved)."""
        return float(0.5 * self.z @ H @ self.z + f @ self.z) if self.ok else float("inf")


# A backend: (H, f, A, lower, upper, sense, dual_start) -> QPResult; it may raise. ``sense``
# marks equality rows with 5 (else 0); a bound of lower > upper must come back not ok.
Backend = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                    np.ndarray | None], QPResult]
_EQUALITY = 5
_BACKENDS: dict[str, Backend] = {}


def register_backend(name: str, backend: Backend) -> None:
    """Make ``backend`` available as ``solver=name`` (replaces one of that name)."""
    _BACKENDS[name] = backend


def available_solvers() -> list[str]:
    """Names of the QP backends available on this machine."""
    return sorted(_BACKENDS)


class DenseQP:
    """A dense QP of fixed size, solved repeatedly with new data, warm-started.

    Parameters
    ----------
    n : int
        Number of variables.
    solver : str
        A name of :func:`available_solvers` (default DAQP).
    warm_start : bool
        Start each solve from the previous solve's multipliers.
    equalities : bool
        Rows with ``lower == upper`` are equalities; ``False`` for problems that have none
        (saves finding them on every solve).
    """

    def __init__(self, n: int, solver: str = "daqp", warm_start: bool = True,
                 equalities: bool = True) -> None:
        if solver not in _BACKENDS:
            raise ValueError(f"unknown QP solver {solver!r}; available: {available_solvers()}")
        self.n = int(n)
        self.solver = solver
        self.warm_start = warm_start
        self.equalities = equalities
        self.duals: np.ndarray | None = None
        self._no_rows = np.zeros((0, self.n))
        self._inequalities: np.ndarray | None = None  # all-zero sense, reused

    def drop_warm_start(self) -> None:
        """The next solve starts cold."""
        self.duals = None

    def solve(self, H: np.ndarray, f: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              A: np.ndarray | None = None, dual_start: np.ndarray | None = None) -> QPResult:
        """Solve with this data; never raises for a solver failure (``ok`` is then false).

        Parameters
        ----------
        H : ndarray, shape (n, n)
            Symmetric positive definite Hessian.
        f : ndarray, shape (n,)
        lower, upper : ndarray, shape (n + m,)
            Bounds of the variables, then of the ``m`` rows of ``A``.
        A : ndarray, shape (m, n), optional
            Constraint rows (none by default).
        dual_start : ndarray, shape (n + m,), optional
            Multipliers to start from instead of the previous ones (e.g. shifted by one
            sample); ignored when ``warm_start`` is off.
        """
        A = self._no_rows if A is None else A
        start = None
        if self.warm_start:
            start = self.duals if dual_start is None else dual_start
            if start is not None and start.shape != lower.shape:
                start = None
        try:
            result = _BACKENDS[self.solver](H, f, A, lower, upper, self._sense(lower, upper), start)
        except Exception as exc:  # noqa: BLE001 - every solver failure takes one path
            return self._failed(f"{self.solver} raised {type(exc).__name__}: {exc}")
        if not result.ok:
            return self._failed(result.status)
        wrong = _wrong_answer(result, H, f, A, lower, upper)
        if wrong:
            return self._failed(f"{self.solver} reported {result.status} with {wrong}")
        self.duals = result.duals if self.warm_start else None
        return result

    def _sense(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Constraint kinds: 0 inequality, 5 equality (DAQP's codes, which every adapter reads)."""
        if self.equalities:
            return (lower == upper).astype(np.int32) * _EQUALITY
        if self._inequalities is None or self._inequalities.size != lower.size:
            self._inequalities = np.zeros(lower.size, dtype=np.int32)
        return self._inequalities

    def _failed(self, status: str) -> QPResult:
        self.duals = None
        return QPResult(None, False, status)


def _wrong_answer(result: QPResult, H: np.ndarray, f: np.ndarray, A: np.ndarray, lower: np.ndarray,
                  upper: np.ndarray) -> str | None:
    """What makes a "solved" answer not a solution of this problem (``None``: it is one)."""
    n = f.shape[0]
    z = None if result.z is None else np.asarray(result.z, dtype=float)
    if z is None or z.shape != (n,):
        shape = "none" if z is None else (f"length {z.size}" if z.ndim == 1 else f"shape {z.shape}")
        return f"a wrong solution ({shape} for {n} variables)"
    if not np.isfinite(z).all():
        return "a non-finite solution"
    c = np.concatenate([z, A @ z])
    # A finite c against a missing (infinite) bound gives -inf here, never NaN.
    to_upper, to_lower = upper - c, c - lower
    near = FEASIBILITY_TOL * (1.0 + np.minimum(np.abs(lower), np.abs(upper)))
    out = np.flatnonzero((to_upper < -near) | (to_lower < -near))
    if out.size:
        i = out[np.argmax(np.maximum(-to_upper, -to_lower)[out])]
        return (f"a wrong solution: constraint {i} at {c[i]:.6g} lies outside its bounds "
                f"[{lower[i]:.6g}, {upper[i]:.6g}] (tolerance {FEASIBILITY_TOL:g} relative)")
    return _not_stationary(z, c, result.duals, H, f, A, (to_upper <= near, to_lower <= near), (lower, upper))


def _not_stationary(z: np.ndarray, c: np.ndarray, duals: np.ndarray | None, H: np.ndarray, f: np.ndarray,
                    A: np.ndarray, met: tuple[np.ndarray, np.ndarray],
                    bounds: tuple[np.ndarray, np.ndarray]) -> str | None:
    """The KKT check of a feasible ``z``: ``H z + f + [I; A]' lam = 0`` with each multiplier
    on the side of a bound that ``z`` meets (``met``: at the upper, at the lower bound; DAQP's
    sign, positive at the upper bound)."""
    gradient = H @ z + f
    scale = 1.0 + max(np.abs(gradient - f).max(initial=0.0), np.abs(f).max(initial=0.0))
    at_upper, at_lower = met
    if duals is None:
        lam = _active_multipliers(gradient, A, at_upper | at_lower)
    else:
        lam = np.asarray(duals, dtype=float)
        if lam.shape != c.shape:
            return f"multipliers of shape {lam.shape} for {c.size} constraints"
        tol = STATIONARITY_TOL * scale
        wrong_side = ((lam > tol) & ~at_upper) | ((lam < -tol) & ~at_lower)
        if wrong_side.any():
            i = int(np.flatnonzero(wrong_side)[0])
            return (f"a multiplier {lam[i]:.3g} on constraint {i}, at {c[i]:.6g}, which does not meet "
                    f"that bound of [{bounds[0][i]:.6g}, {bounds[1][i]:.6g}]")
    residual = np.abs(gradient + lam[: z.size] + A.T @ lam[z.size:]).max(initial=0.0)
    if not residual <= STATIONARITY_TOL * scale:
        return (f"not a minimum: the gradient is unbalanced by {residual:.3g} "
                f"(tolerance {STATIONARITY_TOL:g} x {scale:.3g})")
    return None


def _active_multipliers(gradient: np.ndarray, A: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Least-squares multipliers of the active constraints for a backend that gives none:
    what balances the gradient best; an inactive constraint's multiplier is 0."""
    lam = np.zeros(active.size)
    if active.any():
        rows = np.vstack([np.eye(gradient.size), A])[active]
        lam[active] = np.linalg.lstsq(rows.T, -gradient, rcond=None)[0]
    return lam


def solve_qp(H: np.ndarray, f: np.ndarray, A: np.ndarray, lb: np.ndarray, ub: np.ndarray,
             solver: str = "daqp") -> QPResult:
    """One cold solve of ``min 0.5 z'Hz + f'z  s.t.  lb <= A z <= ub`` (general rows only).

    Parameters
    ----------
    H : ndarray, shape (n, n)
    f : ndarray, shape (n,)
    A : ndarray, shape (m, n)
    lb, ub : ndarray, shape (m,)
    solver : str
        One of :func:`available_solvers`.
    """
    H = np.ascontiguousarray(H, dtype=float)
    n = H.shape[0]
    free = np.full(n, INFINITY)
    qp = DenseQP(n, solver, warm_start=False)
    return qp.solve(H, np.asarray(f, dtype=float), np.concatenate([-free, lb]), np.concatenate([free, ub]),
                    np.ascontiguousarray(np.atleast_2d(A), dtype=float))


# -- backends ------------------------------------------------------------------------------

try:
    import daqp

    _DAQP_STATUS = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling",
                    -3: "unbounded", -4: "iteration limit", -5: "nonconvex", -6: "overdetermined"}

    def _solve_daqp(H, f, A, lower, upper, sense, dual_start):  # noqa: ANN001, ANN202 - the hot path
        # DAQP takes a bound at or beyond +-1e30 (inf included) as no bound, and reports
        # crossed bounds as infeasible.
        if dual_start is None:
            z, _, flag, info = daqp.solve(H, f, A, upper, lower, sense)
        else:
            z, _, flag, info = daqp.solve(H, f, A, upper, lower, sense, dual_start=dual_start)
        status = _DAQP_STATUS.get(flag, f"exit flag {flag}")
        return QPResult(z, flag in (1, 2), status, info["lam"])

    register_backend("daqp", _solve_daqp)
except ImportError:  # pragma: no cover - daqp is a declared dependency
    pass

try:
    import quadprog

    def _solve_quadprog(H, f, A, lower, upper, sense, dual_start):  # noqa: ANN001, ANN202, ARG001
        # quadprog: min 0.5 z'Gz - a'z  s.t. C'z >= b, the first meq rows equalities.
        if (lower > upper).any():
            return QPResult(None, False, "infeasible bounds (lower > upper)")
        rows = np.vstack([np.eye(H.shape[0]), A])
        eq = sense == _EQUALITY
        lo = np.isfinite(lower) & ~eq
        hi = np.isfinite(upper) & ~eq
        C = np.vstack([rows[eq], rows[lo], -rows[hi]])
        b = np.concatenate([lower[eq], lower[lo], -upper[hi]])
        try:
            z = quadprog.solve_qp(H, -f, C.T, b, int(eq.sum()))[0]
        except ValueError as exc:
            return QPResult(None, False, str(exc))
        return QPResult(np.asarray(z), True, "optimal")

    register_backend("quadprog", _solve_quadprog)
except ImportError:
    pass

try:
    import proxsuite

    def _solve_proxsuite(H, f, A, lower, upper, sense, dual_start):  # noqa: ANN001, ANN202, ARG001
        if (lower > upper).any():
            return QPResult(None, False, "infeasible bounds (lower > upper)")
        n = H.shape[0]
        rows = np.vstack([np.eye(n), A])
        eq = sense == _EQUALITY
        res = proxsuite.proxqp.dense.solve(
            H, f, rows[eq] if eq.any() else None, lower[eq] if eq.any() else None,
            rows[~eq], lower[~eq], upper[~eq], eps_abs=1e-10, eps_rel=0.0,
        )
        ok = res.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return QPResult(np.asarray(res.x).reshape(n), ok, str(res.info.status))

    register_backend("proxsuite", _solve_proxsuite)
except ImportError:
    pass
