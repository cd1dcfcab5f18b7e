"""The paper's published numbers (Table 1, Sec. IV), kept as data to print beside ours.

These are quotations, not results: nothing in drifter is computed from them.
"""

from __future__ import annotations

__all__ = ["PAPER_RMSE", "PAPER_SETTLING", "PAPER_CONTROLLERS", "PAPER_OVERSHOOT_PCT"]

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
