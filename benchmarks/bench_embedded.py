"""The pilot as generated C against the Python pilot: cost per step, and a campaign on the C backend.

Run: ``python benchmarks/bench_embedded.py [--duration 1500] [--runs 40]``.

Prints, each measured in this one run, side by side:

1. For the rate-mpc and mccmpc pilots, on the same recorded readings (a dive to 10 m held
   ``--duration`` s, default sensors): the Python pilot's and the host-built C pilot's
   time per step (median and mean, one core), their ratios (goal >= 20x), and the largest
   difference of their targets.
2. A campaign of ``--runs`` rate-mpc runs of 1,800 s on all cores, ``backend = "c"``
   against ``"python"`` (a quarter as many runs): runs per second, and the time 10,000 such
   runs would take on this machine at that rate (goal <= 15 min on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402  (after the thread settings)

from drifter import embedded  # noqa: E402
from drifter.campaign.runner import run_campaign  # noqa: E402
from drifter.campaign.spec import CampaignSpec  # noqa: E402
from drifter.embedded.readings import record  # noqa: E402
from drifter.pilot import make_pilot  # noqa: E402


def step_times(pilot, readings) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Each step's wall time [s] and target on ``readings``, from a reset."""
    pilot.reset()
    times, targets = [], []
    clock = time.perf_counter
    for t, d, u, r in zip(readings["t"], readings["depth"], readings["actuator"], readings["setpoint"],
                          strict=True):
        start = clock()
        targets.append(pilot.step(float(t), float(d), float(u), float(r)))
        times.append(clock() - start)
    return np.array(times), np.array(targets)


def steps(controller: str, duration: float, root: Path) -> None:
    python = make_pilot(controller)
    readings = record(python, duration=duration)
    c = embedded.load(embedded.export(controller, root / controller))
    tp, up = step_times(python, readings)
    tc, uc = step_times(c, readings)
    ok = np.isfinite(up)
    print(f"{controller:9s} Python median {np.median(tp) * 1e3:6.3f} ms, mean {np.mean(tp) * 1e3:6.3f} ms; "
          f"C median {np.median(tc) * 1e6:5.1f} us, mean {np.mean(tc) * 1e6:5.1f} us; ratio of medians "
          f"{np.median(tp) / np.median(tc):4.0f}x, of means {np.mean(tp) / np.mean(tc):4.0f}x (goal >= 20x); "
          f"largest difference {np.max(np.abs(uc[ok] - up[ok])):.2g} unit")


def campaign(backend: str, runs: int, root: Path) -> float:
    """Runs per second of a campaign of ``runs`` rate-mpc runs of 1,800 s on ``backend``."""
    setpoints = [2.0, 4.0, 6.0, 8.0, 10.0]
    spec = CampaignSpec.from_mapping({"campaign": {
        "controllers": ["rate-mpc"], "setpoints": setpoints, "seeds": -(-runs // len(setpoints)),
        "duration": 1800.0, "backend": backend, "perturb": {"k": 0.2, "k_uF": 0.2}}})
    summary = run_campaign(spec, root / f"campaign_{backend}", new=True)
    rate = summary.ran / summary.elapsed_s
    print(f"campaign, {backend:6s}: {summary.ran} runs of 1800 s on {summary.workers} workers in "
          f"{summary.elapsed_s:6.1f} s: {rate:6.2f} runs/s; 10,000 runs: {10_000 / rate / 60:6.1f} min "
          f"(goal <= 15 min)")
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1500.0)
    parser.add_argument("--runs", type=int, default=40)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        print(f"1. time per pilot step, a dive to 10 m held {args.duration:g} s (one core)")
        for controller in embedded.CONTROLLERS:
            steps(controller, args.duration, root)
        print(f"2. campaigns (load average {os.getloadavg()[0]:.2f})")
        c = campaign("c", args.runs, root)
        python = campaign("python", max(args.runs // 4, 5), root)
        print(f"   C backend {c / python:.1f}x the Python one's runs per second")


if __name__ == "__main__":
    main()
