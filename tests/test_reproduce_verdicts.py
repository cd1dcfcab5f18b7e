"""The verdict rules on synthetic numbers: off by more than 3x is never reproduced, the paper's
steady-state magnitudes are not comparable, relative claims are strict comparisons."""

import math

import pytest

from drifter.experiments.dives import with_paper
from drifter.experiments.paper import PAPER_FACTORS, PAPER_OVERSHOOT_PCT, PAPER_SETTLING
from drifter.experiments.reproduce import claims_settling as cs
from drifter.experiments.reproduce import claims_steady as cq
from drifter.experiments.reproduce.claims import CLAIMS, judge
from drifter.experiments.reproduce.verdicts import NOT_COMPARABLE, OFF_MAX, VERDICTS, Evidence, Verdict

SETPOINTS = (3.0, 10.0)
NAMES = ("mccmpc", "pid", "mpc", "dobc", "rate-mpc")
DURATION = 2000.0


def _rows(settling=None, rmse=None, overshoot=None, p2p=None):
    """Metrics rows: settling as the paper's times unless given ``(name, r) -> s``."""
    rows = []
    for name in NAMES:
        for r in SETPOINTS:
            paper = PAPER_SETTLING[int(r)].get(name, 60.0)
            ts = (settling or {}).get((name, r), paper)
            rows.append({"controller": name, "r_m": r, "settling_2pct_s": ts, "settling_5pct_s": ts,
                         "overshoot_pct": (overshoot or {}).get((name, r), 1.0),
                         "steady_rmse_m": (rmse or {}).get((name, r), 1e-3),
                         "steady_p2p_m": (p2p or {}).get((name, r), 1e-3),
                         "switches": 10, "travel_unit": 100.0})
    return with_paper(rows)


LIMITS = [{"r_m": r, "T_2pct_s": 10.0, "T_5pct_s": 9.0, "T_rest_s": 12.0} for r in SETPOINTS]
COMPUTE = {"ratio_median": 50.0, "mccmpc_median_ms": 0.2, "mccmpc_p99_ms": 1.0, "nlp_median_ms": 10.0,
           "method": "ipopt"}


def _ev(rows, limits=LIMITS, compute=COMPUTE):
    return Evidence.of(rows, limits, compute, DURATION)


@pytest.mark.parametrize("factor", [OFF_MAX * 1.1, 1 / (OFF_MAX * 1.1)])
def test_settling_times_off_by_more_than_3x_are_not_reproduced(factor):
    exact = _ev(_rows())
    assert cs.mccmpc_settling(exact).verdict == "reproduced"
    assert cs.baseline_settling(exact).verdict == "reproduced"
    off = {(n, r): PAPER_SETTLING[int(r)][n] * factor for n in ("mccmpc", "pid", "mpc", "dobc")
           for r in SETPOINTS}
    ev = _ev(_rows(settling=off))
    assert cs.mccmpc_settling(ev).verdict != "reproduced"
    assert cs.baseline_settling(ev).verdict != "reproduced"


@pytest.mark.parametrize("factor", [OFF_MAX * 1.1, 1 / (OFF_MAX * 1.1)])
def test_factors_off_by_more_than_3x_are_not_reproduced(factor):
    mcc = 50.0

    def settling(f):
        return {**{("mccmpc", r): mcc for r in SETPOINTS},
                **{(n, r): mcc * claimed * f for n, claimed in PAPER_FACTORS.items() for r in SETPOINTS}}

    assert cs.factors(_ev(_rows(settling=settling(1.0)))).verdict == "reproduced"
    assert cs.factors(_ev(_rows(settling=settling(factor)))).verdict != "reproduced"


@pytest.mark.parametrize("factor", [OFF_MAX * 1.1, 1 / (OFF_MAX * 1.1)])
def test_overshoots_off_by_more_than_3x_are_not_reproduced(factor):
    stated = {(n, float(r)): pct for r, row in PAPER_OVERSHOOT_PCT.items() for n, pct in row.items()}
    assert cq.overshoot_values(_ev(_rows(overshoot=stated))).verdict == "reproduced"
    off = {key: pct * factor for key, pct in stated.items() if pct > 0}
    assert cq.overshoot_values(_ev(_rows(overshoot={**stated, **off}))).verdict == "not reproduced"


