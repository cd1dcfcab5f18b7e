"""The C estimator's configuration: the ``DRIFTER_EKF_*`` constants and the generated model of
an EKF (:mod:`drifter.estimators.ekf`) or a bank of them (:mod:`drifter.estimators.bank`).

The C (``csrc/drifter_ekf.c``) is the EKF in still water (option ``water = "none"``, the
configuration of ``make_pilot("rate-mpc")``), with the water's velocity as an
Ornstein-Uhlenbeck state (``"ou"``, the ``"moving-water"`` preset's) or with internal waves
(``"waves"``, with or without the heave), without the air or mechanics states; a bank
(``csrc/drifter_bank.c``, the ``"bank"`` and ``"waves"`` presets') runs several on the same
readings. Each filter's model (the actuator's move, one RK4 sub-step, the water's own motion,
the neutral point with the water's push) is generated (:func:`generated`) from the very
functions the Python filter evaluates (:func:`drifter.estimators.ekf.model_functions`), its
parameters folded in, one model for the filters that share it; each filter's kind (its states,
prior, random walks, bounds) is a constant table there. The Kalman filter around it is
``csrc/drifter_ekf.c``; its parameters and options are the estimator's own, and the derived
numbers are computed here by the same expressions the Python evaluates (the reading variances,
the prior variances, the force coefficients), so that the C's double precision reads the very
same values.
"""

from __future__ import annotations

import math

from drifter._version import __version__
from drifter.embedded import build, codegen
from drifter.estimators import bank, base, ekf
from drifter.physics import P_ATM

__all__ = ["SOURCES", "constants", "filters", "generated"]

SOURCES: tuple[str, ...] = ("drifter_ekf.h", "drifter_ekf.c", "drifter_bank.h", "drifter_bank.c",
                            "drifter_physics.h")

# The options the C carries at these values only (the others are not ported).
_PORTED = {"water": ("none", "ou", "waves"), "estimate_air": (False,), "estimate_mechanics": (False,),
           "depth_latency": (0,)}
_WATERS = {"none": "DRIFTER_EKF_STILL", "ou": "DRIFTER_EKF_OU", "waves": "DRIFTER_EKF_WAVES"}


def filters(estimator: object) -> list[ekf.EKF]:
    """The C's filters of ``estimator``: an EKF's one, a bank's members (the first the leader
    at the start); a ``ValueError`` for an estimator the C does not implement (named with its
    option)."""
    if type(estimator) is bank.EKFBank:
        members = list(estimator.members.values())
    elif type(estimator) is ekf.EKF:
        members = [estimator]
    else:
        name = getattr(estimator, "name", type(estimator).__name__)
        raise ValueError(f"the C estimator is the EKF ('ekf') or a bank of them ('ekf-bank'); estimator "
                         f"{name!r} is not implemented in C")
    for member in members:
        o = member.options
        for option, values in _PORTED.items():
            if getattr(o, option) not in values:
                raise ValueError(f"EKF option {option!r} = {getattr(o, option)!r} is not implemented in C "
                                 f"(only {' or '.join(map(repr, values))})")
    return members


# The generated functions (drifter.estimators.ekf.model_functions), with what each computes.
_PIECES = {
    "move": ("The actuator over a step: inputs [u_c, new (0 or 1), dt], out [move, run, rate].", "inputs[3]",
             "out[3]"),
    "rk4": ("One RK4 sub-step: inputs [t, d, v, h, rate, run], out the increments of d and v.", "inputs[6]",
            "out[2]"),
    "turn": ("The water's own motion over a step: inputs [dt], out the state after it (d, v, u as they "
             "were).", "inputs[1]", "out[DRIFTER_EKF_NMAX]"),
    "shifted": ("The neutral point with the water's push on it: inputs [the static neutral point], out "
                "[it].", "inputs[1]", "out[1]"),
}


def _models(members: list[ekf.EKF]) -> tuple[list[dict[str, tuple[str, str]]], list[int]]:
    """The distinct generated models of ``members`` (name -> (declaration, definition), their C
    functions named ``drifter_ekf_NAME_<model>``), and each member's model."""
    models: list[dict[str, tuple[str, str]]] = []
    texts: list[tuple[str, ...]] = []
    of: list[int] = []
    for member in members:
        functions = ekf.model_functions(member)
        emitted = {name: codegen.emit(functions[name], "drifter_ekf_model_piece") for name in _PIECES}
        text = tuple(definition for _, definition in emitted.values())
        if text not in texts:
            texts.append(text)
            index = len(models)
            models.append({name: tuple(part.replace("drifter_ekf_model_piece", f"drifter_ekf_{name}_{index}")
                                       for part in emitted[name]) for name in _PIECES})
        of.append(texts.index(text))
    return models, of


