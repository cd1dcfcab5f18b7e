"""Campaign runner: throughput against the single-run cost, Dask scaling, memory, kill and resume.

Run: ``python benchmarks/bench_campaign.py [--runs 120] [--dask-runs 60] [--memory-runs 10000]
[--kill-runs 1000]``.

Prints, each measured in this one run, side by side:

1. MCCMPC dives of 800 s (the spec's defaults: EKF pilot with the hold on the default
   sensors, plant ``k`` and ``k_uF`` 20 % off): the cost of one run alone in this process,
   the campaign's throughput on all cores (runs/s and runs/s/core), the runner's overhead
   and the time 10,000 such runs take. Goals: <= 15 min for 10,000 runs, overhead <= 5 %.
   Each in wall-clock time (what this machine gave, shared as it may be: the load average
   is printed) and in CPU time (what the runs and the runner cost, whoever else runs: the
   workers' CPU per run against a run's alone, the runner process's CPU against the
   workers'), from which the time on idle cores follows.
2. The same spec on a Dask ``local:1`` and ``local:2`` cluster: the throughput ratio
   (cluster start-up excluded). Goal >= 1.8x. Beside it, what the machine gives two
   processes at that time (a pure-Python loop on two processes against one): no runner
   scales past that.
3. The runner's peak memory (resident set) over a campaign of 10,000 short runs, in a
   process of its own. Goal < 500 MB.
4. A 1,000-run campaign killed with SIGKILL (the runner and its workers) at three random
   moments, each after the run has committed a batch, and resumed: the rows at each kill,
   and at the end exactly 1,000 unique, valid rows.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402  (after the thread settings)

from drifter.campaign.execute import METRICS, run_one  # noqa: E402
from drifter.campaign.runner import run_campaign  # noqa: E402
from drifter.campaign.spec import CampaignSpec  # noqa: E402
from drifter.campaign.store import read_results  # noqa: E402
from drifter.io import write_toml  # noqa: E402
from drifter.parallel import cpu_count, map_jobs  # noqa: E402

PERTURB = {"k": 0.2, "k_uF": 0.2}


def mccmpc_spec(runs: int) -> CampaignSpec:
    """``runs`` MCCMPC dives of 800 s (setpoints 2..10 m, as many seeds as it takes)."""
    setpoints = [2.0, 4.0, 6.0, 8.0, 10.0]
    seeds = -(-runs // len(setpoints))
    return CampaignSpec.from_mapping({"campaign": {"controllers": ["mccmpc"], "setpoints": setpoints,
                                                   "seeds": seeds, "duration": 800.0, "perturb": PERTURB}})


def spin(n: int) -> float:
    """Wall time [s] of ``n`` iterations of a pure-Python loop."""
    start = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - start


def machine_speedup(cores: int, n: int = 10_000_000) -> float:
    """How many times faster ``cores`` processes do ``cores`` loops than one process does one
    after the other: what this machine gives to parallel work right now (``cores`` if idle)."""
    alone = spin(n)
    start = time.perf_counter()
    map_jobs(spin, [n] * cores, workers=cores)
    return cores * alone / (time.perf_counter() - start)


def cpu(who: int) -> float:
    """CPU time [s], user and system, of this process or of its ended children."""
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def throughput(spec: CampaignSpec, folder: Path, single: float, **where: object) -> dict[str, float]:
    """A campaign's wall-clock and CPU figures (its workers are ended children when it returns)."""
    runner0, workers0 = cpu(resource.RUSAGE_SELF), cpu(resource.RUSAGE_CHILDREN)
    summary = run_campaign(spec, folder, new=True, **where)
    runner, workers = cpu(resource.RUSAGE_SELF) - runner0, cpu(resource.RUSAGE_CHILDREN) - workers0
    busy = sum(read_results(folder).column("wall_s").to_pylist())
    rate, capacity = summary.ran / summary.elapsed_s, summary.elapsed_s * summary.workers
    return {"runs": summary.ran, "workers": summary.workers, "elapsed_s": summary.elapsed_s, "rate": rate,
            "per_core": rate / summary.workers, "idle": 1.0 - busy / capacity,
            "efficiency": rate / summary.workers * single, "cpu_per_run": workers / summary.ran,
            "runner_cpu": runner / (runner + workers), "cpu_total_per_run": (runner + workers) / summary.ran}


