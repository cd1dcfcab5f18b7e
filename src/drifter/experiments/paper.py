"""The paper's published numbers (Table 1, Sec. IV), kept as data to print beside ours.

These are quotations, not results: nothing in drifter is computed from them.
"""

from __future__ import annotations

__all__ = [
    "PAPER_CONTROLLERS",
    "PAPER_FACTORS",
    "PAPER_FLUCTUATION_M",
    "PAPER_MCCMPC_STEP_S",
    "PAPER_NLP_FACTOR_MIN",
    "PAPER_OVERSHOOT_PCT",
    "PAPER_RESPONSE_FIGURES",
    "PAPER_RMSE",
    "PAPER_SETTLING",
    "PAPER_TIME_RESOLUTION_S",
]

PAPER_CONTROLLERS = ("mccmpc", "pid", "mpc", "dobc")

# Table 1: setpoint r [m] -> RMSE [m] per controller.
PAPER_RMSE = {
    1: {"mccmpc": 0.0135, "pid": 0.0597, "mpc": 0.0221, "dobc": 0.0262},
    2: {"mccmpc": 0.0093, "pid": 0.0766, "mpc": 0.0233, "dobc": 0.0258},
    3: {"mccmpc": 0.0157, "pid": 0.0785, "mpc": 0.0322, "dobc": 0.0292},
    4: {"mccmpc": 0.0100, "pid": 0.1186, "mpc": 0.0297, "dobc": 0.0311},
    5: {"mccmpc": 0.0245, "pid": 0.0649, "mpc": 0.0243, "dobc": 0.0221},
    6: {"mccmpc": 0.0124, "pid": 0.0713, "mpc": 0.0175, "dobc": 0.0325},
    7: {"mccmpc": 0.0143, "pid": 0.0525, "mpc": 0.0252, "dobc": 0.0312},
    8: {"mccmpc": 0.0230, "pid": 0.1244, "mpc": 0.0183, "dobc": 0.0271},
    9: {"mccmpc": 0.0115, "pid": 0.0984, "mpc": 0.0268, "dobc": 0.0298},
    10: {"mccmpc": 0.0219, "pid": 0.0998, "mpc": 0.0324, "dobc": 0.0301},
}

# Table 1: setpoint r [m] -> settling time [s] per controller (band not stated).
PAPER_SETTLING = {
    1: {"mccmpc": 45, "pid": 639, "mpc": 82, "dobc": 181},
    2: {"mccmpc": 47, "pid": 620, "mpc": 87, "dobc": 193},
    3: {"mccmpc": 50, "pid": 598, "mpc": 90, "dobc": 200},
    4: {"mccmpc": 52, "pid": 552, "mpc": 96, "dobc": 209},
    5: {"mccmpc": 55, "pid": 501, "mpc": 104, "dobc": 223},
    6: {"mccmpc": 57, "pid": 459, "mpc": 111, "dobc": 231},
    7: {"mccmpc": 59, "pid": 393, "mpc": 118, "dobc": 243},
    8: {"mccmpc": 61, "pid": 351, "mpc": 125, "dobc": 258},
    9: {"mccmpc": 63, "pid": 322, "mpc": 132, "dobc": 266},
    10: {"mccmpc": 65, "pid": 301, "mpc": 140, "dobc": 275},
}

# Sec. IV-C text: overshoot [%] at r = 3 m and 10 m (MCCMPC: "without any clear overshoots").
PAPER_OVERSHOOT_PCT = {
    3: {"mccmpc": 0.0, "mpc": 10.0, "dobc": 14.0},
    10: {"mccmpc": 0.0, "pid": 15.0, "mpc": 10.0, "dobc": 20.0},
}

# Sec. IV-C text: steady fluctuation, +- amplitude [m] about the setpoint, at r = 3 m and 10 m.
PAPER_FLUCTUATION_M = {
    3: {"mccmpc": 0.02, "pid": 0.15},
    10: {"mccmpc": 0.025, "pid": 0.2},
}

# Abstract: "the key metrics are 10x, 4x, and 2x better than" PID, DOBC and MPC.
PAPER_FACTORS = {"pid": 10.0, "dobc": 4.0, "mpc": 2.0}

# Sec. IV-C-4: MCCMPC takes 0.02 s per step (MATLAB, Intel i5-4200U); fmincon on the same
# problems "more than 10 times" as long.
PAPER_MCCMPC_STEP_S = 0.02
PAPER_NLP_FACTOR_MIN = 10.0

# Table 1 gives settling times in whole seconds at the 1 Hz sample rate (Sec. IV-B): a
# difference below this [s] is below the paper's resolution.
PAPER_TIME_RESOLUTION_S = 1.0

# Sec. IV-C: the figures of the responses, (controller, r [m]) -> paper figure number.
PAPER_RESPONSE_FIGURES = {
    ("pid", 3): 8, ("dobc", 3): 9, ("mpc", 3): 10, ("mccmpc", 3): 11,
    ("pid", 10): 12, ("dobc", 10): 13, ("mpc", 10): 14, ("mccmpc", 10): 15,
}
