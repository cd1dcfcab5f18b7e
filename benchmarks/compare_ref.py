"""Per-step compute time of this checkout against another revision, measured side by side.

Run: ``python benchmarks/compare_ref.py [--ref REV] [--rounds 5]``.

The other revision (default ``HEAD~1``; give the previous main's commit) is checked out
into a temporary git worktree. For each controller (MCCMPC with the paper-procedure
settings, rate-mpc with its defaults, on a 10 m dive from the surface, 150 samples on the
exact plant), the two versions run alternately in fresh interpreters (``--rounds`` times
each, BLAS single-threaded), each timing every ``controller.step`` call. Prints the best
median and best p99 per version (the machine is shared: the least disturbed round is the
fairest), and the ratio this / ref of the medians, plus the time of ``import drifter``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Runs inside each interpreter: only API that every revision has (make_controller, Plant.step).
PROBE = r"""
import json, sys, time
t0 = time.perf_counter()
import drifter
import_s = time.perf_counter() - t0
import numpy as np
from drifter.controllers import make_controller
from drifter.params import DrifterParams
from drifter.plant import Plant
name, options = sys.argv[1], json.loads(sys.argv[2])
p = DrifterParams()
ctrl, plant, x = make_controller(name, p, **options), Plant(p), np.zeros(3)
ctrl.reset()
times = []
for k in range(150):
    t1 = time.perf_counter()
    u = ctrl.step(float(k), x, 10.0)
    times.append(time.perf_counter() - t1)
    x = plant.step(x, u, 1.0)
print(json.dumps({"median": float(np.median(times)), "p99": float(np.percentile(times, 99)),
                  "import_s": import_s, "depth": float(x[0])}))
"""

CASES = {"mccmpc": {"Np": 20, "Nc": 8, "R": 0.05}, "rate-mpc": {}}


def _run(src: Path, name: str, options: dict) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", PROBE, name, json.dumps(options)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="HEAD~1", help="the revision to compare with")
    ap.add_argument("--rounds", type=int, default=5, help="alternating runs per version")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        ref_dir = Path(tmp) / "ref"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(ref_dir), args.ref],
                       check=True)
        try:
            sources = {"this": ROOT / "src", "ref": ref_dir / "src"}
            print(f"this checkout vs {args.ref}; 10 m dive, 150 steps; best of {args.rounds} rounds")
            print("| controller | this median ms | ref median ms | this/ref | this p99 ms | ref p99 ms "
                  "| same final depth |")
            print("|---|---|---|---|---|---|---|")
            imports = {"this": [], "ref": []}
            for name, options in CASES.items():
                best = {"this": [], "ref": []}
                for _ in range(args.rounds):
                    for tag, src in sources.items():
                        res = _run(src, name, options)
                        best[tag].append(res)
                        imports[tag].append(res["import_s"])
                med = {tag: min(r["median"] for r in rs) * 1e3 for tag, rs in best.items()}
                p99 = {tag: min(r["p99"] for r in rs) * 1e3 for tag, rs in best.items()}
                same = abs(best["this"][0]["depth"] - best["ref"][0]["depth"]) < 1e-6
                print(f"| {name} | {med['this']:.3f} | {med['ref']:.3f} | {med['this'] / med['ref']:.2f} "
                      f"| {p99['this']:.3f} | {p99['ref']:.3f} | {same} |")
            print(f"\nimport drifter (best): this {min(imports['this']):.3f} s, "
                  f"ref {min(imports['ref']):.3f} s")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(ref_dir)],
                           check=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