def _kind(member: ekf.EKF, model: int, nmax: int) -> str:
    """The C initializer of ``member``'s drifter_ekf_kind (its water, states, prior, bounds)."""
    o = member.options
    states = member._states
    mean, var = member._prior()
    omega = member._defaults[ekf.OMEGA]
    drift = [0.0 if i < 4 or (state == ekf.W and o.water == "ou") else member._drift(state, 1.0)
             for i, state in enumerate(states)]

    def index(state: int) -> int:
        return states.index(state) if state in states else -1

    def array(values: list[float]) -> str:
        padded = [*values, *[0.0] * (nmax - len(values))]
        return "{" + ", ".join(build.c_literal(float(v)) for v in padded) + "}"

    moved = [int(state in ekf._MOVED) for state in states] + [0] * (nmax - len(states))
    # The states the actuator's move depends on (its Jacobian's structure): a bump of another
    # leaves the move as it was.
    jac = ekf.model_functions(member)["move"].sparsity_jac(0, 0)
    moving = [int(jac.colind()[j + 1] > jac.colind()[j]) for j in range(member.n)] + [0] * (nmax - member.n)
    fields = [str(model), str(member.n), _WATERS[o.water], str(index(ekf.HEAVE)), str(index(ekf.OMEGA)),
              build.c_literal(omega), build.c_literal(0.25 * omega), build.c_literal(4.0 * omega),
              build.c_literal(o.water_std**2), build.c_literal(member.random_water()[0]),
              array(list(mean)), array(list(var)), array(drift),
              array([ekf._STEPS[state] for state in states]), "{" + ", ".join(map(str, moved)) + "}",
              "{" + ", ".join(map(str, moving)) + "}"]
    return "    {" + ", ".join(fields) + "}"


def generated(estimator: object) -> dict[str, str]:
    """The generated sources of ``estimator``'s filters: ``drifter_ekf_model.h`` and ``.c``.

    For each distinct model, ``drifter_ekf_NAME_<model>(x, inputs, out)`` for each piece of
    :func:`drifter.estimators.ekf.model_functions` (``move``, ``rk4``, ``turn``,
    ``shifted``), ``x`` the filter's state, and ``drifter_ekf_NAME(model, x, inputs, out)``
    calling the model's; the table ``drifter_ekf_kinds``, a filter's kind each. File name -> text.
    """
    members = filters(estimator)
    models, of = _models(members)
    nmax = max(member.n for member in members)
    banner = (f"generated by drifter {__version__} from drifter.estimators.ekf.model_functions:\n"
              " * the filters' models, their drifter's parameters folded in. Do not edit: export again.")
    declarations, definitions = [], []
    for name, (text, inputs, out) in _PIECES.items():
        signature = (f"void drifter_ekf_{name}(int model, const drifter_real x[DRIFTER_EKF_NMAX], "
                     f"const drifter_real {inputs}, drifter_real {out})")
        declarations += [f"/* {text} Of the filter's model. */", f"{signature};"]
        cases = "".join(f"    case {i}:\n        drifter_ekf_{name}_{i}(x, inputs, out);\n        break;\n"
                        for i in range(1, len(models)))
        definitions.append(f"{signature}\n{{\n    switch (model) {{\n{cases}    default:\n"
                           f"        drifter_ekf_{name}_0(x, inputs, out);\n    }}\n}}\n")
    header = "\n".join([
        f"/* drifter_ekf_model.h: {banner} */", "#ifndef DRIFTER_EKF_MODEL_H", "#define DRIFTER_EKF_MODEL_H",
        "", '#include "drifter_common.h"', "", *declarations, "", "#endif /* DRIFTER_EKF_MODEL_H */", ""])
    pieces = [model[name] for model in models for name in _PIECES]
    kinds = ",\n".join(_kind(member, model, nmax) for member, model in zip(members, of, strict=True))
    source = "\n".join([
        f"/* drifter_ekf_model.c: {banner} */", '#include "drifter_ekf.h"',
        '#include "drifter_ekf_model.h"', "",
        *(f"static {declaration}" for declaration, _ in pieces), "",
        *(f"static {definition}" for _, definition in pieces), *definitions,
        "/* The pilot's filters: model, states, water, heave and frequency states, the prior frequency",
        " * and its bounds, the \"ou\" water's variance, the prior's mean and variances, random walks,",
        " * bumps, the states the step moves and those the actuator's move depends on. */",
        f"const drifter_ekf_kind drifter_ekf_kinds[DRIFTER_EKF_KINDS] = {{\n{kinds}\n}};", ""])
    return {"drifter_ekf_model.h": header, "drifter_ekf_model.c": source}


