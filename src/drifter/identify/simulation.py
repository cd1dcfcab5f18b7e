"""The drag fit's simulation: the force balance driven by a log's actuator, batch RK4.

A log is cut into windows (:func:`_prepare`), each with its actuator path between samples
(zero-order hold: a device starts at the sample and runs at its identified rate until
it reaches the target, :func:`_actuator_path`). :func:`_simulate_batch` integrates many
(window, parameter) pairs at once with fixed-step RK4 on
:func:`drifter.physics.acceleration` per unit mass, the surface enforced after every
step by :func:`drifter.physics.project_surface`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drifter.identify.modes import actuator_modes
from drifter.logs import DrifterLog
from drifter.params import DrifterParams
from drifter.physics import acceleration, drag_slope, project_surface, valve_rate

__all__ = ["MAX_SUBSTEP", "MAX_SUBSTEPS", "simulate_depth"]

# Largest integrator sub-step of the drag fit's RK4 [s] (drag rate 2 (k/m) |v| <~ 1 /s):
# against the exact plant, 1 s steps stay within 0.7 mm of depth up to u = 460 (0.4 mm
# at 0.5 s), far below a pressure sensor's noise, at half the cost.
MAX_SUBSTEP = 1.0
# Most RK4 sub-steps per sample interval: the drag fit keeps its transients slow enough
# for them (:mod:`drifter.identify.drag`), so the cap only bounds the cost of stray
# trial values.
MAX_SUBSTEPS = 64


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
    ``|u|`` (drag slows anything faster), so the bound holds for the whole run: RK4 stays
    accurate and stable (``h lambda`` well inside its limit of 2.78). At most
    ``MAX_SUBSTEPS``: beyond, a trial value may diverge (the optimiser then rejects it).
    """
    max_dt = max(float(np.max(grids[i].dt)) for i in set(which.tolist()))
    umax = np.array([grids[i].u_max for i in which])
    # The speed at which the quadratic drag balances the largest buoyancy.
    v_max = np.maximum(np.abs(v0), np.sqrt(a * umax / b))
    lam = float(np.max(drag_slope(v_max, b)))
    return min(MAX_SUBSTEPS, max(math.ceil(max_dt / MAX_SUBSTEP - 1e-9),
                                 math.ceil(max_dt * lam - 1e-9), 1))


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

