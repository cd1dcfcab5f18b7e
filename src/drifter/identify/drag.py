"""Drag ``k`` and buoyancy gain ``k_uF`` (given ``m``): an output-error fit of the depth.

``m v' = k_uF u - k v|v|`` is homogeneous in ``(m, k, k_uF)``: depth and actuator logs
fix only ``a = k_uF/m`` and ``b = k/m``. The force balance
(:func:`drifter.physics.acceleration`) is simulated (batch RK4) with the measured
actuator as input and the simulated depth fitted to the measured one by
:func:`scipy.optimize.least_squares`. Each log is cut into windows (60 s) with their own
initial depth and velocity, unless a window starts at rest at the surface, so that an
open-loop simulation of a hovering drifter cannot drift far. Between samples the
actuator follows a zero-order hold: a device starts at the sample and runs at its
(identified) rate until it reaches the target. The surface is modelled as in the plant
(:func:`drifter.physics.project_surface`: a drifter that rises to it stops there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix

from drifter.identify.identifiability import _corr
from drifter.identify.modes import actuator_modes
from drifter.logs import DrifterLog
from drifter.params import DrifterParams
from drifter.physics import acceleration, drag_slope, project_surface, valve_rate
from drifter.progress import Progress, report

__all__ = ["MAX_SUBSTEP", "DragFit", "fit_drag", "simulate_depth"]

# Largest integrator sub-step of the drag fit's RK4 [s] (drag rate 2 (k/m) |v| <~ 1 /s):
# against the exact plant, 1 s steps stay within 0.7 mm of depth up to u = 460 (0.4 mm
# at 0.5 s), far below a pressure sensor's noise, at half the cost.
MAX_SUBSTEP = 1.0


@dataclass
class _LogGrid:
    """One window of a log prepared for simulation: its K intervals and K + 1 samples.

    The actuator over interval k is ``u0[k] + du[k] * min(theta / phi[k], 1)`` for the
    fraction ``theta`` of the interval: linear when ``phi = 1``, a ramp that stops at
    ``phi`` otherwise (see :func:`_actuator_path`).
    """

    dt: np.ndarray  # (K,) interval lengths [s]
    u0: np.ndarray  # (K,) actuator at the interval start [unit]
    du: np.ndarray  # (K,) actuator change over the interval [unit]
    phi: np.ndarray  # (K,) fraction of the interval the device ran, in (0, 1]
    d_meas: np.ndarray  # (K + 1,)
    free_start: bool  # initial depth and velocity fitted (else at rest at the surface)
    d0: float
    v0: float
    log_index: int

    @property
    def u_max(self) -> float:
        """Largest actuator magnitude in the window [unit]."""
        return float(np.max(np.abs(np.r_[self.u0, self.u0[-1:] + self.du[-1:]])))

    def stages(self, ns: int) -> np.ndarray:
        """Actuator at the start, middle and end of each of ``ns`` RK4 sub-steps per
        interval, shape (K, ns, 3) [unit]."""
        theta = (np.arange(ns)[:, None] + np.array([0.0, 0.5, 1.0])[None, :]).ravel() / ns
        g = np.minimum(theta[None, :] / self.phi[:, None], 1.0)
        return (self.u0[:, None] + self.du[:, None] * g).reshape(-1, ns, 3)


def _actuator_path(log: DrifterLog, rates: DrifterParams) -> np.ndarray:
    """Fraction ``phi`` (K,) of each interval during which the actuator moved.

    The target is held from each sample on (zero-order hold), so a device starts at the
    sample and runs at its rate (``rates.k_p``, or ``rates.valve_rate`` at the mean depth
    of the interval) until it reaches the target, then stands still. An interval that
    moved less than the rate allows ramps for ``phi < 1`` of it and holds after; one that
    moved as much (or more: rate error or noise) is linear (``phi = 1``).
    """
    dt, du = np.diff(log.t), np.diff(log.actuator)
    mode = actuator_modes(log)
    mid = np.maximum(0.5 * (log.depth[1:] + log.depth[:-1]), 0.0)
    valve = valve_rate(mid, rates.k_pq, rates.k_dp, rates.dp0)
    full = np.where(mode == 1, valve, np.where(mode == -1, rates.k_p, 0.0)) * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(full > 0, np.abs(du) / full, 1.0)
    phi = np.where((mode != 0) & (phi < 0.99), phi, 1.0)
    return np.clip(phi, 1e-6, 1.0)


def _prepare(log: DrifterLog, surface_tol: float, rates: DrifterParams, window: float,
             log_index: int = 0) -> list[_LogGrid]:
    """Cut ``log`` into windows of about ``window`` s, each ready for simulation."""
    dt, du, phi = np.diff(log.t), np.diff(log.actuator), _actuator_path(log, rates)
    grids = []
    for lo, hi in _window_bounds(log.t, window):
        # At rest at the surface: floating there (u <= 0), or starting the log there (a
        # log begins with the drifter still). Later, at the surface with u > 0, it may
        # already be leaving (slowly: depth stays < surface_tol for seconds), so those
        # windows get a free start like any other.
        at_rest = log.depth[lo] < surface_tol and (lo == 0 or log.actuator[lo] <= 0.0)
        v0 = 0.0
        if not at_rest:
            if log.velocity is not None and np.isfinite(log.velocity[lo]):
                v0 = float(log.velocity[lo])
            else:
                m = min(6, hi - lo)
                v0 = float(np.polyfit(log.t[lo:lo + m] - log.t[lo], log.depth[lo:lo + m], 1)[0])
        d0 = 0.0 if at_rest else float(max(log.depth[lo], 0.0))
        k = slice(lo, hi - 1)
        grids.append(_LogGrid(dt[k], log.actuator[k], du[k], phi[k], log.depth[lo:hi].copy(),
                              not at_rest, d0, v0, log_index))
    return grids


def _window_bounds(t: np.ndarray, window: float) -> list[tuple[int, int]]:
    """Consecutive sample ranges ``[lo, hi)`` of about ``window`` s (at least 5 samples;
    a short tail joins the window before it)."""
    n = t.size
    if not math.isfinite(window):
        return [(0, n)]
    edges = [0]
    while True:
        nxt = int(np.searchsorted(t, t[edges[-1]] + window))
        nxt = max(nxt, edges[-1] + 5)
        if n - nxt < 5:
            break
        edges.append(nxt)
    return list(zip(edges, edges[1:] + [n], strict=True))


def _substeps(grids: Sequence[_LogGrid], which: np.ndarray, a: np.ndarray, b: np.ndarray,
              v0: np.ndarray) -> int:
    """RK4 sub-steps per interval: at most ``MAX_SUBSTEP`` s, and ``h * lambda <= 1``
    for the drag's rate ``lambda = d(drag)/dv`` (:func:`drifter.physics.drag_slope`).
    ``|v|`` never exceeds the larger of ``|v0|`` and the terminal speed at the largest
    ``|u|`` (drag slows anything faster), so the bound holds for the whole run: RK4
    stays accurate and stable for any parameters the optimiser tries."""
    max_dt = max(float(np.max(grids[i].dt)) for i in set(which.tolist()))
    umax = np.array([grids[i].u_max for i in which])
    # The speed at which the quadratic drag balances the largest buoyancy.
    v_max = np.maximum(np.abs(v0), np.sqrt(a * umax / b))
    lam = float(np.max(drag_slope(v_max, b)))
    return int(min(64, max(math.ceil(max_dt / MAX_SUBSTEP - 1e-9),
                           math.ceil(max_dt * lam - 1e-9), 1)))


def _simulate_batch(
    grids: Sequence[_LogGrid],
    which: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    d0: np.ndarray,
    v0: np.ndarray,
) -> list[np.ndarray]:
    """Simulate many (window, parameter) pairs at once; returns each one's depths [m].

    ``which[j]`` is the window index of batch member j, ``a = k_uF/m`` [N/unit/kg],
    ``b = k/m`` [1/m]; ``d0``, ``v0`` initial depth [m] and velocity [m/s]. Fixed-step
    RK4 with the surface as a constraint (:func:`drifter.physics.project_surface`). Windows are
    padded to a common length with zero-length steps, so one loop serves all.
    """
    ns = _substeps(grids, which, a, b, v0)
    lengths = np.array([grids[i].dt.size for i in which])
    kmax = int(lengths.max())
    nb = which.size
    h = np.zeros((kmax, nb))
    u = np.zeros((kmax, ns, 3, nb))
    stages = {i: grids[i].stages(ns) for i in set(which.tolist())}
    for j, i in enumerate(which):
        n = lengths[j]
        h[:n, j] = grids[i].dt / ns
        u[:n, :, :, j] = stages[i]
    d, v = d0.astype(float).copy(), v0.astype(float).copy()
    out = np.empty((kmax + 1, nb))
    out[0] = d
    for k in range(kmax):
        for s in range(ns):
            d, v = _rk4_step(d, v, h[k], u[k, s], a, b)
            d, v = project_surface(d, v)
        out[k + 1] = d
    return [out[: lengths[j] + 1, j] for j in range(nb)]


def _rk4_step(d: np.ndarray, v: np.ndarray, h: np.ndarray, u: np.ndarray, a: np.ndarray,
              b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of ``d' = v``, ``v' = acceleration(v, u)`` per unit mass (``m = 1``,
    ``k = b``, ``k_uF = a``), for a batch of shape (nb,); ``u`` (3, nb) holds the actuator
    at the start, middle and end of the step [unit]."""
    k1 = acceleration(v, u[0], 1.0, b, a)
    v2 = v + 0.5 * h * k1
    k2 = acceleration(v2, u[1], 1.0, b, a)
    v3 = v + 0.5 * h * k2
    k3 = acceleration(v3, u[1], 1.0, b, a)
    v4 = v + h * k3
    k4 = acceleration(v4, u[2], 1.0, b, a)
    return (d + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))


