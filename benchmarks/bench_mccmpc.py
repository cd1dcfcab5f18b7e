"""Per-step compute time of MCCMPC (three QPs, DAQP) vs the generic NLP on the same states.

Run: ``python benchmarks/bench_mccmpc.py [--setpoint 10] [--duration 200] [--method ipopt]``.

One MCCMPC dive on the exact plant; at every step the generic NLP
(:class:`drifter.controllers.nlp.ComplementarityNLP`, complementarity as an equality)
solves the same problem from the same state and controller memory. Both times include
building the step's problem (linearization, ZOH, prediction matrices). Prints median
and p99 of each, their ratio, and how often the NLP failed or found a worse cost.
Goals on this machine: MCCMPC median <= 0.3 ms, NLP / MCCMPC >= 30x.

BLAS runs single-threaded (set below unless already set in the environment), as on an
embedded controller: multi-threaded BLAS threads spin after IPOPT's calls and steal the
shared cores from whatever is timed next. The two solvers are timed in separate passes
over the same recorded steps (see :func:`drifter.controllers.nlp.compute_time_comparison`).
"""

from __future__ import annotations

import argparse
import os
import sys

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402  (after the thread settings)

from drifter.experiments.compute_time import compute_time_comparison  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setpoint", type=float, default=10.0, help="dive depth [m]")
    ap.add_argument("--duration", type=float, default=200.0, help="dive length [s] (steps)")
    ap.add_argument("--method", nargs="+", default=["ipopt", "slsqp"], choices=["ipopt", "slsqp"])
    args = ap.parse_args(argv)
    print(f"MCCMPC dive 0 -> {args.setpoint:g} m, {args.duration:g} steps, exact plant; "
          "per-step time = problem build + solve")
    print("| NLP | MCCMPC median ms | MCCMPC p99 ms | NLP median ms | NLP p99 ms | ratio (medians) "
          "| NLP failed | NLP worse cost |")
    print("|---|---|---|---|---|---|---|---|")
    for method in args.method:
        out = compute_time_comparison(args.setpoint, args.duration, method=method)
        ok = out["nlp_ok"]
        worse = ok & (out["cost_nlp"] > out["cost_qp"] + 1e-6 * np.maximum(1.0, out["cost_qp"]))
        print(f"| {method} | {1e3 * out['mccmpc_median_s']:.3f} | {1e3 * out['mccmpc_p99_s']:.3f} "
              f"| {1e3 * out['nlp_median_s']:.3f} | {1e3 * out['nlp_p99_s']:.3f} "
              f"| {out['ratio_median']:.1f}x | {int((~ok).sum())}/{ok.size} "
              f"| {int(worse.sum())}/{int(ok.sum())} |")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
