"""``drifter/DepthKeeping-v0``: depth keeping on the exact plant, seen through the drifter's sensors.

Each step holds an actuator target for one sample on the exact hybrid plant, in still
water or in a :class:`~drifter.sea.Sea` (:class:`drifter.simulate.ZeroOrderHold`, the loop
:func:`drifter.simulate` runs); the agent sees what a pilot sees: the sensors' readings and
the setpoint.

Spaces
------
Observation, ``Box(3,)`` float64: ``[depth reading m, actuator reading unit, setpoint m]``
(:data:`OBSERVATIONS`), read by :class:`drifter.sensors.Sensors` (default
:meth:`~drifter.sensors.Sensors.default`: 1 cm depth noise, 2 mm resolution, 0.5 unit flow
noise). Readings are clipped to the sensors' full scale, 10 % of the rated range beyond
each end (depth ``[-0.1, 1.1] max_depth``, actuator ``u_min, u_max -+ 0.1 span``). The
velocity is not observed: no drifter measures it.

Action, ``Box(1,)`` float64 in ``[-1, 1]``: the actuator target ``u_c`` scaled to the end
stops, ``-1 -> u_min`` (the pump runs), ``+1 -> u_max`` (the valve runs), linear between
(:meth:`DepthKeepingEnv.target`, :meth:`DepthKeepingEnv.action`). The actuator moves
toward the target at its device's rate and stops there. A target within 1e-9 of the span
of where the actuator is holds it (no start). :class:`~drifter.envs.PumpHoldValve` gives
the three discrete commands.

Reward
------
Per step ``k`` (the target held over ``[t_k, t_k + dt)``)::

    reward_k = -(w_depth (d_{k+1} - r_k)^2 dt + w_starts starts_k + w_energy E_k)

with the true pressure depth ``d`` [m] at the step's end (the depth itself but under
surface waves, :meth:`drifter.sea.Sea.pressure_depth`), the setpoint ``r_k`` [m] shown in the
observation, the devices started in the step and their electrical energy ``E_k`` [J]
(:func:`drifter.energy.sample_energy`). Weights: :class:`Reward` (defaults 1 /(m^2 s),
0.1 a start, 0.01 /J: a metre off for a second costs as much as 10 starts or 100 J; the
pump costs about 6 J/s at 10 m).

Episodes
--------
``duration`` s (truncated after ``round(duration / dt)`` steps; never terminated: a drifter
has no terminal state); by default the mission's length, or 600 s. Each starts at ``x0``
(default at rest at the surface, actuator 0) with the setpoint of the ``mission``
(:mod:`drifter.missions.mission`: holds, ramps, isopycnals, its first ramp from ``x0``'s depth), or
of one of ``missions`` drawn for the episode from its generator (the episode then lasts
that mission's length unless ``duration`` is given; ``info["mission"]`` names it), or
``setpoint`` (any form :func:`drifter.simulate.as_setpoint` takes), or without either a
dive to a depth drawn uniformly from ``depth_range``.
``reset(options={"setpoint": ..., "x0": ...})`` overrides them for one episode.

Seeds: each episode draws one seed from its generator (``np_random``, seeded by
``reset(seed=...)``), and its ``SeedSequence`` (:mod:`drifter.seeding`) reseeds the
sensors' noise and the sea's random motion (turbulence), each on its own stream, their
own seeds the base (:attr:`DepthKeepingEnv.episode_sea` is the episode's sea); the drawn
mission or depth come from the generator after it. An episode is fixed by the seed of its
``reset`` and the actions, and another seed meets other noise and other water.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from drifter.energy import EnergyModel, sample_energy
from drifter.missions.mission import Mission, load_mission
from drifter.options import OptionSet
from drifter.params import DrifterParams
from drifter.plant import make_plant
from drifter.sea import Sea
from drifter.seeding import seed_run
from drifter.sensors import Sensors
from drifter.simulate import Setpoint, ZeroOrderHold, as_setpoint, check_start

__all__ = ["OBSERVATIONS", "DepthKeepingEnv", "Reward"]

OBSERVATIONS = ("depth_reading", "actuator_reading", "setpoint")
_FULL_SCALE = 0.1  # the sensors' range beyond the rated one, as a fraction of it
_HOLD = 1e-9  # a target this close to the actuator (fraction of the span) holds it


@dataclass(frozen=True)
class Reward(OptionSet):
    """Weights of the reward (see the module docstring); an unknown weight is refused by name.

    Attributes
    ----------
    depth : float
        Per squared metre of depth error per second [1/(m^2 s)].
    starts : float
        Per device start.
    energy : float
        Per joule of actuator energy [1/J].
    """

    kind: ClassVar[str] = "reward"
    depth: float = 1.0
    starts: float = 0.1
    energy: float = 0.01

    def validate(self) -> None:
        for name in ("depth", "starts", "energy"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"reward weight {name!r} must be finite and >= 0, got {value!r}")


def _without_dropouts(sensors: Sensors) -> Sensors:
    if sensors.pressure.dropout or sensors.flow.dropout:
        raise ValueError("sensors with dropouts give NaN readings, which no Box holds: "
                         "set dropout=0, or run a pilot with its estimator (drifter.simulate)")
    return sensors


def _full_scale(p: DrifterParams) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the observation: the sensors' full scale, then the setpoint's range."""
    span, depth_scale = p.u_max - p.u_min, _FULL_SCALE * p.max_depth
    low = np.array([-depth_scale, p.u_min - _FULL_SCALE * span, 0.0])
    high = np.array([p.max_depth + depth_scale, p.u_max + _FULL_SCALE * span, p.max_depth])
    return low, high