def single_cost(spec: CampaignSpec, n: int) -> tuple[float, float]:
    """Mean wall and CPU time [s] of ``n`` of the spec's runs (spread over it), one by one here."""
    runs = spec.runs()
    walls, cpus = [], []
    for run in runs[:: max(1, len(runs) // n)][:n]:
        start = time.process_time()
        walls.append(run_one(spec, run)[0]["wall_s"])
        cpus.append(time.process_time() - start)
    return float(np.mean(walls)), float(np.mean(cpus))


def cli(spec_path: Path, folder: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "drifter.cli", "campaign", str(spec_path), "--out", str(folder), "--quiet",
            *extra]


def memory(root: Path, runs: int) -> tuple[float, float, float]:
    """Peak resident memory [MB] of the runner and of its largest worker, and the wall time [s]."""
    spec_path = root / "memory.toml"
    write_toml(spec_path, {"campaign": {"controllers": ["pid"], "setpoints": [3.0], "seeds": runs,
                                        "duration": 30.0, "window": 10.0, "estimator": "none",
                                        "perturb": PERTURB}})
    argv = cli(spec_path, root / "memory")[3:]
    code = ("import resource, sys\nfrom drifter.cli import main\n"
            f"rc = main({argv!r})\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\nsys.exit(rc)\n")
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    elapsed = time.perf_counter() - start
    runner_kb, worker_kb = map(int, out.split()[-2:])
    if len(read_results(root / "memory")) != runs:
        raise SystemExit("the memory campaign did not end with every run")
    return runner_kb / 1024, worker_kb / 1024, elapsed


def kill_and_resume(root: Path, runs: int, kills: int, rng: random.Random) -> list[int]:
    """Rows committed after each SIGKILL; the last entry: rows after the final, uninterrupted run."""
    spec_path = root / "kill.toml"
    write_toml(spec_path, {"campaign": {"controllers": ["pid"], "setpoints": [2.0, 5.0, 8.0, 10.0],
                                        "seeds": runs // 4, "duration": 100.0, "window": 30.0,
                                        "perturb": PERTURB}})
    folder = root / "kill"
    counts = []
    parts = folder / "results.parquet"
    for _ in range(kills):
        before = len(list(parts.glob("part-*.parquet")))
        proc = subprocess.Popen(cli(spec_path, folder), start_new_session=True)
        # past the start-up (a kill there tests nothing): once a batch of this run is committed,
        # a random moment within the next 3 s, between commits or in the middle of one
        while len(list(parts.glob("part-*.parquet"))) <= before and proc.poll() is None:
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 3.0))
        with contextlib.suppress(ProcessLookupError):  # it may have finished first: nothing to kill
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        counts.append(_rows(folder))
    subprocess.run(cli(spec_path, folder), check=True, stdout=subprocess.DEVNULL)
    counts.append(_rows(folder))
    spec = CampaignSpec.load(spec_path)
    rows = read_results(folder).to_pylist()
    ids = [row["run_id"] for row in rows]
    valid = all(row["status"] == "ok" and all(row[m] is not None for m in METRICS) for row in rows)
    if not (len(ids) == len(set(ids)) == runs and set(ids) == {r.run_id for r in spec.runs()} and valid):
        raise SystemExit(f"kill/resume: {len(ids)} rows, {len(set(ids))} unique, valid={valid}")
    return counts


def _rows(folder: Path) -> int:
    try:
        return len(read_results(folder))
    except ValueError:  # nothing committed yet
        return 0


