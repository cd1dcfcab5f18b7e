"""The paper's claims about settling time, judged on our dives and the physical limit."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drifter.experiments.paper import (
    PAPER_CONTROLLERS,
    PAPER_FACTORS,
    PAPER_SETTLING,
    PAPER_TIME_RESOLUTION_S,
)
from drifter.experiments.reproduce.verdicts import (
    CLOSE,
    CONTRADICTED,
    NOT_REPRODUCED,
    REPRODUCED,
    Evidence,
    Verdict,
    close,
    depths,
    ratio,
)

__all__ = ["SETTLING_CLAIMS"]

BANDS = (("2pct", "2 %"), ("5pct", "5 %"))
WITHIN = f"within 25 % (ours / paper in [{1 / CLOSE:g}, {CLOSE:g}])"
NOT_RUN = "no setpoint of Table 1 was run"


def _paper_range(name: str) -> str:
    """Table 1's settling times of ``name`` as "min-max s"."""
    times = [row[name] for row in PAPER_SETTLING.values()]
    return f"{min(times):g}-{max(times):g} s"


def _table_settling(ev: Evidence, name: str) -> tuple[int, list[str], list[float]]:
    """Depths where ``name`` settles within 25 % of Table 1 in either band; per-depth text."""
    hits, parts, ratios = 0, [], []
    for r in ev.paper_setpoints:
        o2, o5 = ev.value(name, r, "settling_2pct_s"), ev.value(name, r, "settling_5pct_s")
        theirs = ev.value(name, r, "paper_settling_s")
        hits += close(o2, theirs) or close(o5, theirs)
        ratios += [o / theirs for o in (o2, o5) if math.isfinite(o)]
        parts.append(f"{r:g} m: {ev.seconds(o2)} / {ev.seconds(o5)} vs {theirs:g} s")
    return hits, parts, ratios


def mccmpc_settling(ev: Evidence) -> Verdict:
    claim = f"MCCMPC settles in {_paper_range('mccmpc')} at r = 1..10 m (Table 1)"
    rule = (f"reproduced if our settling time is {WITHIN} of Table 1's at every depth run, in the 2 % "
            "or the 5 % band (the paper does not state its band); otherwise not reproduced")
    if not ev.paper_setpoints:
        return Verdict(claim, NOT_REPRODUCED, NOT_RUN, rule)
    hits, parts, _ = _table_settling(ev, "mccmpc")
    n = len(ev.paper_setpoints)
    return Verdict(claim, REPRODUCED if hits == n else NOT_REPRODUCED,
                   f"within 25 % at {hits} of {n} depths; ours 2 % / 5 % vs paper: " + "; ".join(parts),
                   rule)


def baseline_settling(ev: Evidence) -> Verdict:
    names = PAPER_CONTROLLERS[1:]
    claim = (f"{', '.join(n.upper() for n in names)} settle in "
             f"{', '.join(_paper_range(n) for n in names)} (Table 1)")
    rule = (f"reproduced if each one's settling time is {WITHIN} of Table 1's at every depth run, in "
            "the 2 % or the 5 % band; otherwise not reproduced")
    if not ev.paper_setpoints:
        return Verdict(claim, NOT_REPRODUCED, NOT_RUN, rule)
    n, parts, all_hit = len(ev.paper_setpoints), [], True
    for name in names:
        hits, _, ratios = _table_settling(ev, name)
        all_hit &= hits == n
        spread = f"ours / paper {min(ratios):.2g}-{max(ratios):.2g}" if ratios else "never settled"
        parts.append(f"{name}: within 25 % at {hits} of {n} depths ({spread})")
    return Verdict(claim, REPRODUCED if all_hit else NOT_REPRODUCED, "; ".join(parts), rule)


def mccmpc_fastest(ev: Evidence) -> Verdict:
    claim = "MCCMPC settles fastest of the four controllers (Sec. IV-C-1, Table 1)"
    rule = ("on our dives: reproduced if no other paper controller settles earlier than MCCMPC at any "
            "depth, in the 2 % band and in the 5 % band; contradicted if one of them settles earlier at "
            "every depth in both bands; otherwise not reproduced")
    earlier = {name: [(r, label) for r in ev.setpoints for key, label in BANDS
                      if ev.value(name, r, f"settling_{key}_s") < ev.value("mccmpc", r, f"settling_{key}_s")]
               for name in PAPER_CONTROLLERS[1:]}
    cases = len(ev.setpoints) * len(BANDS)
    always = [name for name, where in earlier.items() if len(where) == cases]
    verdict = REPRODUCED if not any(earlier.values()) else (CONTRADICTED if always else NOT_REPRODUCED)
    parts = [f"{name} earlier than MCCMPC in {len(where)} of {cases} (depth, band) cases"
             + (f", e.g. {where[0][0]:g} m ({where[0][1]})" if where else "")
             for name, where in earlier.items()]
    return Verdict(claim, verdict, "; ".join(parts), rule)


def _mean_ratio(ev: Evidence, name: str, key: str) -> tuple[float, str]:
    """Mean over the Table 1 depths of ``name`` / MCCMPC settling, or NaN and which of the two
    has not settled where."""
    ratios = {r: ratio(ev.value(name, r, f"settling_{key}_s"), ev.value("mccmpc", r, f"settling_{key}_s"))
              for r in ev.paper_setpoints}
    unsettled = [f"{who} at r = {r:g} m" for r in ev.paper_setpoints for who in (name, "mccmpc")
                 if math.isinf(ev.value(who, r, f"settling_{key}_s"))]
    if unsettled or not all(math.isfinite(q) for q in ratios.values()):
        return math.nan, f"not settled within {ev.duration:g} s: {', '.join(unsettled)}"
    return float(np.mean(list(ratios.values()))), ""


