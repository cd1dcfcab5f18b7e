"""The physical limit T*(r): the minimum time to reach a depth under the actuator's rate limits.

For a drifter starting at rest at depth ``d0`` (default the surface: ``d = 0, v = 0,
u = 0``) and a setpoint ``r``, this package computes

* ``T*rest``: the minimum time to come to rest at ``r`` (``d = r, v = 0, u = 0``: the
  state where the drifter can stay, since ``u = 0`` is neutral buoyancy);
* ``T*band`` for a band (2 % or 5 %): the minimum *settling time*, i.e. the earliest
  time ``T1`` after which the drifter stays inside ``|d - r| <= band * |r - d0|`` forever.

Model (exact actuator, paper eq. 1-8; ``docs/model.md``; the laws are
:mod:`drifter.physics`)::

    dd/dt = v,   dv/dt = (k_uF u - k v|v|) / m,   du/dt = w,
    -k_p <= w <= f(d),   u_min <= u <= u_max,   d >= 0.

Every rate in ``[-k_p, f(d)]`` is realisable by one device alone (the valve at a fraction
of its flow, or the pump at a fraction of its time), so the rate bound is exact.

Definition of "enter and stay" (the terminal set)
--------------------------------------------------
A two-phase problem. Phase 1 runs from the start to ``T1`` with no path constraint;
phase 2 starts at ``T1``, keeps ``d`` inside the band and ends at rest (``v = 0, u = 0``)
somewhere in the band, after a free duration ``T2``. The objective is ``T1`` alone. At rest
with neutral buoyancy the drifter stays forever, so every feasible ``x(T1)`` is a state from
which the drifter can remain in the band forever; conversely we assume (and do not prove)
that a state which can remain in the band forever can also come to rest in it, so the
terminal set is not conservative. ``T1`` is then exactly the settling time of the
continuous trajectory in the sense of :func:`drifter.metrics.settling_time` (the last entry
into the band).

Modules
-------
- :mod:`~drifter.limits.model`: the bang-bang right-hand sides both solvers share, the
  checks of a problem, :func:`valve_open_reach_time`;
- :mod:`~drifter.limits.direct`: :func:`solve_direct`, multiple shooting in CasADi/IPOPT;
- :mod:`~drifter.limits.shooting`: :func:`solve_shooting`, bang-bang arcs with exact
  sensitivities (root finding for rest, SLSQP for a band);
- :mod:`~drifter.limits.cache`: the JSON file cache;
- here: :func:`minimum_time` (both solves, cross-checked, cached) and :func:`limit_table`.

:func:`minimum_time` returns the shooting value as ``T`` (exact switching) and the direct one
as ``T_direct``; ``agree`` says whether both converged and agree within ``tol`` (0.1 s by
default), and a disagreement is warned about. Results are deterministic and cached, in
memory and as files (``docs/limits.md``).

Deviations and assumptions: the shooting solve assumes a fixed arc sequence (checked against
the direct solve, which has no such assumption); an arc that drives the actuator into an
end stop goes on at the stop, coasting (dives to 10 m use ``u`` up to about 130 of 460;
below about 48 m the valve fills the bladder to ``u_max`` before the brake). Setpoints and
start depths are within ``[0, max_depth]``, as for :func:`drifter.simulate`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from drifter.limits import cache as _cache
from drifter.limits import direct as _direct
from drifter.limits import shooting as _shooting
from drifter.limits.direct import solve_direct
from drifter.limits.model import check_problem, first_device, valve_open_reach_time
from drifter.limits.result import LimitResult
from drifter.limits.shooting import arcs_from_direct, solve_shooting
from drifter.parallel import map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress

__all__ = [
    "LimitResult",
    "limit_job",
    "limit_jobs",
    "limit_rows",
    "limit_table",
    "minimum_time",
    "solve_direct",
    "solve_shooting",
    "valve_open_reach_time",
]


def minimum_time(
    r: float,
    band: float | None = None,
    params: DrifterParams | None = None,
    d0: float = 0.0,
    tol: float = 0.1,
    cache: bool = True,
) -> LimitResult:
    """The physical limit for one setpoint: direct solve, shooting cross-check, cached.

    Parameters
    ----------
    r : float
        Setpoint [m].
    band : {None, 0.02, 0.05} or float
        ``None``: time to rest at ``r``; a fraction: band-entry (settling) time for the
        band ``|d - r| <= band * |r - d0|``.
    params : DrifterParams, optional
        Paper values by default.
    d0 : float
        Start depth [m], at rest with neutral actuator (default: the surface).
    tol : float
        Cross-check tolerance [s] between the two solvers; beyond it a warning is issued.
    cache : bool
        Read and write the file cache under :func:`drifter.limits.cache.cache_dir` (the
        in-memory cache, one per cache folder, is always used).

    Returns
    -------
    LimitResult

    Raises
    ------
    ValueError
        For an undefined or unreachable limit (see :func:`drifter.limits.model.check_problem`).
    """
    p = params or DrifterParams()
    r, d0 = float(r) + 0.0, float(d0) + 0.0  # + 0.0: -0.0 is 0.0, in the key too
    band = None if band is None else float(band)
    check_problem(r, band, d0, p)
    # The folder is part of the memory key: pointing DRIFTER_CACHE_DIR elsewhere gives
    # that folder's entries, and a limit computed before is written there too.
    folder = str(_cache.cache_dir()) if cache else None
    return _minimum_time_cached(r, band, p, d0, float(tol), folder)


def _request(r: float, band: float | None, p: DrifterParams, d0: float, tol: float) -> dict[str, Any]:
    """Everything a limit depends on, as JSON data (the file cache adds its format and the version)."""
    return {"r": r, "band": band, "d0": d0, "tol": tol, "params": p.to_dict(),
            "direct": dataclasses.asdict(_direct.SETTINGS),
            "shooting": dataclasses.asdict(_shooting.SETTINGS)}


@functools.lru_cache(maxsize=256)
def _minimum_time_cached(r: float, band: float | None, p: DrifterParams, d0: float,
                         tol: float, folder: str | None) -> LimitResult:
    if folder is None:
        return _compute(r, band, p, d0, tol)
    request = _request(r, band, p, d0, tol)
    found = _cache.load(request, LimitResult.from_dict, Path(folder))
    if found is not None:
        return found
    result = _compute(r, band, p, d0, tol)
    _cache.store(request, result.to_dict(), Path(folder))
    return result


def _compute(r: float, band: float | None, p: DrifterParams, d0: float, tol: float) -> LimitResult:
    direct = solve_direct(r, band, p, d0)
    first = first_device(r, d0)
    guess = arcs_from_direct(direct, first, 3 if band is None else 5, p)
    shoot = solve_shooting(r, band, p, d0, guess=guess)
    agree = bool(direct["success"] and shoot["success"] and abs(shoot["T"] - direct["T"]) <= tol)
    if not agree:
        warnings.warn(
            f"physical limit r={r} band={band} d0={d0}: direct {direct['T']:.3f} s "
            f"(converged: {direct['success']}) and shooting {shoot['T']:.3f} s "
            f"(converged: {shoot['success']}) disagree beyond {tol} s", stacklevel=4)
    return LimitResult(
        r=r, band=band, d0=d0, T=float(shoot["T"]), T_direct=float(direct["T"]), agree=agree,
        t=direct["t"], x=direct["x"], u_rate=direct["u_rate"], arcs=shoot["arcs"],
        T_end=float(shoot["T_end"]),
    )


_BANDS = (("rest", None), ("2pct", 0.02), ("5pct", 0.05))


def limit_job(job: tuple[float, float | None, DrifterParams, float]) -> LimitResult:
    """One job of :func:`limit_jobs`: its limit (cached)."""
    r, band, p, d0 = job
    return minimum_time(r, band, p, d0)


def limit_table(
    setpoints: Sequence[float] = tuple(range(1, 11)),
    params: DrifterParams | None = None,
    d0: float = 0.0,
    progress: Progress | None = None,
    workers: int = 1,
) -> list[dict[str, Any]]:
    """The limits for several setpoints, one row each.

    Parameters
    ----------
    setpoints : sequence of float
        Setpoints [m].
    params : DrifterParams, optional
    d0 : float
        Start depth [m].
    progress : Progress, optional
        Told of every limit done.
    workers : int
        Processes for the limits not yet cached (each writes its own cache file; the
        results do not depend on the number of workers).

    Returns
    -------
    list of dict
        ``r_m``, ``T_rest_s``, ``T_2pct_s``, ``T_5pct_s`` (shooting), the direct values
        ``*_direct_s``, ``agree`` (all three cross-checks within 0.1 s) and
        ``valve_open_reach_s`` (the first time ``r`` is reached with the valve wide open from
        the surface; dives only).
    """
    jobs = limit_jobs(setpoints, params, d0)
    return limit_rows(setpoints, map_jobs(limit_job, jobs, workers, progress, "limits"), params, d0)


def limit_jobs(setpoints: Sequence[float], params: DrifterParams | None = None,
               d0: float = 0.0) -> list[tuple[float, float | None, DrifterParams, float]]:
    """The jobs of :func:`limit_table` for :func:`limit_job`, to run beside other jobs.

    Raises ``ValueError`` for a setpoint out of range, before any work starts.
    """
    p = params or DrifterParams()
    jobs = [(float(r), band, p, float(d0)) for r in setpoints for _, band in _BANDS]
    for r, band, _, start in jobs:
        check_problem(r, band, start, p)
    return jobs


def limit_rows(setpoints: Sequence[float], results: Sequence[LimitResult],
               params: DrifterParams | None = None, d0: float = 0.0) -> list[dict[str, Any]]:
    """The rows of :func:`limit_table` from the results of its :func:`limit_jobs` (in their order)."""
    p = params or DrifterParams()
    rows = []
    for k, r in enumerate(setpoints):
        res = {key: results[3 * k + j] for j, (key, _) in enumerate(_BANDS)}
        row: dict[str, Any] = {"r_m": float(r)}
        row.update({f"T_{key}_s": v.T for key, v in res.items()})
        row.update({f"T_{key}_direct_s": v.T_direct for key, v in res.items()})
        row["agree"] = all(v.agree for v in res.values())
        row["valve_open_reach_s"] = valve_open_reach_time(r, p) if d0 == 0.0 else math.nan
        rows.append(row)
    return rows
