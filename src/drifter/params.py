"""Physical parameters of a drifter: the paper's identified values as defaults.

One typed, validated place for the numbers of eq. (1)-(8), identified in Sec. IV-A
and printed in eq. (25)-(26). Load your own drifter with
:meth:`DrifterParams.from_toml`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from drifter import physics
from drifter.io import read_toml, write_toml

__all__ = ["MECHANICS", "DrifterParams", "ParameterError", "corners"]

# The mechanics the model-error studies spread: drag, buoyancy gain, pump and valve rates.
MECHANICS = ("k", "k_uF", "k_p", "k_pq")


class ParameterError(ValueError):
    """A parameter set is unknown, non-finite or physically impossible."""


# Keys that must be strictly positive, and keys that may be zero, for the model to be physical.
_POSITIVE = ("m", "k", "k_uF", "k_p", "k_pq", "k_dp", "max_depth", "hull_volume")
_NON_NEGATIVE = ("air_volume", "hull_compressibility", "pump_min_on", "valve_min_on", "drop_weight")


@dataclass(frozen=True)
class DrifterParams:
    """Parameters of the drifter plant (paper eq. 1-8, values of eq. 25-26).

    Attributes
    ----------
    m : float
        Mass including added mass [kg]. Paper: 20.
    k : float
        Quadratic drag coefficient [kg/m]: drag force ``k v |v|`` [N]. Paper: 30.
    k_uF : float
        Buoyancy per actuator unit [N/unit]: net downward force ``k_uF * u``. Paper: 0.0084.
    k_p : float
        Pump flow rate [unit/s]: while pumping, ``du/dt = -k_p``. Paper: 8.23.
    k_pq : float
        Valve pressure-flow coefficient [unit/s/sqrt(MPa)]. Paper: 7.72.
    k_dp : float
        Depth-pressure conversion [MPa/m] (sea water, about rho g). Paper: 0.0098066.
    dp0 : float
        Valve pressure offset ``p_atmos - p_in`` [MPa]: the pressure across the valve at
        the surface. Paper: 0.0213. The valve rate is
        ``f(d) = k_pq * sqrt(max(0, k_dp * d + dp0))`` [unit/s]; a negative offset means the
        valve passes no oil until the drifter is deeper than ``-dp0 / k_dp``.
    u_min, u_max : float
        Actuator end stops [unit]. Paper: -460, 460.
    max_depth : float
        Rated depth [m]: the deepest setpoint drifter accepts (the paper gives none;
        100 m is a typical hull rating of a small drifter). A setpoint beyond it is
        refused before a run starts.

    The paper's model is a drifter neutral at ``u = 0`` at every depth, with an ideal
    actuator. Real drifters are not (``docs/model.md``, "Buoyancy realities"); these keys
    default to the paper's model (0) and describe one's own drifter:

    neutral_offset : float
        Actuator setting [unit] at which the drifter is neutral at the surface (trapped
        air, a fresh oil fill, biofouling: tens of units, unknown to the controller). The
        net downward force is ``k_uF (u - neutral_offset)`` plus the terms below.
    air_volume : float
        Air trapped in the hull at the surface [mL], compressed with depth (Boyle): the
        drifter loses buoyancy as it dives.
    hull_volume : float
        Displaced volume of the hull [L]; with ``hull_compressibility`` gives the buoyancy
        the hull loses as pressure squeezes it. Default 20 L.
    hull_compressibility : float
        Relative volume loss of the hull per pressure [1/MPa] (an aluminium float:
        about 3.8e-4; sea water itself: 4.4e-4).
    pump_min_on, valve_min_on : float
        Shortest run [s] of a started pump / valve (a gear pump spins up, a solenoid
        opens): a started device overshoots a target closer than that. About 0.2 and
        0.05 s on typical hardware (assumptions: set them from your own drifter).
    drop_weight : float
        Pull in water [N] of a weight the drifter can release in an emergency (an Argo
        float's drop weight). It is part of the ballast: ``neutral_offset`` is the neutral
        point with the weight fitted, and releasing it is a step of ``drop_weight`` N
        upward in the net force (``docs/hardware.md``). Default 0: none fitted (the
        paper's drifter).
    """

    m: float = 20.0
    k: float = 30.0
    k_uF: float = 0.0084
    k_p: float = 8.23
    k_pq: float = 7.72
    k_dp: float = 0.0098066
    dp0: float = 0.0213
    u_min: float = -460.0
    u_max: float = 460.0
    max_depth: float = 100.0
    neutral_offset: float = 0.0
    air_volume: float = 0.0
    hull_volume: float = 20.0
    hull_compressibility: float = 0.0
    pump_min_on: float = 0.0
    valve_min_on: float = 0.0
    drop_weight: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"parameter {f.name!r} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"parameter {f.name!r} must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ParameterError(
                    f"parameter {name!r} must be > 0 to be physical, got {getattr(self, name)!r}"
                )
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0.0:
                raise ParameterError(f"parameter {name!r} must be >= 0, got {getattr(self, name)!r}")
        if self.u_min >= self.u_max:
            raise ParameterError(
                f"parameters 'u_min' ({self.u_min}) must be < 'u_max' ({self.u_max})"
            )
        if not self.u_min < self.neutral_offset < self.u_max:
            raise ParameterError(f"parameter 'neutral_offset' ({self.neutral_offset}) must lie "
                                 f"within the end stops ({self.u_min}, {self.u_max})")

    # -- derived quantities -------------------------------------------------------------

    def valve_rate(self, depth: float) -> float:
        """Valve flow rate ``f(d)`` [unit/s] at ``depth`` [m] (eq. 6)."""
        return physics.valve_rate(depth, self.k_pq, self.k_dp, self.dp0)

    def terminal_velocity(self, u: float) -> float:
        """Signed terminal velocity [m/s] for a constant net actuator setting ``u``
        (measured from the neutral point)."""
        return math.copysign(math.sqrt(abs(self.k_uF * u) / self.k), u)

    def depth_force(self, depth: float) -> float:
        """Downward force [N] the drifter gains with depth: air compressed, hull squeezed.

        Zero at the surface; see :func:`drifter.physics.depth_force`.
        """
        return physics.depth_force(depth, self.k_dp, self.air_volume, self.hull_volume,
                                   self.hull_compressibility)

    def neutral_point(self, depth: float) -> float:
        """Actuator setting [unit] at which the drifter is neutral at ``depth`` [m]."""
        return self.neutral_offset - self.depth_force(depth) / self.k_uF

    @property
    def depth_dependent(self) -> bool:
        """True when the neutral point moves with depth (air or a compressible hull)."""
        return self.air_volume > 0.0 or self.hull_compressibility > 0.0

    # -- (de)serialisation -------------------------------------------------------------

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DrifterParams:
        """Build from a mapping; an unknown key is refused with its name."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(
                f"unknown parameter key(s) {unknown}; known keys: {sorted(known)}"
            )
        return cls(**data)

    def replace(self, **changes: float) -> DrifterParams:
        """A copy with some values changed (validated like any other)."""
        return self.from_dict({**self.to_dict(), **changes})

    def scaled(self, factors: dict[str, float]) -> DrifterParams:
        """A copy with each parameter of ``factors`` multiplied by its factor (a perturbed drifter)."""
        return self.replace(**{name: getattr(self, name) * f for name, f in factors.items()})

    def to_toml(self, path: str | Path) -> None:
        """Write a ``[drifter]`` table with every parameter."""
        write_toml(path, {"drifter": self.to_dict()})

    @classmethod
    def from_toml(cls, path: str | Path) -> DrifterParams:
        """Read a TOML file with a ``[drifter]`` table (missing keys take the paper's value)."""
        data = read_toml(path)
        extra = sorted(set(data) - {"drifter"})
        if extra:
            raise ParameterError(f"{path}: unknown top-level key(s) {extra}; expected [drifter]")
        try:
            return cls.from_dict(data.get("drifter", {}))
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None

    def check_setpoint(self, r: float) -> float:
        """``r`` [m] as a float if it is a depth this drifter may be sent to, else ``ValueError``."""
        r = float(r)
        if not (math.isfinite(r) and 0.0 <= r <= self.max_depth):
            raise ValueError(
                f"depth setpoint must be finite and within [0, max_depth = {self.max_depth:g}] m "
                f"(positive down), got {r!r}"
            )
        return r


def corners(spread: float, names: tuple[str, ...] = MECHANICS) -> list[dict[str, float]]:
    """The factors ``1 +- spread`` of ``names``, every combination (``2 ** len(names)`` corners).

    For :meth:`DrifterParams.scaled`: the plants a model-error study runs a controller on.
    """
    return [{name: 1.0 + spread * sign for name, sign in zip(names, signs, strict=True)}
            for signs in itertools.product((-1, 1), repeat=len(names))]
