"""Which device ran when: actuator noise, resolution, modes, levels, runs and stretches.

Per interval the device is read from the sign of the actuator change beyond the
flow-sensor noise or resolution (:func:`actuator_noise`, :func:`actuator_quantum`,
:func:`actuator_modes`). The first and last interval of a run and intervals that moved
clearly less than a neighbour are left out (the device may start or stop inside them),
and so are whole runs slower than the device's rate (the upper envelope,
:func:`_full_rate`): in closed-loop logs the actuator reaches its moving target inside
most samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drifter.logs import DrifterLog

__all__ = [
    "GAP_FACTOR",
    "LEVEL_TOL",
    "MIN_LEVEL_TIME",
    "actuator_levels",
    "actuator_modes",
    "actuator_noise",
    "actuator_quantum",
    "depth_noise",
    "split_at_gaps",
]

# Shortest constant-actuator stretch [s] that counts as a level, and the relative
# difference [-] between two levels' magnitudes for them to count as distinct.
MIN_LEVEL_TIME = 20.0
LEVEL_TOL = 0.05
# A time step this many times the median one is a gap: the log is split there (the
# actuator path across it is unknown) and each part gets its own initial state.
GAP_FACTOR = 5.0


def actuator_quantum(log: DrifterLog) -> float:
    """Resolution [unit] of a quantised flow sensor (e.g. 1 for integer counts), else 0.

    The largest ``q = min|du| / n`` (``n = 1..20``) of which every nonzero actuator
    change is a whole multiple; continuous readings have none.
    """
    du = np.abs(np.diff(log.actuator))
    moved = du[du > 1e-9 * max(1.0, float(np.ptp(log.actuator)))]
    if moved.size < 3:
        return 0.0
    for n in range(1, 21):
        q = float(moved.min()) / n
        steps = moved / q
        if bool(np.all(np.abs(steps - np.round(steps)) < 1e-6 + 1e-12 * steps)):
            return q
    return 0.0


def _mad_noise(log: DrifterLog) -> float:
    t, u = log.t, log.actuator
    if u.size < 3:
        return 0.0
    w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
    e = u[1:-1] - ((1.0 - w) * u[:-2] + w * u[2:])
    return float(1.4826 * np.median(np.abs(e - np.median(e))) / math.sqrt(1.5))


def actuator_noise(log: DrifterLog) -> float:
    """Robust estimate of the actuator (flow sensor) noise [unit std].

    Each sample is compared with the straight line through its two neighbours: exact for
    the piecewise-linear actuator except at the few kinks, so the median absolute
    deviation measures white noise (variance 1.5 sigma^2 at uniform sampling). A
    quantised sensor adds its rounding noise ``q / sqrt(12)``
    (:func:`actuator_quantum`), which the median does not see.
    """
    return max(_mad_noise(log), actuator_quantum(log) / math.sqrt(12.0))


def _change_tol(log: DrifterLog, rel_tol: float = 1e-9) -> float:
    """Smallest actuator change [unit] per interval that counts as the device moving:
    beyond 5 sigma of white noise; any change at all of a quantised sensor."""
    scale = max(1.0, float(np.ptp(log.actuator)))
    return max(rel_tol * scale, 5.0 * math.sqrt(2.0) * _mad_noise(log),
               0.5 * actuator_quantum(log))


def _rate_tol(log: DrifterLog) -> float:
    """Change [unit] by which two whole intervals of one run may differ by noise alone
    (5 sigma of white noise, or 1.5 quanta of a quantised sensor)."""
    return max(5.0 * math.sqrt(2.0) * _mad_noise(log), 1.5 * actuator_quantum(log))


def actuator_modes(log: DrifterLog) -> np.ndarray:
    """Which device ran in each interval: +1 valve, -1 pump, 0 idle.

    From the sign of the actuator change beyond the noise (5 sigma of a difference, see
    :func:`actuator_noise`). Where the log has a ``pump``/``valve`` flag saying a device
    ran, the flag decides unless the actuator clearly moved the other way (then the
    interval counts as idle); flags help when the flow sensor is noisy but are never
    required.

    Returns
    -------
    ndarray of int, shape (N - 1,)
    """
    du = np.diff(log.actuator)
    tol = _change_tol(log)
    mode = np.where(du > tol, 1, np.where(du < -tol, -1, 0))
    for flags, sign in ((log.valve, 1), (log.pump, -1)):
        if flags is not None:
            on = flags[:-1] == 1.0
            mode[on & (sign * du >= -tol)] = sign
            mode[on & (sign * du < -tol)] = 0
    return mode


def actuator_levels(logs: Sequence[DrifterLog], surface_tol: float = 0.1) -> list[float]:
    """Distinct magnitudes [unit] of constant actuator outputs held while submerged.

    A level is a stretch of idle intervals of at least ``MIN_LEVEL_TIME`` s with the
    drifter deeper than ``surface_tol`` m and ``u != 0``; magnitudes within ``LEVEL_TOL``
    (relative) of each other count once. Terminal speed ``~ sqrt(|u|)`` is checked only
    across distinct magnitudes.
    """
    found: list[float] = []
    for log in logs:
        mode = actuator_modes(log)
        idle = (mode == 0) & (log.depth[:-1] > surface_tol) & (log.depth[1:] > surface_tol)
        for _, first, last in _runs(idle.astype(int)):
            if log.t[last + 1] - log.t[first] < MIN_LEVEL_TIME:
                continue
            level = float(np.median(np.abs(log.actuator[first : last + 2])))
            if level > 0 and all(abs(level - f) > LEVEL_TOL * max(level, f) for f in found):
                found.append(level)
    return sorted(found)


def split_at_gaps(log: DrifterLog) -> list[DrifterLog]:
    """Parts of ``log`` between time gaps (steps > ``GAP_FACTOR`` x the median step).

    Parts shorter than 5 samples are dropped. A log without gaps is returned as is.
    """
    dt = np.diff(log.t)
    cuts = np.flatnonzero(dt > GAP_FACTOR * np.median(dt)) + 1
    if cuts.size == 0:
        return [log]
    parts = []
    for j, (lo, hi) in enumerate(zip(np.r_[0, cuts], np.r_[cuts, len(log)], strict=True)):
        if hi - lo >= 5:
            pick = {c: (None if getattr(log, c) is None else getattr(log, c)[lo:hi])
                    for c in ("pump", "valve", "velocity", "lines")}
            parts.append(DrifterLog(log.t[lo:hi], log.depth[lo:hi], log.actuator[lo:hi],
                                    name=f"{log.name}#{j + 1}", **pick))
    return parts


def _runs(mode: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of one nonzero mode: ``(sign, first interval, last interval)``."""
    runs = []
    k = 0
    n = mode.size
    while k < n:
        if mode[k] == 0:
            k += 1
            continue
        j = k
        while j + 1 < n and mode[j + 1] == mode[k]:
            j += 1
        runs.append((int(mode[k]), k, j))
        k = j + 1
    return runs


