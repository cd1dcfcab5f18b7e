"""The C estimator's configuration: the ``DRIFTER_EKF_*`` constants of an EKF (:mod:`drifter.estimators.ekf`).

The C (``csrc/drifter_ekf.c``) is the EKF in still water (option ``water = "none"``) without
the air or mechanics states: the configuration of ``make_pilot("rate-mpc")``. Its parameters
and options are the estimator's own, and the derived numbers are computed here by the same
expressions the Python evaluates (the reading variances, the prior variances, the force
coefficients), so that the C's double precision reads the very same values.
"""

from __future__ import annotations

import math

from drifter.estimators import base, ekf
from drifter.physics import P_ATM

__all__ = ["SOURCES", "constants"]

SOURCES: tuple[str, ...] = ("drifter_ekf.h", "drifter_ekf.c", "drifter_physics.h")

# The options the C carries at these values only (the others are not ported).
_PORTED = {"water": "none", "estimate_air": False, "estimate_mechanics": False, "heave": False}


def constants(estimator: object) -> dict[str, float | int | bool]:
    """The ``DRIFTER_EKF_*`` macros of ``estimator``, an :class:`~drifter.estimators.ekf.EKF`.

    Parameters
    ----------
    estimator : EKF
        The pilot's estimator (``make_pilot(...).estimator``): its params and effective options.

    Returns
    -------
    dict
        Macro name -> value, for :func:`drifter.embedded.build.write_config`.

    Raises
    ------
    ValueError
        For another estimator, or an EKF with an option the C does not implement (named with
        its value).
    """
    if type(estimator) is not ekf.EKF:
        name = getattr(estimator, "name", type(estimator).__name__)
        raise ValueError(f"the C estimator is the EKF ('ekf'); estimator {name!r} is not implemented in C")
    o, p = estimator.options, estimator.params
    for option, value in _PORTED.items():
        if getattr(o, option) != value:
            raise ValueError(f"EKF option {option!r} = {getattr(o, option)!r} is not implemented in C "
                             f"(only {value!r})")
    if estimator.n != 4:
        raise ValueError(f"the C EKF has 4 states, this one {estimator.n} ({estimator._states})")
    m, k, k_uF, k_p, k_dp, hull, gamma = estimator._consts
    air = max(p.air_volume, 0.0)  # the air the step and the neutral point take (no air state)
    steps = [ekf._STEPS[state] for state in estimator._states]
    prior_mean, prior_var = estimator._prior()
    r_depth, r_actuator = (float(r) for r in estimator._r)
    values: dict[str, float | int | bool] = {
        "DT": float(o.dt),
        # The drifter (params) as the filter's model knows it.
        "M": m,
        "K": k,
        "K_UF": k_uF,
        "K_P": k_p,
        "K_PQ": p.k_pq,
        "K_DP": k_dp,
        "DP0": p.dp0,
        "NEUTRAL_OFFSET": float(prior_mean[3]),
        "P_ATM": P_ATM,
        "AIR_COEF": k_dp * air,  # air_force = k_dp V0 (1 - p_atm / (p_atm + k_dp d)), evaluated left first
        "HULL_COEF": 1e3 * k_dp * k_dp * hull * gamma,  # hull_force = (1e3 k_dp k_dp V_h gamma) d
        "VALVE_MIN_ON": estimator._mins[0],
        "PUMP_MIN_ON": estimator._mins[1],
        # Noise, priors, gating (GaussianOptions).
        "R_DEPTH": r_depth,
        "R_ACTUATOR": r_actuator,
        "ACCEL_NOISE": o.accel_noise,
        "MODEL_ERROR": o.model_error,
        "ACTUATOR_DRIFT2": o.actuator_drift * o.actuator_drift,
        "MOVE_ERROR": o.move_error,
        "OFFSET_DRIFT2": o.offset_drift**2,
        "OFFSET_PER_METRE2": o.offset_per_metre**2,
        "HOLD_SPEED": base._HOLD_SPEED,
        "VELOCITY_VAR": o.velocity_std**2,
        "PRIOR_DEPTH_VAR": float(prior_var[0]),
        "PRIOR_ACTUATOR_VAR": float(prior_var[2]),
        "PRIOR_OFFSET_VAR": float(prior_var[3]),
        "GATE2": o.gate**2,
        "MAX_REJECTIONS": int(o.max_rejections),
        "TWO_PI": 2.0 * math.pi,
        # The model's integration and its Jacobian.
        "MAX_SUBSTEP": ekf._MAX_SUBSTEP,
        "STEP_DEPTH": steps[0],
        "STEP_VELOCITY": steps[1],
        "STEP_ACTUATOR": steps[2],
        "STEP_OFFSET": steps[3],
    }
    return {f"DRIFTER_EKF_{name}": value for name, value in values.items()}
