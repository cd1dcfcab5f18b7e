"""drifter's controllers beside do-mpc, closed on drifter's exact plant: one table from one run.

Run: ``python benchmarks/bench_vs_dompc.py [--horizon 60]`` (needs ``pip install
'drifter[peers]'``).

The dive job (from rest at the surface to 2, 5 and 10 m, 300 s at 1 Hz) is written in
do-mpc as a do-mpc user would (:func:`dompc_mpc`): states depth, velocity and actuator,
input the actuator rate ``w``, the drag ``k v|v|``, the rate bounds ``-k_p <= w`` and
``w <= f(d)`` (the valve's rate, a nonlinear constraint), the end stops, ``d >= 0``, a
quadratic depth cost with a penalty on rate changes, orthogonal collocation, IPOPT.
Its planned rate becomes the target ``x3 + w dt`` (:class:`DoMPC`), which drifter's loop
holds on the exact hybrid plant for one sample, as it holds every drifter controller's.

Columns: set-up time (constructing the controller, cold, in this process: CasADi builds
its NLPs then), per-step compute time (median and 99th percentile over all three dives),
2 % settling time (first sample after which ``|d - r| <= 0.02 r`` to the end, held
>= 100 s; ``inf`` if not) and overshoot (% of the step) per depth, failed solves, and
the lines of user code that build the controller (non-blank, non-comment, docstrings
excluded; for drifter's controllers the one ``make_controller`` line). BLAS runs
single-threaded, as on an embedded computer. The machine is shared: the p99 includes
other processes' load, the median is the robust figure.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import os
import textwrap
import time
from collections.abc import Callable
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from drifter import DrifterParams, make_controller, simulate  # noqa: E402
from drifter.experiments.rate_study import TimedController  # noqa: E402
from drifter.metrics import overshoot, settling_time  # noqa: E402
from drifter.report import markdown_table  # noqa: E402

SETPOINTS = (2.0, 5.0, 10.0)  # dive depths [m]
DURATION = 300.0  # each dive [s]
HOLD = 100.0  # a settled response stays in the band this long before the end [s]
DRIFTER_CONTROLLERS = ("rate-mpc", "mccmpc", "rate-nlp")


# -- the do-mpc user's code -------------------------------------------------------------

def dompc_mpc(p: DrifterParams, horizon: int = 60, dt: float = 1.0):
    """do-mpc's MPC of the dive and its time-varying-parameter template (the setpoint ``r``)."""
    import do_mpc
    from casadi import fabs, sqrt

    model = do_mpc.model.Model("continuous")
    d = model.set_variable("_x", "d")  # depth [m], positive down
    v = model.set_variable("_x", "v")  # velocity [m/s], positive down
    u = model.set_variable("_x", "u")  # actuator [unit], positive sinks
    w = model.set_variable("_u", "w")  # actuator rate [unit/s]: + valve, - pump
    r = model.set_variable("_tvp", "r")  # depth setpoint [m]
    model.set_rhs("d", v)
    model.set_rhs("v", (p.k_uF * u - p.k * v * fabs(v)) / p.m)
    model.set_rhs("u", w)
    model.setup()

    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = horizon
    mpc.settings.t_step = dt
    mpc.settings.store_full_solution = False
    mpc.settings.supress_ipopt_output()
    mpc.set_objective(lterm=(d - r) ** 2, mterm=10 * (d - r) ** 2)
    mpc.set_rterm(w=0.01)
    mpc.bounds["lower", "_x", "d"] = 0.0
    mpc.bounds["lower", "_x", "u"] = p.u_min
    mpc.bounds["upper", "_x", "u"] = p.u_max
    mpc.bounds["lower", "_u", "w"] = -p.k_p
    mpc.set_nl_cons("valve_rate", w - p.k_pq * sqrt(p.k_dp * d + p.dp0), ub=0.0)
    tvp = mpc.get_tvp_template()
    mpc.set_tvp_fun(lambda t_now: tvp)
    mpc.setup()
    return mpc, tvp


class DoMPC:
    """do-mpc's MPC as a drifter controller: its first planned rate ``w`` as the target ``x3 + w dt``."""

    name = "do-mpc"

    def __init__(self, params: DrifterParams, horizon: int = 60, dt: float = 1.0) -> None:
        self.params, self.dt, self.horizon = params, dt, horizon
        self.mpc, self.tvp = dompc_mpc(params, horizon, dt)
        self.solver_failures = 0

    def settings(self) -> dict[str, Any]:
        return {"dt": self.dt, "horizon": self.horizon}

    def reset(self) -> None:
        self.mpc.reset_history()
        self.mpc.u0 = np.zeros((1, 1))
        self.started = False

    def step(self, t: float, x: Any, r: float) -> float:
        self.tvp["_tvp", :, "r"] = r
        x0 = np.asarray(x, dtype=float).reshape(3, 1)
        if not self.started:
            self.mpc.x0 = x0
            self.mpc.set_initial_guess()
            self.started = True
        w = float(self.mpc.make_step(x0)[0, 0])
        self.solver_failures += not self.mpc.solver_stats["success"]
        return float(x[2]) + w * self.dt


# -- drifter's side -----------------------------------------------------------------------

def drifter_controller(name: str, p: DrifterParams):
    """A drifter controller by name: all the user code drifter needs."""
    return make_controller(name, p)


def code_lines(*objects: Callable[..., Any] | type) -> int:
    """Non-blank, non-comment source lines of ``objects``, without their docstrings and ``def`` lines."""
    total = 0
    for obj in objects:
        source = textwrap.dedent(inspect.getsource(obj))
        tree = ast.parse(source)
        skip = {1}  # the def / class line
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                    and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                skip.update(range(body[0].lineno, body[0].end_lineno + 1))
            if isinstance(node, ast.FunctionDef) and node is not tree.body[0]:
                skip.add(node.lineno)
        lines = source.splitlines()
        total += sum(1 for i, line in enumerate(lines, 1)
                     if i not in skip and line.strip() and not line.strip().startswith("#"))
    return total


def _run(name: str, make: Callable[[], Any], lines: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    controller = make()
    setup = time.perf_counter() - t0
    timed = TimedController(controller)
    row: dict[str, Any] = {"controller": name, "setup_ms": round(1e3 * setup, 1)}
    times, failures = [], 0
    for r in SETPOINTS:
        res = simulate(timed, r, DURATION, params=controller.params)
        times += timed.times
        failures += int(np.nansum(res.solver_failures))
        row[f"settling_{r:g}m_s"] = settling_time(res.t, res.depth, r, 0.02, 0.0, hold=HOLD)
        row[f"overshoot_{r:g}m_pct"] = round(overshoot(res.depth, r, 0.0), 2)
    row["step_median_ms"] = round(1e3 * float(np.median(times)), 3)
    row["step_p99_ms"] = round(1e3 * float(np.percentile(times, 99)), 3)
    row["failures"] = failures
    row["user_lines"] = lines
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, default=60, help="do-mpc's horizon [samples of 1 s]")
    args = ap.parse_args(argv)
    p = DrifterParams()
    rows = [_run("do-mpc", lambda: DoMPC(p, args.horizon), code_lines(dompc_mpc, DoMPC))]
    for name in DRIFTER_CONTROLLERS:
        rows.append(_run(name, lambda name=name: drifter_controller(name, p), code_lines(drifter_controller)))
    print(f"dives from rest at the surface to {', '.join(f'{r:g}' for r in SETPOINTS)} m, "
          f"{DURATION:g} s at 1 Hz, drifter's exact plant; do-mpc horizon {args.horizon} s")
    print(markdown_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