def _partial(log: DrifterLog, mode: np.ndarray, frac: float = 0.9) -> np.ndarray:
    """Intervals of a run that moved clearly less than a neighbour of the same run.

    There the device stopped (reached its target) or started inside the interval, e.g. a
    pump that reached ``u_c`` and was restarted at the next sample. "Clearly": by more
    than ``1 - frac`` of the neighbour's rate and more than the noise allows.
    """
    dt = np.diff(log.t)
    rate = np.abs(np.diff(log.actuator)) / dt
    same_prev = np.r_[False, mode[1:] == mode[:-1]] & (mode != 0)
    same_next = np.r_[mode[:-1] == mode[1:], False] & (mode != 0)
    ref = np.maximum(np.where(same_prev, np.r_[0.0, rate[:-1]], 0.0),
                     np.where(same_next, np.r_[rate[1:], 0.0], 0.0))
    margin = np.maximum((1.0 - frac) * ref, max(_change_tol(log), _rate_tol(log)) / dt)
    return (mode != 0) & (rate < ref - margin)


def _steady_runs(log: DrifterLog, sign: int) -> list[np.ndarray]:
    """Sample indices of each stretch in which the device ``sign`` ran all the time.

    The first and last interval of every run, and any partial interval inside one
    (see :func:`_partial`), are left out: the device may start or stop inside them.
    Every stretch returned has at least one whole interval (two samples).
    """
    mode = actuator_modes(log)
    steady = mode == sign
    steady &= np.r_[False, mode[:-1] == sign] & np.r_[mode[1:] == sign, False]
    steady &= ~_partial(log, mode)
    out = []
    for _, first, last in _runs(steady.astype(int)):
        out.append(np.arange(first, last + 2))  # samples first .. last + 1
    return out