def constants(estimator: object) -> dict[str, float | int | bool]:
    """The ``DRIFTER_EKF_*`` and ``DRIFTER_BANK_*`` macros of ``estimator``.

    Parameters
    ----------
    estimator : EKF or EKFBank
        The pilot's estimator (``make_pilot(...).estimator``): its params and effective
        options (a bank's members share every option but their water and prior).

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
    members = filters(estimator)
    shared = [_shared(member) for member in members]
    if any(values != shared[0] for values in shared[1:]):
        raise ValueError("export-c: the bank's filters differ in more than their water and prior")
    is_bank = type(estimator) is bank.EKFBank
    o = estimator.options
    values: dict[str, float | int | bool] = {
        "EKF_NMAX": max(member.n for member in members),
        "EKF_KINDS": len(members),
        # A bank: its members weighed by their forgotten log-likelihoods (drifter.estimators.bank).
        "BANK": is_bank,
        "BANK_MEMORY": float(o.memory) if is_bank else 1.0,
        # EKFBank._advance's forgetting over a sample time, as Python computes it.
        "BANK_FORGET_DT": math.exp(-o.dt / o.memory) if is_bank else 1.0,
        "BANK_MARGIN": float(o.margin) if is_bank else 0.0,
        "BANK_RANDOM_PRIOR": float(o.random_prior) if is_bank else 0.0,
        "BANK_EVIDENCE_SPEED": float(o.evidence_speed) if is_bank else 0.0,
        **shared[0],
    }
    return {f"DRIFTER_{name}": value for name, value in values.items()}


def _shared(member: ekf.EKF) -> dict[str, float | int | bool]:
    """The constants of a filter that are not its kind's (every filter of a bank has the same)."""
    o, p = member.options, member.params
    m, k, k_uF, _, k_dp, hull, gamma = member._consts
    air = max(p.air_volume, 0.0)  # the air the step and the neutral point take (no air state)
    r_depth, r_actuator = (float(r) for r in member._r)
    values: dict[str, float | int | bool] = {
        "DT": float(o.dt),
        # The drifter (params) as the filter's model knows it.
        "M": m,
        "K": k,
        "K_UF": k_uF,
        "K_DP": k_dp,
        "K_P": p.k_p,  # the devices' rates (EKF._finished)
        "K_PQ": p.k_pq,
        "DP0": p.dp0,
        "FINISHED_MOVES": bool(o.finished_moves),
        "VALVE_MIN_ON": member._mins[0],
        "PUMP_MIN_ON": member._mins[1],
        # EKF._finished's margin at the slowest rate (the valve's is least at the surface).
        "FINISHED_LEAST": (1.0 - o.move_error) * min(p.k_p, p.valve_rate(0.0)),
        "P_ATM": P_ATM,
        "AIR_COEF": k_dp * air,  # air_force = k_dp V0 (1 - p_atm / (p_atm + k_dp d)), evaluated left first
        "HULL_COEF": 1e3 * k_dp * k_dp * hull * gamma,  # hull_force = (1e3 k_dp k_dp V_h gamma) d
        # Noise, gating (GaussianOptions); the priors are the kinds' (generated).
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
        "GATE2": o.gate**2,
        "MAX_REJECTIONS": int(o.max_rejections),
        "TWO_PI": 2.0 * math.pi,
        # The "ou" water's correlation time [s], and the share of its variance it renews over a
        # sample time (EKF._drift's, as Python computes it: no expm1 a sample on the target).
        "WATER_CORRELATION": o.water_correlation,
        "WATER_RENEWAL_DT": -math.expm1(-2.0 * o.dt / o.water_correlation),
        # The model's integration.
        "MAX_SUBSTEP": ekf._MAX_SUBSTEP,
    }
    return {f"EKF_{name}": value for name, value in values.items()}
