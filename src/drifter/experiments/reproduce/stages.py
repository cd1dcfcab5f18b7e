"""The computations of ``drifter reproduce``, each with the same drifter parameters.

Dives and limits run on all cores, their jobs on one pool; the Fig. 7 tuning procedure runs on all cores; the
compute times are measured last, alone, in a fresh process, so that nothing else loads
the machine while they are timed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from drifter.controllers import make_controller
from drifter.experiments.dives import dive_job, dive_jobs, with_paper
from drifter.experiments.reproduce.config import CONTROLLERS, ReproduceConfig
from drifter.parallel import map_groups, map_jobs
from drifter.params import DrifterParams
from drifter.progress import Progress, report
from drifter.result import Result
from drifter.sensors import Sensors
from drifter.tuning.grid import PAPER_PROCEDURE_PICKS, TUNE_R

__all__ = ["Run", "run_stages"]


@dataclass(frozen=True)
class Run:
    """Everything the report shows, computed for one drifter (``params``).

    Attributes
    ----------
    rows : list of dict
        One metrics row per (controller, setpoint) dive, with the paper's Table 1 beside.
    sensed_rows : list of dict
        The same dives on the default sensors through drifter's EKF pilot (empty if not run).
    results : dict
        ``(controller, r) -> Result`` of every dive.
    limits : list of dict
        The physical limit T* per setpoint (:func:`drifter.limits.limit_table`).
    settings : dict
        Controller -> every effective option it ran with (``settings()``).
    defaults : dict
        Controller -> the library defaults (``settings()`` without options).
    tuning_pick : dict
        What the paper's Sec. IV-B procedure picks for this drifter (Fig. 7).
    tuning_curves : list of (str, Result)
        The responses met along that procedure, the pick last.
    compute : dict
        Fig. 17: per-step compute times of MCCMPC and the NLP on the same states.
    """

    config: ReproduceConfig
    params: DrifterParams
    rows: list[dict[str, Any]]
    sensed_rows: list[dict[str, Any]]
    results: dict[tuple[str, float], Result]
    limits: list[dict[str, Any]]
    settings: dict[str, dict[str, Any]]
    defaults: dict[str, dict[str, Any]]
    tuning_pick: dict[str, Any]
    tuning_curves: list[tuple[str, Result]]
    compute: dict[str, Any]


def run_stages(config: ReproduceConfig, params: DrifterParams, progress: Progress | None) -> Run:
    """Run every stage with ``params``: dives, limits, the tuning procedure, compute times."""
    dt = config.protocol.dt
    dives, sensed, limits = _dives_and_limits(config, params, progress)
    pick, curves = _tuning(config, params, progress)
    report(progress, "compute time (measured alone)", 0, None)
    return Run(
        config=config, params=params,
        rows=with_paper([row for row, _ in dives]),
        sensed_rows=[row for row, _ in sensed],
        results={(row["controller"], row["r_m"]): result for row, result in dives},
        limits=limits,
        settings={name: make_controller(name, params, dt=dt, **PAPER_PROCEDURE_PICKS.get(name, {}))
                  .settings() for name in CONTROLLERS},
        defaults={name: make_controller(name, params, dt=dt).settings() for name in CONTROLLERS},
        tuning_pick=pick, tuning_curves=curves,
        compute=_measure_alone(params, config.compute_duration),
    )


def _dives_and_limits(config: ReproduceConfig, params: DrifterParams, progress: Progress | None) -> tuple[
        list[tuple[dict[str, Any], Result]], list[tuple[dict[str, Any], Result]], list[dict[str, Any]]]:
    """The dives (ideal, and on sensors) and the limits T* per setpoint, their jobs sharing the
    workers (the dearest first: the limits, then the dives on sensors)."""
    from drifter.limits import limit_job, limit_jobs, limit_rows

    sensed = (dataclasses.replace(config.protocol, sensors=Sensors.default(0)),) if config.sensed else ()
    groups = [(limit_job, limit_jobs(config.setpoints, params))]
    groups += [(dive_job, dive_jobs(CONTROLLERS, config.setpoints, params, protocol, PAPER_PROCEDURE_PICKS))
               for protocol in (*sensed, config.protocol)]
    results = map_groups(groups, config.workers, progress, "dives and limits")
    limits = limit_rows(config.setpoints, results[0], params)
    return results[-1], (results[1] if config.sensed else []), limits


def _tuning(config: ReproduceConfig, params: DrifterParams,
            progress: Progress | None) -> tuple[dict[str, Any], list[tuple[str, Result]]]:
    """The paper's Sec. IV-B procedure (dives only, ``Np`` 20..30): its pick and the curves of
    Fig. 7 (the R steps, the Np steps, the final pick)."""
    from drifter.tuning.grid import tune_mccmpc

    best, _, curves = tune_mccmpc(params, TUNE_R, config.tuning_duration, progress, paper=True)
    tag = f"Np={best['Np']} Nc={best['Nc']} R={best['R']:g}"
    final = next(res for label, res in curves if label.startswith("3 ") and label.endswith(tag))
    shown = [c for c in curves if c[0].startswith(("1 ", "2 "))]
    return best, [*shown, (f"final: {tag}", final)]


def _measure_alone(params: DrifterParams, duration: float) -> dict[str, Any]:
    """:func:`~drifter.experiments.compute_time.compute_time_comparison` in a fresh process
    with single-threaded BLAS.

    Multi-threaded BLAS threads keep spinning after each IPOPT call and would be charged
    to the next QP step; the thread count is read when numpy is first imported, hence a
    new (spawned) process.
    """
    single = dict.fromkeys(("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"), "1")
    return map_jobs(_timing_job, [(params, duration)], workers=1, isolate=True, context="spawn",
                    env=single)[0]


def _timing_job(job: tuple[DrifterParams, float]) -> dict[str, Any]:
    from drifter.experiments.compute_time import compute_time_comparison

    params, duration = job
    return compute_time_comparison(duration=duration, params=params,
                                   controller_options=PAPER_PROCEDURE_PICKS["mccmpc"])
