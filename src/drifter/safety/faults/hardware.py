"""The drifter's hardware in a simulation: the plant with its faults and its drop weight, the
sensors with theirs.

:class:`Hardware` wraps a plant (``advance(x, u_c, dt, actuator, t)``, as the closed loop
calls it once a sample, ``t = k dt`` the start of the ``k``-th sample). At
each sample it applies the plant faults active then (:class:`~drifter.safety.faults.models.Actuation`):
a dead pump or a valve stuck closed leaves the actuator where it is when asked to move
that way; a valve stuck open drives it toward the sinking end stop unless the pump runs,
and slows the pump by its own flow; a weak pump or a run-down battery runs the exact
plant with a smaller ``k_p``; a leak adds its force as the exact plant's ``load``. It
also answers the on-board computer's release line: once the agent's ``release``
attribute is true, the drop weight (``params.drop_weight`` N) is gone for good. With no
fault active and the weight on, the wrapped plant steps as it is, bit for bit.

:class:`FaultySensors` applies the sensor faults to the readings of a
:class:`~drifter.sensors.Sensors`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from drifter.plant import PUMP, VALVE, ActuatorState, Plant, StepReport
from drifter.safety.faults.models import Actuation, PlantFault, SensorFault
from drifter.sensors import Readings, Sensors

__all__ = ["FaultySensors", "Hardware", "attach"]

HEALTHY = Actuation()


class Hardware:
    """A plant with faults and a releasable drop weight (see the module docstring).

    Parameters
    ----------
    plant : Plant
        The plant; plant faults and the release need the exact :class:`~drifter.plant.Plant`.
    faults : sequence of PlantFault
    agent : object, optional
        The on-board computer whose ``release`` attribute, once true, drops the weight.
    """

    def __init__(self, plant: Plant, faults: Sequence[PlantFault] = (), agent: Any = None) -> None:
        if type(plant) is not Plant:
            raise ValueError(f"plant faults and the drop weight need the exact plant, not {plant.name!r}")
        self.plant, self.faults, self.agent = plant, tuple(faults), agent
        self.params, self.name, self.sea = plant.params, plant.name, plant.sea
        self.t = 0.0
        self.released_at: float | None = None
        self.last: StepReport | None = None
        self._variant: tuple[tuple[float, float], Plant] | None = None

    def actuation(self, t: float) -> Actuation:
        """The plant faults' effect at ``t`` [s]."""
        actuation = HEALTHY
        for fault in self.faults:
            if t >= fault.onset:
                actuation = fault.apply(t, actuation)
        return actuation

    def advance(self, x: Any, u_c: float, dt: float, actuator: ActuatorState | None = None,
                t: float | None = None) -> StepReport:
        """One sample of the plant under the faults active at its start (see the module docstring).

        ``t`` [s] is the sample's start (default: the wrapper's own count of samples).
        """
        t = self.t if t is None else float(t)
        self.t = t + dt
        if self.released_at is None and getattr(self.agent, "release", False):
            self.released_at = t
        actuation = self.actuation(t)
        load = actuation.load - (self.params.drop_weight if self.released_at is not None else 0.0)
        if actuation == HEALTHY and load == 0.0:
            self.last = self.plant.advance(x, u_c, dt, actuator, t=t)
        else:
            self.last = self._faulty_step(np.asarray(x, dtype=float), float(u_c), dt, actuator,
                                          actuation, load, t)
        return self.last

    def _faulty_step(self, x: np.ndarray, u_c: float, dt: float, actuator: ActuatorState | None,
                     actuation: Actuation, load: float, t: float) -> StepReport:
        p = self.params
        u = float(x[2])
        rate = actuation.pump * p.k_p
        if actuation.valve == "open":
            rate -= p.valve_rate(float(x[0]))  # the pump works against the open valve
            if not (u_c < u and rate > 0.0):
                u_c = p.u_max  # the pump off or beaten: the valve drains toward the sinking stop
        if u_c < u and rate <= 0.0:
            u_c = u  # a dead pump moves nothing
        if u_c > u and actuation.valve == "closed":
            u_c = u
        device = actuator.device if actuator else 0
        if (device == PUMP and rate <= 0.0) or (device == VALVE and actuation.valve == "closed"):
            actuator = None  # the failed device stopped
        return self._plant(rate if rate > 0.0 else p.k_p, load).advance(x, u_c, dt, actuator, t=t)

    def _plant(self, k_p: float, load: float) -> Plant:
        """The exact plant with pump rate ``k_p`` [unit/s] and ``load`` [N] (the last one kept)."""
        key = (k_p, load)
        if self._variant is None or self._variant[0] != key:
            params = self.params if k_p == self.params.k_p else self.params.replace(k_p=k_p)
            self._variant = key, Plant(params, self.plant.rtol, self.plant.atol, sea=self.sea,
                                       load=self.plant.load + load)
        return self._variant[1]


class FaultySensors:
    """Sensors whose readings the sensor faults corrupt from their onsets.

    Parameters
    ----------
    sensors : Sensors
    faults : sequence of SensorFault
    """

    def __init__(self, sensors: Sensors, faults: Sequence[SensorFault]) -> None:
        self.sensors, self.faults = sensors, tuple(faults)

    def reset(self) -> None:
        self.sensors.reset()
        for fault in self.faults:
            fault.reset()

    def read(self, t: float, x: Any) -> Readings:
        """The sensors' readings at ``t`` [s], then each active fault's."""
        readings = self.sensors.read(t, x)
        for fault in self.faults:
            if t >= fault.onset:
                readings = fault.corrupt(t, readings)
        return readings

    def settings(self) -> dict[str, Any]:
        """The sensors' settings (the faults are in the run's own record)."""
        return self.sensors.settings()


def attach(plant: Plant, sensors: Sensors | None, faults: Sequence[Any] | None,
           agent: Any) -> tuple[Any, Any]:
    """The plant and sensors a run steps: with ``faults`` applied and the agent's release line wired.

    Unchanged when there is nothing to add (no fault; no agent with a ``release``
    attribute on a drifter with a drop weight) or the plant is already a
    :class:`Hardware`. A sensor fault with no sensors given corrupts ideal ones.
    """
    faults = list(faults or ())
    plant_faults = [f for f in faults if isinstance(f, PlantFault)]
    sensor_faults = [f for f in faults if isinstance(f, SensorFault)]
    unknown = [f for f in faults if not isinstance(f, (PlantFault, SensorFault))]
    if unknown:
        raise TypeError(f"not a fault: {unknown[0]!r} (see drifter.safety.faults)")
    releasable = hasattr(agent, "release") and plant.params.drop_weight > 0.0
    if not isinstance(plant, Hardware) and (plant_faults or releasable):
        plant = Hardware(plant, plant_faults, agent)
    if sensor_faults:
        sensors = FaultySensors(sensors if sensors is not None else Sensors.ideal(), sensor_faults)
    return plant, sensors