@dataclass
class _Stretch:
    """Samples over which one device ran without a visible stop (see _steady_runs)."""

    t: np.ndarray
    d: np.ndarray
    u: np.ndarray
    noise: float  # actuator noise of its log [unit]

    @property
    def rate(self) -> float:
        """Mean rate of change [unit/s], signed."""
        return float((self.u[-1] - self.u[0]) / (self.t[-1] - self.t[0]))

    @property
    def rate_std(self) -> float:
        """Standard deviation of :attr:`rate` from actuator noise [unit/s]."""
        return math.sqrt(2.0) * self.noise / float(self.t[-1] - self.t[0])


def _stretches(logs: Sequence[DrifterLog], sign: int) -> list[_Stretch]:
    """Steady runs of device ``sign`` that moved the actuator (a valve flagged open that
    passes no oil, ``k_dp d + dp0 <= 0``, tells nothing about its rate)."""
    out = []
    for log in logs:
        noise, tol = actuator_noise(log), _change_tol(log)
        for idx in _steady_runs(log, sign):
            if sign * (log.actuator[idx[-1]] - log.actuator[idx[0]]) > tol:
                out.append(_Stretch(log.t[idx], log.depth[idx], log.actuator[idx], noise))
    return out


def _full_rate(stretches: list[_Stretch], expected: np.ndarray, frac: float) -> list[bool]:
    """Which stretches ran at the full device rate: the upper envelope.

    A device that reaches its target inside every sample (closed-loop logs: the
    controller moves ``u_c`` a little each sample) moves steadily but slower than its
    rate, and no neighbouring interval shows it. The device rate is the fastest
    consistent movement: ``expected`` [unit/s] holds each stretch's rate relative to a
    common coefficient; the reference is the largest ratio less 4 sigma of its noise,
    and a stretch is kept if its ratio plus 4 sigma reaches ``frac`` of it.
    """
    ratio = np.array([abs(s.rate) for s in stretches]) / expected
    spread = np.array([s.rate_std for s in stretches]) / expected
    # 4 sigma below: the largest of many short noisy stretches must not set the bar.
    ref = float(np.max(ratio - 4.0 * spread))
    return list(ratio + 4.0 * spread >= frac * ref)


def depth_noise(logs: Sequence[DrifterLog]) -> float:
    """Robust estimate [m] of the white depth noise pooled over ``logs``: the median
    deviation of each depth from the line through its neighbours (the motion itself
    curves that line by ``a dt^2 / 4``, a few mm in transients and none elsewhere)."""
    dev = []
    for log in logs:
        t, d = log.t, log.depth
        w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
        dev.append(d[1:-1] - ((1.0 - w) * d[:-2] + w * d[2:]))
    e = np.concatenate(dev)
    return float(1.4826 * np.median(np.abs(e - np.median(e))) / math.sqrt(1.5))

