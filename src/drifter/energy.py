"""What the actuator costs: an energy model of the pump and the valve, and starts per hour.

The pump pushes oil into the outer bladder against the pressure difference across it,
``dp = k_dp d + dp0`` [MPa]; its electrical energy is the hydraulic work ``dp V`` over
its efficiency, plus the motor's running power and a start-up cost. The valve lets sea
pressure push the oil back: it costs only its solenoid (a start-up pulse and a holding
power while open). One actuator unit displaces ``k_uF / k_dp`` mL (the buoyancy
``k_uF`` N of ``rho g`` per m^3, ``rho g = k_dp`` MPa/m): 0.86 mL for the paper's drifter.

Defaults (assumptions to set from one's own hardware): efficiency 0.22, the APEX
float's measured budget (about 37 J per mL pumped at 800 dbar: 8 J of hydraulic work);
motor 2 W while running, 1 J per pump start; solenoid 1 W while open, 0.5 J per opening.
The endurance of a hold (:func:`endurance_hours`) is that of a battery whose usable energy
for the actuator is ``battery_wh``, 100 Wh by default (an assumption: a small drifter's
10 Ah pack at 10 V, all of it for the actuator; the sensors and the computer draw too).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from drifter.options import OptionSet
from drifter.params import DrifterParams

__all__ = ["EnergyModel", "actuator_energy", "endurance_hours", "sample_energy", "starts_per_hour"]


@dataclass(frozen=True)
class EnergyModel(OptionSet):
    """Energy of the actuator's devices (see the module docstring); an unknown option is refused by name.

    Attributes
    ----------
    pump_efficiency : float
        Hydraulic work over electrical energy, in (0, 1].
    pump_power : float
        Electrical power of the running motor beyond the hydraulic work [W].
    pump_start : float
        Energy of one pump start [J].
    valve_power : float
        Holding power of the open solenoid [W].
    valve_start : float
        Energy of one valve opening [J].
    battery_wh : float
        Usable battery energy for the actuator [Wh] (an assumption, see the module docstring).
    """

    kind: ClassVar[str] = "energy model"
    pump_efficiency: float = 0.22
    pump_power: float = 2.0
    pump_start: float = 1.0
    valve_power: float = 1.0
    valve_start: float = 0.5
    battery_wh: float = 100.0

    def validate(self) -> None:
        if not 0.0 < self.pump_efficiency <= 1.0:
            raise ValueError(f"option 'pump_efficiency' must be in (0, 1], got {self.pump_efficiency!r}")
        self.check_positive("pump_power", "pump_start", "valve_power", "valve_start", allow_zero=True)
        self.check_positive("battery_wh")


def _samples(result: object) -> tuple[np.ndarray, ...]:
    n = len(result.t) - 1
    return (np.asarray(result.depth[:n]), np.nan_to_num(result.pump_time[:n]),
            np.nan_to_num(result.valve_time[:n]), np.nan_to_num(result.starts[:n]))


def sample_energy(depth: np.ndarray | float, pump_time: np.ndarray | float, valve_time: np.ndarray | float,
                  starts: np.ndarray | float, params: DrifterParams | None = None,
                  model: EnergyModel | Mapping[str, Any] | None = None) -> np.ndarray:
    """Electrical energy [J] of the actuator in each sample (arrays of equal shape, or floats).

    ``depth`` [m] at the sample's start, ``pump_time`` and ``valve_time`` [s] in it,
    ``starts`` its device starts. A start in a sample in which only the pump ran is a
    pump start, only the valve a valve start; in a sample with both, one of each.
    """
    p = params or DrifterParams()
    m = EnergyModel.of(model)
    depth, pump, valve, starts = (np.asarray(a, dtype=float) for a in (depth, pump_time, valve_time, starts))
    ml_per_unit = p.k_uF / p.k_dp
    dp = np.maximum(p.k_dp * depth + p.dp0, 0.0)  # [MPa]; MPa x mL = J
    hydraulic = dp * pump * p.k_p * ml_per_unit
    both = (pump > 0) & (valve > 0)
    pump_starts = np.where(both, 1.0, np.where(pump > 0, starts, 0.0))
    valve_starts = np.where(both, np.maximum(starts - 1.0, 0.0), np.where(valve > 0, starts, 0.0))
    return (hydraulic / m.pump_efficiency + m.pump_power * pump + m.pump_start * pump_starts
            + m.valve_power * valve + m.valve_start * valve_starts)


def endurance_hours(energy_j_per_h: float, model: EnergyModel | Mapping[str, Any] | None = None) -> float:
    """Hours [h] the battery (``model.battery_wh``) lasts at ``energy_j_per_h`` [J/h] of actuator use.

    ``inf`` when the actuator uses nothing.
    """
    rate = float(energy_j_per_h)
    if not (rate >= 0.0):
        raise ValueError(f"energy per hour must be >= 0 J/h, got {energy_j_per_h!r}")
    battery = 3600.0 * EnergyModel.of(model).battery_wh
    return battery / rate if rate > 0.0 else float("inf")


def actuator_energy(result: object, params: DrifterParams | None = None,
                    model: EnergyModel | Mapping[str, Any] | None = None) -> float:
    """Electrical energy [J] the actuator used over a run (:class:`drifter.result.Result`).

    The sum of :func:`sample_energy` over the run's samples.
    """
    return float(np.sum(sample_energy(*_samples(result), params, model)))


def starts_per_hour(result: object, since: float = 0.0) -> float:
    """Device starts per hour over the run from ``since`` [s] on."""
    n = len(result.t) - 1
    sel = np.asarray(result.t[:n]) >= since
    hours = max(float(np.sum(np.diff(result.t)[sel])) / 3600.0, 1e-12)
    return float(np.nansum(np.asarray(result.starts[:n])[sel])) / hours
