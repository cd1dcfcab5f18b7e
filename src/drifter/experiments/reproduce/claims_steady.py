"""The paper's claims about the steady state, the overshoot and the compute time."""

from __future__ import annotations

import numpy as np

from drifter.experiments.paper import (
    PAPER_CONTROLLERS,
    PAPER_FLUCTUATION_M,
    PAPER_MCCMPC_STEP_S,
    PAPER_NLP_FACTOR_MIN,
    PAPER_OVERSHOOT_PCT,
    PAPER_RMSE,
)
from drifter.experiments.reproduce.config import EXTRA_CONTROLLERS
from drifter.experiments.reproduce.verdicts import (
    CONTRADICTED,
    NOT_COMPARABLE,
    NOT_COMPARABLE_VERDICT,
    NOT_REPRODUCED,
    OFF_MAX,
    REPRODUCED,
    Evidence,
    Verdict,
    mm,
)
from drifter.tuning.grid import OVERSHOOT_OK

__all__ = ["STEADY_CLAIMS"]

OTHERS = PAPER_CONTROLLERS[1:]
# Overshoot claims are matched within this many percentage points of the step.
OVERSHOOT_PP = 5.0


def _relative(ev: Evidence, key: str, best: str, rivals: tuple[str, ...], lower: bool = True
              ) -> tuple[str, dict[str, list[float]]]:
    """Is ``best``'s ``key`` below (``lower``) or above every rival's at every depth run?

    Returns the verdict (contradicted: one rival beats it at every depth) and, per rival,
    the depths where it beats ``best``.
    """
    sign = 1.0 if lower else -1.0
    beats = {name: [r for r in ev.setpoints
                    if sign * ev.value(name, r, key) < sign * ev.value(best, r, key)] for name in rivals}
    n = len(ev.setpoints)
    if not any(beats.values()):
        return REPRODUCED, beats
    return (CONTRADICTED if any(len(rs) == n for rs in beats.values()) else NOT_REPRODUCED), beats


def _mean(ev: Evidence, name: str, key: str) -> float:
    return float(np.mean([ev.value(name, r, key) for r in ev.setpoints]))


def smallest_rmse(ev: Evidence) -> Verdict:
    claim = "MCCMPC has the smallest steady-state RMSE of the four (Sec. IV-C-2, Table 1)"
    rule = ("on our dives, strict comparison: reproduced if MCCMPC's RMSE is below PID's, MPC's and "
            "DOBC's at every depth; contradicted if one of them is below MCCMPC's at every depth; "
            "otherwise not reproduced")
    verdict, beats = _relative(ev, "steady_rmse_m", "mccmpc", OTHERS)
    n = len(ev.setpoints)
    mean = {name: _mean(ev, name, "steady_rmse_m") for name in (*PAPER_CONTROLLERS, *EXTRA_CONTROLLERS)}
    parts = ["mean RMSE " + ", ".join(f"{name} {mm(v)}" for name, v in mean.items())]
    parts += [f"{name} below MCCMPC at {len(rs)} of {n} depths (x{mean[name] / mean['mccmpc']:.2g} "
              "of MCCMPC's mean)" for name, rs in beats.items() if rs]
    return Verdict(claim, verdict, "; ".join(parts), rule)


def _paper_rmse_range(name: str) -> str:
    values = [row[name] * 1e3 for row in PAPER_RMSE.values()]
    return f"{min(values):.3g}-{max(values):.3g} mm"


def rmse_values(ev: Evidence) -> Verdict:
    ranges = ", ".join(f"{name.upper()} {_paper_rmse_range(name)}" for name in PAPER_CONTROLLERS)
    claim = f"Table 1's steady-state RMSE values: {ranges} (Sec. IV-C-3)"
    rs = ev.paper_setpoints
    if not rs:
        return Verdict(claim, NOT_COMPARABLE_VERDICT, "no setpoint of Table 1 run", NOT_COMPARABLE)
    parts = [f"{name}: ours {mm(np.mean([ev.value(name, r, 'steady_rmse_m') for r in rs]))}, paper "
             f"{mm(np.mean([PAPER_RMSE[int(r)][name] for r in rs]))}" for name in PAPER_CONTROLLERS]
    return Verdict(claim, NOT_COMPARABLE_VERDICT, "mean over the depths run: " + "; ".join(parts),
                   NOT_COMPARABLE)


def fluctuation_values(ev: Evidence) -> Verdict:
    stated = [(name, float(r), amp) for r, row in PAPER_FLUCTUATION_M.items() for name, amp in row.items()]
    claim = "Steady fluctuation " + ", ".join(f"{n} +-{a * 1e3:g} mm at {r:g} m" for n, r, a in stated) + \
        " (Sec. IV-C-2)"
    parts = [f"{name} at {r:g} m: +-{mm(ev.value(name, r, 'steady_p2p_m') / 2)} (paper +-{mm(amp)})"
             for name, r, amp in stated if (name, r) in ev.rows]
    return Verdict(claim, NOT_COMPARABLE_VERDICT, "; ".join(parts) or "r = 3 m and 10 m not run",
                   NOT_COMPARABLE + "; half the peak-to-peak over the steady window is shown")