def print_local(local: dict[str, float], single: float, single_cpu: float, cores: int) -> None:
    """Section 1: wall clock as measured, CPU time, the 10,000-run time."""
    n, w, per_run = local["runs"], local["workers"], local["cpu_per_run"]
    print(f"## 1. MCCMPC, 800 s dives, {cores} cores")
    print(f"single run alone: {single:.3f} s wall, {single_cpu:.3f} s CPU ({1 / single:.2f} runs/s a core)")
    print(f"campaign of {n} runs on {w} workers, wall clock: {local['elapsed_s']:.1f} s, {local['rate']:.2f} "
          f"runs/s, {local['per_core']:.2f} runs/s/core (= {local['efficiency']:.0%} of the single-run rate);"
          f" workers idle {local['idle']:.1%}")
    print(f"CPU time: {per_run:.3f} s a run in the workers ({per_run / single_cpu - 1:+.1%} against a run "
          f"alone), {1 / per_run:.2f} runs/s/core; runner overhead {local['runner_cpu']:.1%} of the "
          f"campaign's CPU (goal <= 5 %: {'met' if local['runner_cpu'] <= 0.05 else 'missed'})")
    measured = 10_000 / local["rate"] / 60
    idle = 10_000 * local["cpu_total_per_run"] / cores / 60
    print(f"10,000 runs: {measured:.1f} min at the throughput measured on this machine as shared; "
          f"{idle:.1f} min on {cores} idle cores from the CPU per run, runner included "
          f"(goal <= 15 min: {'met' if idle <= 15 else 'missed'} on idle cores)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=120, help="MCCMPC runs of the throughput campaign")
    ap.add_argument("--single", type=int, default=8, help="runs timed alone for the single-run cost")
    ap.add_argument("--dask-runs", type=int, default=60, help="MCCMPC runs of each Dask campaign")
    ap.add_argument("--memory-runs", type=int, default=10_000, help="runs of the memory campaign")
    ap.add_argument("--kill-runs", type=int, default=1000, help="runs of the kill/resume campaign")
    ap.add_argument("--seed", type=int, default=1, help="seed of the kill moments")
    args = ap.parse_args(argv)
    root = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    cores = cpu_count()
    # the machine may be shared: its load says how far the timings can be trusted
    print("load average (1, 5, 15 min) at the start: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))

    # a campaign's one-time start (imports of the Parquet writer's helpers): not a per-run cost
    run_campaign(mccmpc_spec(1), root / "warm-up", workers=1)
    spec = mccmpc_spec(args.runs)
    single, single_cpu = single_cost(spec, args.single)
    local = throughput(spec, root / "local", single)
    print_local(local, single, single_cpu, cores)
    print(f"this machine's own speedup of {cores} processes over one now: {machine_speedup(cores):.2f}x")
    sys.stdout.flush()

    dask_spec = mccmpc_spec(args.dask_runs)
    before = machine_speedup(2)
    one = throughput(dask_spec, root / "dask1", single, dask="local:1")
    two = throughput(dask_spec, root / "dask2", single, dask="local:2")
    after = machine_speedup(2)
    ratio = two["rate"] / one["rate"]
    print(f"\n## 2. Dask, {args.dask_runs} MCCMPC runs")
    print(f"local:1 {one['rate']:.2f} runs/s, local:2 {two['rate']:.2f} runs/s: {ratio:.2f}x "
          f"(goal >= 1.8x: {'met' if ratio >= 1.8 else 'missed'}); CPU a run {one['cpu_per_run']:.3f} s, "
          f"{two['cpu_per_run']:.3f} s")
    print(f"this machine's own speedup of two processes over one (a pure-Python loop), before and "
          f"after: {before:.2f}x, {after:.2f}x (2.00x on idle cores); load average now "
          f"{os.getloadavg()[0]:.1f}")
    sys.stdout.flush()

    runner_mb, worker_mb, elapsed = memory(root, args.memory_runs)
    print(f"\n## 3. Memory, {args.memory_runs:,} runs (PID, 30 s) in {elapsed:.0f} s")
    print(f"runner peak RSS {runner_mb:.0f} MB (goal < 500 MB: {'met' if runner_mb < 500 else 'missed'}); "
          f"largest worker {worker_mb:.0f} MB")
    sys.stdout.flush()

    counts = kill_and_resume(root, args.kill_runs, 3, random.Random(args.seed))
    print(f"\n## 4. Kill -9 and resume, {args.kill_runs:,} runs (PID, EKF pilot, 100 s)")
    print(f"rows after each of 3 kills: {counts[:-1]}; after resuming: {counts[-1]} unique, valid rows "
          f"(goal: exactly {args.kill_runs:,}: {'met' if counts[-1] == args.kill_runs else 'missed'})")
    print("\nload average (1, 5, 15 min) at the end: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
