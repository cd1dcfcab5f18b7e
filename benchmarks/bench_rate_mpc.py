"""Per-step compute time of rate-mpc (one DAQP QP) vs rate-nlp (IPOPT), and settling vs T*.

Run: ``python benchmarks/bench_rate_mpc.py [--setpoints 3 10] [--all]``.

For each setpoint, dives with rate-mpc and with rate-nlp, alternately in this process,
3 times each, on the exact plant; the wall time of every ``controller.step`` (problem
build + solve) is recorded. Prints the best median and best p99 over the repeats of each
(the machine is shared: the best run is the least disturbed), the ratio of the medians,
and the settling times beside the physical limit T*2% (``drifter limits``). With
``--all`` also the rate-mpc settling table for r = 1..10 m.

Goals: rate-mpc median <= 0.5 ms, p99 <= 2 ms, NLP / QP >= 40x at equal
settling; settling <= T*2% + 2 s. BLAS runs single-threaded (set below unless already
set), as on an embedded controller: multi-threaded BLAS threads spin after IPOPT's calls
and steal the shared cores from whatever is timed next. The machine is shared, so the
p99 includes other processes' load; the median is the robust figure.
"""

from __future__ import annotations

import argparse
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from drifter.experiments.rate_study import settling_vs_limit, side_by_side  # noqa: E402
from drifter.report import markdown_table  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setpoints", nargs="+", type=float, default=[3.0, 10.0],
                    help="dive depths for the side-by-side run [m]")
    ap.add_argument("--all", action="store_true", help="also rate-mpc settling for r = 1..10 m")
    args = ap.parse_args(argv)
    rows = side_by_side(args.setpoints)
    print("rate-mpc (QP) vs rate-nlp (IPOPT), same dives, same process; per-step wall time")
    print(markdown_table(rows))
    worst = min(r["ratio_median"] for r in rows)
    print(f"\nsmallest NLP/QP ratio of medians: {worst:.1f}x (goal >= 40x); "
          f"QP median <= {max(r['qp_median_ms'] for r in rows):.3f} ms (goal <= 0.5 ms), "
          f"QP p99 <= {max(r['qp_p99_ms'] for r in rows):.3f} ms (goal <= 2 ms)")
    if args.all:
        table = settling_vs_limit()
        cols = ["r_m", "T_2pct_s", "settling_2pct_s", "margin_2pct_s", "within_2s",
                "within_2s_sampled", "overshoot_pct", "final_error_m", "step_median_ms",
                "step_p99_ms"]
        print("\nrate-mpc dives from the surface beside the limit T*2%")
        print(markdown_table(table, cols))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