def pid_fluctuates_most(ev: Evidence) -> Verdict:
    claim = "PID fluctuates more at the setpoint than MCCMPC, MPC and DOBC (Sec. IV-C-2, at 3 m and 10 m)"
    rule = ("on our dives at the depths the paper names, strict comparison of the steady peak-to-peak: "
            "reproduced if PID's exceeds MCCMPC's, MPC's and DOBC's at each; contradicted if MCCMPC's "
            "exceeds PID's at each; otherwise not reproduced")
    rs = [float(r) for r in PAPER_FLUCTUATION_M if ("pid", float(r)) in ev.rows]
    if not rs:
        return Verdict(claim, NOT_REPRODUCED, "r = 3 m and 10 m not run", rule)
    p2p = {(name, r): ev.value(name, r, "steady_p2p_m") for name in PAPER_CONTROLLERS for r in rs}
    most = all(p2p["pid", r] > p2p[name, r] for name in OTHERS[1:] + ("mccmpc",) for r in rs)
    reversed_ = all(p2p["mccmpc", r] > p2p["pid", r] for r in rs)
    verdict = REPRODUCED if most else (CONTRADICTED if reversed_ else NOT_REPRODUCED)
    parts = [f"{r:g} m: " + ", ".join(f"{name} {mm(p2p[name, r])}" for name in PAPER_CONTROLLERS) for r in rs]
    return Verdict(claim, verdict, "steady peak-to-peak " + "; ".join(parts), rule)


def overshoot_values(ev: Evidence) -> Verdict:
    stated = [(name, float(r), pct) for r, row in PAPER_OVERSHOOT_PCT.items() for name, pct in row.items()]
    claim = "Overshoot " + "; ".join(
        f"{r:g} m: " + ", ".join(f"{n} {p:g} %" for n, rr, p in stated if rr == r)
        for r in dict.fromkeys(r for _, r, _ in stated)) + " (Sec. IV-C-2; 0: 'without any clear overshoots')"
    rule = (f"reproduced if every stated overshoot is matched within {OVERSHOOT_PP:g} percentage points "
            f"and a factor {OFF_MAX:g}, a stated 0 by at most {OVERSHOOT_OK:g} % (the tuning procedure's "
            "'acceptable' overshoot); otherwise not reproduced")
    parts, ok = [], True
    for name, r, pct in stated:
        if (name, r) not in ev.rows:
            continue
        ours = ev.value(name, r, "overshoot_pct")
        match = ours <= OVERSHOOT_OK if pct == 0 else (
            abs(ours - pct) <= OVERSHOOT_PP and pct / OFF_MAX <= ours <= pct * OFF_MAX)
        ok &= match
        parts.append(f"{name} {r:g} m: {ours:.3g} % (paper {pct:g} %{'' if match else ', off'})")
    verdict = REPRODUCED if ok and parts else NOT_REPRODUCED
    return Verdict(claim, verdict, "; ".join(parts) or "r = 3 m and 10 m not run", rule)


def least_overshoot(ev: Evidence) -> Verdict:
    claim = "MCCMPC overshoots less than PID, MPC and DOBC (Sec. IV-C-3)"
    rule = ("on our dives, strict comparison: reproduced if MCCMPC's overshoot is below PID's, MPC's and "
            "DOBC's at every depth; contradicted if one of them is below MCCMPC's at every depth; "
            "otherwise not reproduced")
    verdict, beats = _relative(ev, "overshoot_pct", "mccmpc", OTHERS)
    n = len(ev.setpoints)
    parts = ["mean overshoot " + ", ".join(f"{name} {_mean(ev, name, 'overshoot_pct'):.3g} %"
                                           for name in PAPER_CONTROLLERS)]
    parts += [f"{name} below MCCMPC at {len(rs)} of {n} depths" for name, rs in beats.items() if rs]
    return Verdict(claim, verdict, "; ".join(parts), rule)


def compute_ratio(ev: Evidence) -> Verdict:
    c = ev.compute
    factor = PAPER_NLP_FACTOR_MIN
    claim = (f"A generic NLP solver takes more than {factor:g}x as long per step as the three QPs "
             "(Sec. IV-C-4, Fig. 17)")
    rule = (f"the paper states a lower bound: reproduced if the median NLP / three-QP compute time per "
            f"step on the same states exceeds {factor:g}; contradicted if below 1; otherwise not reproduced. "
            f"Absolute times are not compared (the paper: {PAPER_MCCMPC_STEP_S:g} s per MCCMPC step in "
            "MATLAB on an Intel i5-4200U)")
    ratio_ = c["ratio_median"]
    verdict = REPRODUCED if ratio_ > factor else (CONTRADICTED if ratio_ < 1 else NOT_REPRODUCED)
    return Verdict(claim, verdict,
                   f"MCCMPC median {c['mccmpc_median_ms']:.3g} ms (p99 {c['mccmpc_p99_ms']:.3g} ms), "
                   f"NLP ({c['method']}) median {c['nlp_median_ms']:.3g} ms: ratio {ratio_:.3g}x", rule)


STEADY_CLAIMS = (smallest_rmse, rmse_values, fluctuation_values, pid_fluctuates_most,
                 overshoot_values, least_overshoot, compute_ratio)
