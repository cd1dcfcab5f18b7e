"""The compute-time comparison of paper Fig. 17: MCCMPC's three QPs against a generic NLP.

Both solve the same MCCMPC step problems, from the same states and controller memory,
recorded along one MCCMPC dive on the exact plant.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from drifter.controllers.mccmpc import MCCMPC
from drifter.controllers.nlp import ComplementarityNLP
from drifter.metrics import timing_statistics
from drifter.params import DrifterParams
from drifter.progress import Progress, report
from drifter.runs import RunSpec, execute

__all__ = ["compute_time_comparison"]


class _Timed:
    """MCCMPC in the loop, each step timed (problem build + three cases), its state and memory kept."""

    def __init__(self, ctrl: MCCMPC, out: dict[str, np.ndarray]) -> None:
        self.ctrl, self.out = ctrl, out
        self.name, self.params, self.dt = ctrl.name, ctrl.params, ctrl.dt
        self.steps: list[tuple[np.ndarray, Any]] = []

    def reset(self) -> None:
        """The controller is fresh (warmed up on a solve it did not commit)."""

    def step(self, t: float, x: np.ndarray, r: float) -> float:
        ctrl, k = self.ctrl, len(self.steps)
        x = np.array(x, dtype=float)
        memory = ctrl.memory()
        t0 = time.perf_counter()
        sol = ctrl.solve(ctrl.problem(x, r))
        t1 = time.perf_counter()
        self.steps.append((x, memory))
        ctrl.commit(x, sol)
        self.out["t"][k], self.out["mccmpc_s"][k] = t, t1 - t0
        self.out["cost_qp"][k] = min(sol.costs.values())
        return sol.u_c


def compute_time_comparison(
    setpoint: float = 10.0,
    duration: float = 120.0,
    params: DrifterParams | None = None,
    method: str = "ipopt",
    controller_options: dict[str, Any] | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Per-step compute time of MCCMPC (three QPs) and of the NLP on the same states.

    MCCMPC drives the exact plant from rest at the surface to ``setpoint``; every step
    is timed (problem build + three cases) and its state and controller memory are
    recorded. Then, for each recorded step, the NLP solves the same
    :class:`StepProblem`, rebuilt from the same state and memory, timed the same way
    (problem build + solve). The two are timed in separate passes over the same steps
    so that neither solver's leftovers (caches, BLAS threads spinning after IPOPT) land
    in the other's timings.

    Returns
    -------
    dict
        ``t`` (s, sample times), ``mccmpc_s`` and ``nlp_s`` (per-step seconds),
        ``cost_qp``, ``cost_nlp`` (m^2), ``nlp_ok`` (bool array), and the summary
        ``mccmpc_median_s``, ``mccmpc_p99_s``, ``nlp_median_s``, ``nlp_p99_s``,
        ``ratio_median`` (NLP / MCCMPC median), ``method``.
    """
    params = params or DrifterParams()
    ctrl = MCCMPC(params, **(controller_options or {}))
    nlp = ComplementarityNLP(ctrl.Nc, method)
    n = int(round(duration / ctrl.dt))
    out = {k: np.zeros(n) for k in ("t", "mccmpc_s", "nlp_s", "cost_qp", "cost_nlp")}
    out["nlp_ok"] = np.zeros(n, dtype=bool)
    # One untimed call of each first: caches, lazy imports and CasADi's first-call setup.
    x = np.zeros(3)
    nlp.solve(ctrl.problem(x, setpoint))
    ctrl.solve(ctrl.problem(x, setpoint))
    timed = _Timed(ctrl, out)
    execute(RunSpec(timed, setpoint, n * ctrl.dt, params, x0=(0.0, 0.0, 0.0), dt=ctrl.dt))
    steps = timed.steps
    for k, (x, memory) in enumerate(steps):
        ctrl.restore(memory)
        t0 = time.perf_counter()
        nsol = nlp.solve(ctrl.problem(x, setpoint))
        t1 = time.perf_counter()
        out["nlp_s"][k] = t1 - t0
        out["cost_nlp"][k], out["nlp_ok"][k] = nsol.cost, nsol.ok
        report(progress, "NLP on the same steps", k + 1, n)
    for name in ("mccmpc", "nlp"):
        stats = timing_statistics(out[f"{name}_s"])
        out[f"{name}_median_s"], out[f"{name}_p99_s"] = stats["median_s"], stats["p99_s"]
    out["ratio_median"] = out["nlp_median_s"] / out["mccmpc_median_s"]
    out["method"] = method
    return out
