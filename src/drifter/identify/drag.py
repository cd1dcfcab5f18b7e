"""Drag ``k`` and buoyancy gain ``k_uF`` (given ``m``): an output-error fit of the depth.

``m v' = k_uF u - k v|v|`` is homogeneous in ``(m, k, k_uF)``: depth and actuator logs
fix only ``a = k_uF/m`` and ``b = k/m``. The force balance is simulated
(:mod:`drifter.identify.simulation`) with the measured actuator as input and the
simulated depth fitted to the measured one by :func:`scipy.optimize.least_squares`.
Each log is cut into windows (60 s) with their own initial depth and
velocity, unless a window starts at rest at the surface, so that an open-loop
simulation of a hovering drifter cannot drift far.

The optimiser works in ``r = ln(a/b)`` (terminal velocities: ``v^2 = (a/b) u``) and
``s = ln(a b)`` (speed of the transients: the drag rate at terminal velocity is
``2 sqrt(a b u)``), both within ``2 ln BOUND_FACTOR`` of the base values (a factor 100
in the transients' speed, 1e4 in ``k_uF/k``), the transients no faster than
``MAX_SUBSTEPS`` (64) RK4 sub-steps per longest sample interval resolve (a drag time
constant of 1/64 of it; the box moves down if the base is faster), and each window's
initial speed within ``SPEED_FACTOR`` (2) times the fastest depth change between two
samples. Logs that do
not determine both (a drifter at terminal velocity only: a valley of equal cost along
``r`` constant) would otherwise send the optimiser towards ever faster transients,
where every simulation costs more RK4 sub-steps and, beyond the capped sub-step count,
RK4 diverges (SciPy then stops with "Residuals are not finite"). A fit that ends at a
bound says which (:attr:`DragFit.bound`), how hard the logs pull beyond it
(:attr:`DragFit.pull`: the Gauss-Newton decrease of ``SSR / s^2`` if that coordinate
were free; above ``Z95^2`` the bound holds the fit back, below it the logs hardly care)
and, at a bound on the transients' speed, how far ``ln(k_uF/k)`` would move then
(:attr:`DragFit.ratio_shift`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix

from drifter.identify.identifiability import Determination, _corr, determine
from drifter.identify.simulation import MAX_SUBSTEPS, _prepare, _simulate_batch
from drifter.logs import DrifterLog
from drifter.params import DrifterParams
from drifter.progress import Progress, report

__all__ = ["BOUND_FACTOR", "NAMES", "SPEED_FACTOR", "DragFit", "fit_drag"]

# The fit keeps the transients' speed within this factor of the base's (and k_uF/k
# within its square).
BOUND_FACTOR = 100.0
# A window's initial speed stays below this factor times the fastest depth change
# between two samples (an interval's mean speed; the margin covers noise and the
# acceleration inside one interval).
SPEED_FACTOR = 2.0
# The drag fit's parameters, in the order of (ln a, ln b).
NAMES = ("k_uF", "k")


class _DragProblem:
    """Output-error least squares in ``z = [r, s, (d0, v0) per free window]``,
    ``r = ln(a/b)``, ``s = ln(a b)``.

    Each log is cut into windows with their own initial state (unless a window starts
    at rest at the surface): an open-loop simulation of a hovering drifter drifts with
    the smallest model or input error, and windows keep that drift short.
    """

    def __init__(self, logs: Sequence[DrifterLog], surface_tol: float,
                 rates: DrifterParams, window: float) -> None:
        self.n_logs = len(logs)
        self.grids = [g for i, log in enumerate(logs)
                      for g in _prepare(log, surface_tol, rates, window, i)]
        self.free = [i for i, g in enumerate(self.grids) if g.free_start]
        self.n_obs = sum(g.d_meas.size for g in self.grids)
        self.offsets = np.cumsum([0] + [g.d_meas.size for g in self.grids])
        self.max_speed = SPEED_FACTOR * max(
            float(np.max(np.abs(np.diff(log.depth)) / np.diff(log.t))) for log in logs)

    def start(self, a: float, b: float) -> np.ndarray:
        """``z`` at ``(a, b)``, the nuisances at their guesses (inside their bounds)."""
        nuis = [x for i in self.free for x in
                (self.grids[i].d0, float(np.clip(self.grids[i].v0, -self.max_speed, self.max_speed)))]
        return np.array([*_to_rs(a, b), *nuis])

    def bounds(self, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on ``z`` around the base ratios ``(a, b)`` (see the module docstring):
        ``(r, s)``, initial depths >= 0 (the drifter is never above the surface), initial
        speeds below ``max_speed``."""
        r, s = _to_rs(a, b)
        spread = 2.0 * math.log(BOUND_FACTOR)
        u_max = max(g.u_max for g in self.grids)
        dt_max = max(float(np.max(g.dt)) for g in self.grids)
        # The drag rate 2 sqrt(a b u_max) at most MAX_SUBSTEPS per longest interval.
        s_fast = 2.0 * math.log(MAX_SUBSTEPS / (2.0 * dt_max)) - math.log(u_max) if u_max > 0 \
            else math.inf
        s_hi = min(s + spread, s_fast)
        lower = np.r_[r - spread, min(s - spread, s_hi - spread),
                      np.tile([0.0, -self.max_speed], len(self.free))]
        upper = np.r_[r + spread, s_hi, np.tile([np.inf, self.max_speed], len(self.free))]
        return lower, upper

    def unpack(self, z: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
        """``(a, b, d0, v0)`` of ``z``: the ratios and every window's initial state."""
        d0 = np.array([g.d0 for g in self.grids])
        v0 = np.array([g.v0 for g in self.grids])
        for j, i in enumerate(self.free):
            d0[i], v0[i] = z[2 + 2 * j], z[3 + 2 * j]
        return *_from_rs(z[0], z[1]), d0, v0

    def depths(self, z: np.ndarray) -> list[np.ndarray]:
        """Simulated depth of every window at parameters ``z``."""
        a, b, d0, v0 = self.unpack(z)
        n = len(self.grids)
        which = np.arange(n)
        return _simulate_batch(self.grids, which, np.full(n, a), np.full(n, b), d0, v0)

    def log_depths(self, z: np.ndarray) -> list[np.ndarray]:
        """Simulated depth of every log (its windows joined)."""
        sims = self.depths(z)
        return [np.concatenate([s for s, g in zip(sims, self.grids, strict=True)
                                if g.log_index == i]) for i in range(self.n_logs)]

    def residual(self, z: np.ndarray) -> np.ndarray:
        sims = self.depths(z)
        return np.concatenate([s - g.d_meas for s, g in zip(sims, self.grids, strict=True)])

    def jacobian(self, z: np.ndarray) -> csr_matrix:
        """Forward differences, all perturbations in one batched simulation; sparse.

        A window's initial state moves only that window's depths, so perturbing every
        window's ``d0`` at once (and then every ``v0``) yields all nuisance columns.
        """
        a, b, d0, v0 = self.unpack(z)
        n = len(self.grids)
        eps = 1e-6
        which = np.tile(np.arange(n), 5)
        half = math.exp(0.5 * eps)  # a step eps in r or s moves ln a and ln b by +-eps/2
        aa = np.full(5 * n, a)
        aa[n:3 * n] *= half
        bb = np.full(5 * n, b)
        bb[n:2 * n] /= half
        bb[2 * n:3 * n] *= half
        dd = np.concatenate([d0, d0, d0, d0 + eps, d0])
        vv = np.concatenate([v0, v0, v0, v0, v0 + eps])
        sims = _simulate_batch(self.grids, which, aa, bb, dd, vv)
        base = np.concatenate(sims[:n])
        rows, cols, vals = [], [], []
        for col in (0, 1):
            column = (np.concatenate(sims[(col + 1) * n:(col + 2) * n]) - base) / eps
            rows.append(np.arange(self.n_obs))
            cols.append(np.full(self.n_obs, col))
            vals.append(column)
        for j, i in enumerate(self.free):
            lo, hi = self.offsets[i], self.offsets[i + 1]
            for col, k in ((2 + 2 * j, 3), (3 + 2 * j, 4)):
                rows.append(np.arange(lo, hi))
                cols.append(np.full(hi - lo, col))
                vals.append((sims[k * n + i] - base[lo:hi]) / eps)
        return csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(self.n_obs, z.size))

    def information(self, z: np.ndarray, resid: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``J'J`` and the gradient ``J'e`` of ``(r, s)`` with the windows' 2 x 2 nuisance
        blocks eliminated (Schur complement), and the residual variance ``s^2``."""
        jac = self.jacobian(z).tocsc()
        g = jac[:, :2].toarray()
        info, grad = g.T @ g, g.T @ resid
        for j, i in enumerate(self.free):
            lo, hi = self.offsets[i], self.offsets[i + 1]
            nj = jac[lo:hi, 2 + 2 * j:4 + 2 * j].toarray()
            cross = g[lo:hi].T @ nj @ np.linalg.pinv(nj.T @ nj)
            info -= cross @ (nj.T @ g[lo:hi])
            grad -= cross @ (nj.T @ resid[lo:hi])
        return info, grad, float(resid @ resid) / max(1, self.n_obs - z.size)

    def grid_start(self, a: float, b: float, lo: np.ndarray, hi: np.ndarray,
                   factor: float = 4.0, n: int = 7) -> tuple[float, float]:
        """Best ``(a, b)`` on a log-spaced grid around ``(a, b)``, moved into the bounds
        ``lo <= (r, s) <= hi``, nuisances at their guesses."""
        grid = np.exp(np.linspace(-math.log(factor), math.log(factor), n))
        pairs = [_from_rs(*np.clip(_to_rs(a * fa, b * fb), lo, hi)) for fa in grid for fb in grid]
        nw = len(self.grids)
        which = np.tile(np.arange(nw), len(pairs))
        aa = np.repeat([p[0] for p in pairs], nw)
        bb = np.repeat([p[1] for p in pairs], nw)
        d0 = np.tile([g.d0 for g in self.grids], len(pairs))
        v0 = np.tile([g.v0 for g in self.grids], len(pairs))
        sims = _simulate_batch(self.grids, which, aa, bb, d0, v0)
        costs = np.array([
            sum(float(np.sum((sims[p * nw + i] - g.d_meas) ** 2)) for i, g in enumerate(self.grids))
            for p in range(len(pairs))
        ])
        if not np.any(np.isfinite(costs)):
            raise ValueError("drag fit: the simulation diverges at every start value (the "
                             "logs' depth or actuator values are far out of range?)")
        return pairs[int(np.argmin(np.where(np.isfinite(costs), costs, np.inf)))]


@dataclass
class DragFit:
    """Fitted ``a = k_uF/m`` and ``b = k/m`` and what the logs determine of them.

    ``determination`` covers ``(k_uF, k)`` in relative units (``ln a``, ``ln b``);
    ``cov_log`` is its covariance. ``bound``: where the fit ended at its search bound
    (``BOUND_FACTOR``): ``"fast"`` or ``"slow"`` transients, ``"ratio"`` (``k_uF/k``),
    or ``""`` inside it; ``pull``: how much ``SSR / s^2`` would drop if that coordinate
    were free (0 inside the bound); ``ratio_shift``: how far ``ln(k_uF/k)`` would move
    then, at a bound on the transients' speed (Gauss-Newton predictions).
    """

    a: float
    b: float
    determination: Determination
    cov_log: np.ndarray  # (2, 2)
    correlation: float
    rms: float
    rms_per_log: list[float]
    simulated: list[np.ndarray]
    n: int
    cost_evaluations: int
    windows: int
    bound: str
    pull: float
    ratio_shift: float


def fit_drag(
    logs: Sequence[DrifterLog],
    base: DrifterParams,
    surface_tol: float = 0.1,
    progress: Progress | None = None,
    rates: DrifterParams | None = None,
    window: float = 60.0,
) -> DragFit:
    """Output-error fit of ``k_uF/m`` and ``k/m`` to the depth records.

    Parameters
    ----------
    logs : sequence of DrifterLog
    base : DrifterParams
        Start values (``base.k_uF / base.m``, ``base.k / base.m``) for a coarse grid
        search (factors 1/4 .. 4) that precedes the least-squares fit; the search is
        bounded to a factor ``BOUND_FACTOR`` around them.
    surface_tol : float
        A window whose first depth [m] is below this starts at rest at the surface if it
        starts the log or its actuator is <= 0; other windows get their initial depth
        (bounded >= 0) and velocity fitted.
    progress : Progress, optional
        Told of the fit's progress.
    rates : DrifterParams, optional
        Pump and valve rates (``k_p``, ``k_pq``, ``k_dp``, ``dp0``) used to place the
        stop inside a sample where the actuator reached its target (``base`` if None).
    window : float
        Length [s] of the windows each log is cut into, each with its own initial state
        unless it starts at rest at the surface (``inf``: one window per log).
    """
    problem = _DragProblem(logs, surface_tol, rates if rates is not None else base, window)
    report(progress, "drag fit", 0, None)
    a0, b0 = base.k_uF / base.m, base.k / base.m
    lower, upper = problem.bounds(a0, b0)
    z0 = problem.start(*problem.grid_start(a0, b0, lower[:2], upper[:2]))
    sol = least_squares(problem.residual, z0, jac=problem.jacobian, bounds=(lower, upper),
                        method="trf", x_scale="jac", xtol=1e-8, ftol=1e-6)
    jtj, grad, s2 = problem.information(sol.x, sol.fun)
    # From (r, s) to (ln a, ln b): J_ab = J_rs d(r, s)/d(ln a, ln b).
    found = determine(NAMES, _RS.T @ jtj @ _RS, s2)
    bound = _bound(sol.x[:2], lower[:2], upper[:2])
    freed = _freed(jtj, grad, s2, 0 if bound == "ratio" else 1) if bound else (0.0, 0.0)
    sims = problem.log_depths(sol.x)
    per_log = [math.sqrt(float(np.mean((s - log.depth) ** 2)))
               for s, log in zip(sims, logs, strict=True)]
    report(progress, "drag fit", int(sol.nfev), int(sol.nfev))
    a, b, _, _ = problem.unpack(sol.x)
    return DragFit(
        a=a,
        b=b,
        determination=found,
        cov_log=found.cov,
        correlation=_corr(found.cov, 0, 1),
        rms=math.sqrt(float(np.mean(sol.fun**2))),
        rms_per_log=per_log,
        simulated=sims,
        n=problem.n_obs,
        cost_evaluations=int(sol.nfev),
        windows=len(problem.grids),
        bound=bound,
        pull=freed[0],
        ratio_shift=freed[1] if bound in ("fast", "slow") else 0.0,
    )


# d(r, s) / d(ln a, ln b)
_RS = np.array([[1.0, -1.0], [1.0, 1.0]])


def _to_rs(a: float, b: float) -> tuple[float, float]:
    """``(r, s) = (ln(a/b), ln(a b))``."""
    return math.log(a / b), math.log(a * b)


def _from_rs(r: float, s: float) -> tuple[float, float]:
    """``(a, b)`` of ``(r, s)``."""
    return math.exp(0.5 * (s + r)), math.exp(0.5 * (s - r))


def _bound(rs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    """Which bound ``(r, s)`` ended at: ``"ratio"``, ``"fast"``, ``"slow"`` or ``""``.
    Within 1e-3 (log units) counts: the optimiser stops just inside."""
    near_lo, near_hi = rs < lo + 1e-3, rs > hi - 1e-3
    if near_lo[0] or near_hi[0]:
        return "ratio"
    return "fast" if near_hi[1] else "slow" if near_lo[1] else ""


def _freed(jtj: np.ndarray, grad: np.ndarray, s2: float, k: int) -> tuple[float, float]:
    """Were coordinate ``k`` of ``(r, s)`` free, a Gauss-Newton step would lower
    ``SSR / s^2`` by ``pull`` (``g_k^2 / (G_kk - G_kj^2 / G_jj) / s^2``, ``g`` and ``G``
    reduced) and move the other coordinate by ``shift``."""
    j = 1 - k
    if not jtj[j, j] > 0:
        return math.inf, math.inf
    ratio = jtj[k, j] / jtj[j, j]
    curv = jtj[k, k] - ratio * jtj[k, j]
    g = grad[k] - ratio * grad[j]
    if not (curv > 0 and s2 > 0):
        return math.inf, math.inf
    step = -g / curv
    return float(g * g / (curv * s2)), float(-(grad[j] + jtj[j, k] * step) / jtj[j, j])