class _DragProblem:
    """Output-error least squares in ``z = [ln a, ln b, (d0, v0) per free window]``.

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

    def start(self, a: float, b: float) -> np.ndarray:
        nuis = [x for i in self.free for x in (self.grids[i].d0, self.grids[i].v0)]
        return np.array([math.log(a), math.log(b), *nuis])

    def _unpack(self, z: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
        d0 = np.array([g.d0 for g in self.grids])
        v0 = np.array([g.v0 for g in self.grids])
        for j, i in enumerate(self.free):
            d0[i], v0[i] = z[2 + 2 * j], z[3 + 2 * j]
        return math.exp(z[0]), math.exp(z[1]), d0, v0

    def depths(self, z: np.ndarray) -> list[np.ndarray]:
        """Simulated depth of every window at parameters ``z``."""
        a, b, d0, v0 = self._unpack(z)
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
        a, b, d0, v0 = self._unpack(z)
        n = len(self.grids)
        eps = 1e-6
        which = np.tile(np.arange(n), 5)
        aa = np.full(5 * n, a)
        aa[n:2 * n] *= math.exp(eps)
        bb = np.full(5 * n, b)
        bb[2 * n:3 * n] *= math.exp(eps)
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

    def global_covariance(self, z: np.ndarray, resid: np.ndarray) -> np.ndarray:
        """Covariance of ``(ln a, ln b)``: ``s^2`` times the top-left block of
        ``(J'J)^+``, by the Schur complement over the windows' 2 x 2 nuisance blocks."""
        jac = self.jacobian(z).tocsc()
        g = jac[:, :2].toarray()
        info = g.T @ g
        for j, i in enumerate(self.free):
            lo, hi = self.offsets[i], self.offsets[i + 1]
            nj = jac[lo:hi, 2 + 2 * j:4 + 2 * j].toarray()
            cross = g[lo:hi].T @ nj
            info -= cross @ np.linalg.pinv(nj.T @ nj) @ cross.T
        s2 = float(resid @ resid) / max(1, self.n_obs - z.size)
        return s2 * np.linalg.pinv(info)

    def grid_start(self, a: float, b: float, factor: float = 4.0, n: int = 7) -> tuple[float, float]:
        """Best ``(a, b)`` on a log-spaced grid around ``(a, b)``, nuisances at their guesses."""
        grid = np.exp(np.linspace(-math.log(factor), math.log(factor), n))
        pairs = [(a * fa, b * fb) for fa in grid for fb in grid]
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
        return pairs[int(np.argmin(np.where(np.isfinite(costs), costs, np.inf)))]


@dataclass
class DragFit:
    """Fitted ``a = k_uF/m`` and ``b = k/m`` with the covariance of ``(ln a, ln b)``."""

    a: float
    b: float
    cov_log: np.ndarray  # (2, 2)
    correlation: float
    rms: float
    rms_per_log: list[float]
    simulated: list[np.ndarray]
    n: int
    cost_evaluations: int
    windows: int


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
        search (factors 1/4 .. 4) that precedes the least-squares fit.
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
    a0, b0 = problem.grid_start(base.k_uF / base.m, base.k / base.m)
    z0 = problem.start(a0, b0)
    lower = np.full(z0.size, -np.inf)
    lower[2::2] = 0.0  # initial depths: the drifter is never above the surface
    sol = least_squares(problem.residual, z0, jac=problem.jacobian, bounds=(lower, np.inf),
                        method="trf", x_scale="jac", xtol=1e-8, ftol=1e-6)
    cov = problem.global_covariance(sol.x, sol.fun)
    sims = problem.log_depths(sol.x)
    per_log = [math.sqrt(float(np.mean((s - log.depth) ** 2)))
               for s, log in zip(sims, logs, strict=True)]
    report(progress, "drag fit", int(sol.nfev), int(sol.nfev))
    return DragFit(
        a=math.exp(sol.x[0]),
        b=math.exp(sol.x[1]),
        cov_log=cov,
        correlation=_corr(cov, 0, 1),
        rms=math.sqrt(float(np.mean(sol.fun**2))),
        rms_per_log=per_log,
        simulated=sims,
        n=problem.n_obs,
        cost_evaluations=int(sol.nfev),
        windows=len(problem.grids),
    )


def simulate_depth(
    log: DrifterLog, params: DrifterParams, d0: float | None = None, v0: float | None = None
) -> np.ndarray:
    """Depth [m] at the log's samples, simulated with the log's actuator as input.

    ``d0``/``v0`` default to the log's first depth (0 at the surface) and a velocity
    estimated from its first samples (0 at rest at the surface).
    """
    grid = _prepare(log, 0.1, params, math.inf)[0]
    d = np.array([grid.d0 if d0 is None else d0])
    v = np.array([grid.v0 if v0 is None else v0])
    a, b = np.array([params.k_uF / params.m]), np.array([params.k / params.m])
    return _simulate_batch([grid], np.array([0]), a, b, d, v)[0]