def test_steady_magnitudes_are_not_comparable_whatever_the_numbers():
    for rmse in (1e-9, 0.02, 1.0):
        ev = _ev(_rows(rmse={(n, r): rmse for n in NAMES for r in SETPOINTS},
                       p2p={(n, r): 2 * rmse for n in NAMES for r in SETPOINTS}))
        for claim in (cq.rmse_values, cq.fluctuation_values):
            v = claim(ev)
            assert v.verdict == "not comparable"
            assert v.rule.startswith(NOT_COMPARABLE) and "noise" in v.rule


def test_a_factor_of_4_smaller_rmse_elsewhere_is_not_hidden_by_a_tie_rule():
    # sub-millimetre RMSEs: DOBC's 4x smaller than MCCMPC's at every depth
    rmse = {**{("mccmpc", r): 4e-4 for r in SETPOINTS}, **{("dobc", r): 1e-4 for r in SETPOINTS},
            **{("mpc", r): 5e-4 for r in SETPOINTS}, **{("pid", r): 0.1 for r in SETPOINTS}}
    v = cq.smallest_rmse(_ev(_rows(rmse=rmse)))
    assert v.verdict == "contradicted"
    assert "dobc below MCCMPC at 2 of 2 depths" in v.evidence
    rmse[("dobc", 10.0)] = 6e-4
    assert cq.smallest_rmse(_ev(_rows(rmse=rmse))).verdict == "not reproduced"
    rmse[("dobc", 3.0)] = 6e-4
    assert cq.smallest_rmse(_ev(_rows(rmse=rmse))).verdict == "reproduced"


def test_fastest_is_a_strict_comparison_in_both_bands():
    settling = {**{("mccmpc", r): 50.0 for r in SETPOINTS}, **{(n, r): 51.0 for n in ("pid", "mpc", "dobc")
                                                                for r in SETPOINTS}}
    assert cs.mccmpc_fastest(_ev(_rows(settling=settling))).verdict == "reproduced"
    settling[("mpc", 3.0)] = 49.0
    assert cs.mccmpc_fastest(_ev(_rows(settling=settling))).verdict == "not reproduced"
    settling[("mpc", 10.0)] = 49.0
    assert cs.mccmpc_fastest(_ev(_rows(settling=settling))).verdict == "contradicted"


def test_paper_times_below_the_limit_count_only_beyond_the_resolution():
    rows = _rows()  # the paper's MCCMPC times: 50 s at 3 m, 65 s at 10 m
    margin_small = [{"r_m": 3.0, "T_2pct_s": 52.0, "T_5pct_s": 50.3, "T_rest_s": 60.0},
                    {"r_m": 10.0, "T_2pct_s": 60.0, "T_5pct_s": 58.0, "T_rest_s": 70.0}]
    v = cs.below_limit(_ev(rows, margin_small))
    assert v.verdict == "reproduced" and "r = 3 m (0.30 s)" in v.evidence
    margin_big = [dict(margin_small[0]), {**margin_small[1], "T_5pct_s": 66.5}]
    v = cs.below_limit(_ev(rows, margin_big))
    assert v.verdict == "contradicted"
    assert "from r = 10 m on" in v.evidence and "not counted: r = 3 m" in v.evidence


def test_not_settled_is_named_not_a_number():
    settling = {("pid", 3.0): math.inf}
    v = cs.pid_deeper_faster(_ev(_rows(settling=settling)))
    assert f"not settled within {DURATION:g} s at 3 m" in v.evidence
    assert v.verdict == "reproduced"  # settled at 10 m, not at 3 m
    assert "undefined" in cs.factors(_ev(_rows(settling=settling))).evidence


def test_every_claim_has_a_rule_and_a_known_verdict():
    verdicts = judge(_rows(), LIMITS, COMPUTE, DURATION)
    assert len(verdicts) == len(CLAIMS)
    for v in verdicts:
        assert v.verdict in VERDICTS and v.rule and v.evidence
    with pytest.raises(ValueError, match="verdict"):
        Verdict("claim", "roughly", "evidence", "rule")


@pytest.mark.parametrize("ratio, verdict", [(50.0, "reproduced"), (3.0, "not reproduced"),
                                            (0.5, "contradicted")])
def test_compute_bound(ratio, verdict):
    assert cq.compute_ratio(_ev(_rows(), compute={**COMPUTE, "ratio_median": ratio})).verdict == verdict