class DepthKeepingEnv(gym.Env):
    """Depth keeping of a buoyancy-driven drifter (see the module docstring); every argument keyword-only.

    Parameters
    ----------
    params : DrifterParams, optional
        The drifter (the plant's truth); paper values by default.
    setpoint : float, callable or sequence of (t_start, depth), optional
        The setpoint [m] of every episode (:func:`drifter.simulate.as_setpoint`).
    mission : Mission or str, optional
        The mission of every episode (a :class:`~drifter.missions.mission.Mission`, a built-in's
        name or a TOML file, :func:`drifter.missions.mission.load_mission`); not with ``setpoint``.
    missions : sequence of Mission or str, optional
        Missions to draw each episode's from (uniformly); not with ``mission`` or
        ``setpoint``.
        Without either, each episode dives to a depth drawn from ``depth_range``.
    sea : Sea, optional
        The water (:class:`drifter.sea.Sea`: its motion and stratification); still water by
        default. Each episode reseeds its random motion (:attr:`episode_sea`). A mission
        that keeps an isopycnal needs one with a density profile.
    depth_range : (float, float)
        Bounds [m] of the drawn dive depth.
    duration : float, optional
        Episode length [s]; by default the mission's, or 600 s.
    dt : float
        Sample time [s]: one step.
    x0 : sequence of 3 floats, optional
        Start state ``[depth m, velocity m/s, actuator unit]``; at rest at the surface by
        default.
    sensors : Sensors, optional
        The sensor models (:meth:`Sensors.default` by default); each episode reseeds
        them. Dropouts are refused: a missing reading has no place in a Box.
    reward : Reward or mapping, optional
        The reward's weights (a mapping: of :class:`Reward`'s; default its defaults).
    energy : EnergyModel or mapping, optional
        The actuator's energy model of the reward (a mapping: of
        :class:`~drifter.energy.EnergyModel`'s options).

    Attributes
    ----------
    episode_sea : Sea or None
        The sea of the current episode: ``sea`` with its random water models on the
        episode's streams (``sea`` itself before the first reset, or when nothing in it is
        random).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, *, params: DrifterParams | None = None, setpoint: Setpoint | None = None,
                 mission: Mission | str | None = None, sea: Sea | None = None,
                 depth_range: tuple[float, float] = (1.0, 10.0), duration: float | None = None,
                 dt: float = 1.0, x0: Sequence[float] | None = None, sensors: Sensors | None = None,
                 reward: Reward | Mapping[str, float] | None = None,
                 energy: EnergyModel | Mapping[str, float] | None = None,
                 missions: Sequence[Mission | str] | None = None) -> None:
        self.params = p = params or DrifterParams()
        if sum(x is not None for x in (setpoint, mission, missions)) > 1:
            raise ValueError("give a setpoint, a mission or missions, not two of them")
        self.mission = None if mission is None else load_mission(mission)
        self.missions = tuple(load_mission(m) for m in missions or ())
        if missions is not None and not self.missions:
            raise ValueError("missions must name at least one mission")
        self.sea = sea
        self._fixed_length = duration is not None
        if duration is None:
            duration = self.mission.duration if self.mission is not None else 600.0
        if not (math.isfinite(dt) and dt > 0 and math.isfinite(duration) and duration >= dt):
            raise ValueError(f"need dt > 0 and duration >= dt [s], got dt={dt!r}, duration={duration!r}")
        low, high = (p.check_setpoint(v) for v in depth_range)
        if low > high:
            raise ValueError(f"depth_range must be (low, high), got {depth_range!r}")
        self.sensors = _without_dropouts(sensors or Sensors.default())
        self.dt, self.steps, self.depth_range = float(dt), int(round(duration / dt)), (low, high)
        self.reward_weights, self.energy_model = Reward.of(reward), EnergyModel.of(energy)
        self._setpoint = None if setpoint is None else as_setpoint(setpoint, p)
        self._x0 = check_start(x0, p)
        for m in (self.mission, *self.missions):
            if m is not None:
                m.setpoint(sea, self._x0[0], p)  # refuses what the mission cannot run in
        self.episode_sea = sea
        self._plant = make_plant("exact", p, sea=sea)
        self._mid, self._half = 0.5 * (p.u_max + p.u_min), 0.5 * (p.u_max - p.u_min)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
        self._low, self._high = _full_scale(p)
        self.observation_space = gym.spaces.Box(self._low, self._high, (3,), np.float64)
        self._held: ZeroOrderHold | None = None

    # -- actions in actuator units ----------------------------------------------------

    def target(self, action: Any) -> float:
        """The actuator target [unit] of ``action`` (in ``[-1, 1]``, clipped there)."""
        a = min(max(float(np.asarray(action, dtype=float).reshape(-1)[0]), -1.0), 1.0)
        return self._mid + a * self._half

    def action(self, target: float) -> np.ndarray:
        """The action, shape (1,), that asks for the actuator target ``target`` [unit]."""
        a = (min(max(float(target), self.params.u_min), self.params.u_max) - self._mid) / self._half
        return np.array([a])

    @property
    def state(self) -> np.ndarray:
        """The true state ``[depth m, velocity m/s, actuator unit]`` (not observed by the agent)."""
        return self._holder().x.copy()

    # -- the Gymnasium API ------------------------------------------------------------

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options`` may hold ``"setpoint"`` and ``"x0"`` for this one."""
        super().reset(seed=seed)
        options = options or {}
        rng = self.np_random
        seeded = seed_run(int(rng.integers(2**63)), sensors=self.sensors, sea=self.sea)
        self._sensors = seeded.sensors
        if seeded.sea is not self.episode_sea:  # another realization of the water: its own plant
            self.episode_sea = seeded.sea
            self._plant = make_plant("exact", self.params, sea=seeded.sea)
        x = check_start(options["x0"], self.params) if "x0" in options else self._x0.copy()
        drawn = self.missions[int(rng.integers(len(self.missions)))] if self.missions else None
        self._reference = self._episode_setpoint(options.get("setpoint"), float(x[0]), rng, drawn)
        if drawn is not None and not self._fixed_length:
            self.steps = int(round(drawn.duration / self.dt))
        self._held = ZeroOrderHold(self._plant, x)
        self._k = 0
        obs = self._observe()
        info = {"t": 0.0, "state": x.copy()}
        return obs, info if drawn is None else {**info, "mission": drawn.name}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold the target of ``action`` for one sample; observation, reward, terminated, truncated, info."""
        held = self._holder()
        u_c = self.target(action)
        if abs(u_c - held.x[2]) <= _HOLD * 2.0 * self._half:
            u_c = float(held.x[2])
        t = self._k * self.dt
        r = self._reference(t)
        depth = float(held.x[0])
        report, _ = held.hold(u_c, t, self.dt)
        self._k += 1
        energy = float(sample_energy(depth, report.pump_time, report.valve_time, report.starts,
                                     self.params, self.energy_model))
        error = self._pressure_depth(self._k * self.dt, float(report.x[0])) - r
        w = self.reward_weights
        reward = -(w.depth * error * error * self.dt + w.starts * report.starts + w.energy * energy)
        info = {"t": self._k * self.dt, "state": report.x.copy(), "target": u_c, "starts": report.starts,
                "energy_J": energy, "depth_error_m": error}
        return self._observe(), reward, False, self._k >= self.steps, info

    # -- parts ------------------------------------------------------------------------

    def _holder(self) -> ZeroOrderHold:
        if self._held is None:
            raise RuntimeError("call reset() first")
        return self._held

    def _episode_setpoint(self, setpoint: Setpoint | None, d0: float, rng: np.random.Generator,
                          drawn: Mission | None = None):
        if setpoint is not None:
            return as_setpoint(setpoint, self.params)
        mission = drawn or self.mission
        if mission is not None:
            return as_setpoint(mission.setpoint(self.episode_sea, d0, self.params), self.params)
        if self._setpoint is not None:
            return self._setpoint
        return as_setpoint(float(rng.uniform(*self.depth_range)), self.params)

    def _pressure_depth(self, t: float, depth: float) -> float:
        """The pressure at ``depth`` [m] as a depth: what the pressure sensor reads, what the hold is of."""
        return depth if self.episode_sea is None else self.episode_sea.pressure_depth(t, depth)

    def _observe(self) -> np.ndarray:
        t = self._k * self.dt
        x = self._held.x
        sensed = np.array([self._pressure_depth(t, float(x[0])), x[1], x[2]])
        readings = self._sensors.read(t, sensed)
        obs = np.array([readings.depth, readings.actuator, self._reference(t)])
        return np.clip(obs, self._low, self._high)