def factors(ev: Evidence) -> Verdict:
    claim = (f"MCCMPC is {', '.join(f'{f:g}x' for f in PAPER_FACTORS.values())} better than "
             f"{', '.join(n.upper() for n in PAPER_FACTORS)} (abstract; judged on the settling times)")
    rule = ("for each controller the mean over the depths of its settling time / MCCMPC's; reproduced "
            f"if {WITHIN} of the claimed factor in the 2 % or the 5 % band; contradicted if below 1 "
            "(MCCMPC slower) in both bands; otherwise not reproduced. The verdict is the worst of the three")
    if not ev.paper_setpoints:
        return Verdict(claim, NOT_REPRODUCED, NOT_RUN, rule)
    order = [REPRODUCED, NOT_REPRODUCED, CONTRADICTED]
    worst, parts = REPRODUCED, []
    for name, factor in PAPER_FACTORS.items():
        means = {label: _mean_ratio(ev, name, key) for key, label in BANDS}
        table = np.mean([PAPER_SETTLING[int(r)][name] / PAPER_SETTLING[int(r)]["mccmpc"]
                         for r in ev.paper_setpoints])
        ok = any(close(m, factor) for m, _ in means.values())
        slower = all(m < 1 for m, _ in means.values())
        this = REPRODUCED if ok else (CONTRADICTED if slower else NOT_REPRODUCED)
        worst = max(worst, this, key=order.index)
        texts = [f"x{m:.3g} ({label})" if not why else f"undefined ({label}: {why})"
                 for label, (m, why) in means.items()]
        parts.append(f"{name}: {', '.join(texts)}; claimed {factor:g}x (Table 1 itself: x{table:.3g})")
    return Verdict(claim, worst, "; ".join(parts), rule)


def below_limit(ev: Evidence) -> Verdict:
    claim = "The paper's MCCMPC settling times are achievable by its own printed model"
    res = PAPER_TIME_RESOLUTION_S
    rule = ("T*5% = the minimum time to enter and stay in the 5 % band under the model's actuator rate "
            "limits (`drifter limits`), which no controller can beat; contradicted if Table 1's MCCMPC "
            f"time lies below T*5% by at least the paper's resolution ({res:g} s: whole seconds at 1 Hz) "
            "at some depth; smaller margins are not counted. Assumes the paper's band is no wider than 5 %")
    rs = [r for r in ev.paper_setpoints if r in ev.limits]
    if not rs:
        return Verdict(claim, NOT_REPRODUCED, NOT_RUN, rule)
    margin = {r: ev.limits[r]["T_5pct_s"] - ev.value("mccmpc", r, "paper_settling_s") for r in rs}
    counted = [r for r in rs if margin[r] >= res]
    small = [r for r in rs if 0 < margin[r] < res]
    parts = [f"r = {r:g} m: paper {ev.value('mccmpc', r, 'paper_settling_s'):g} s, T*5% "
             f"{ev.limits[r]['T_5pct_s']:.1f} s (margin {margin[r]:.1f} s)" for r in counted]
    if counted:
        parts.insert(0, _from_depth(counted, rs, res))
    if small:
        parts.append(f"below T*5% by less than {res:g} s, within the resolution, not counted: "
                     + ", ".join(f"r = {r:g} m ({margin[r]:.2f} s)" for r in small))
    if not counted and not small:
        parts.append("every Table 1 time is at or above T*5%")
    return Verdict(claim, CONTRADICTED if counted else REPRODUCED, "; ".join(parts), rule)


def _from_depth(counted: Sequence[float], rs: Sequence[float], res: float) -> str:
    """Where the paper's times lie below the limit by at least ``res``, as a phrase."""
    tail = [r for r in rs if r >= min(counted)]
    if tail == list(counted):
        return f"below the limit by >= {res:g} s at every depth run from r = {min(counted):g} m on"
    return f"below the limit by >= {res:g} s at r = {depths(counted)} m"


def pid_deeper_faster(ev: Evidence) -> Verdict:
    claim = (f"PID settles faster at 10 m than at 3 m (Sec. IV-C-1; Table 1: {PAPER_SETTLING[10]['pid']:g} s "
             f"vs {PAPER_SETTLING[3]['pid']:g} s)")
    rule = ("on our dives: reproduced if PID's settling time at 10 m is below that at 3 m in the 2 % and "
            "in the 5 % band; contradicted if above in both; otherwise (the bands disagree) not reproduced")
    if ("pid", 3.0) not in ev.rows or ("pid", 10.0) not in ev.rows:
        return Verdict(claim, NOT_REPRODUCED, "r = 3 m and 10 m were not both run", rule)
    times = {label: (ev.value("pid", 3.0, f"settling_{key}_s"), ev.value("pid", 10.0, f"settling_{key}_s"))
             for key, label in BANDS}
    faster = [t10 < t3 for t3, t10 in times.values()]
    slower = [t10 > t3 for t3, t10 in times.values()]
    verdict = REPRODUCED if all(faster) else (CONTRADICTED if all(slower) else NOT_REPRODUCED)
    evidence = "; ".join(f"{label}: {ev.seconds(t3)} at 3 m, {ev.seconds(t10)} at 10 m"
                         for label, (t3, t10) in times.items())
    return Verdict(claim, verdict, evidence, rule)


SETTLING_CLAIMS = (mccmpc_settling, baseline_settling, mccmpc_fastest, factors, below_limit,
                   pid_deeper_faster)
