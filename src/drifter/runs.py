"""A run described once and executed once: :class:`RunSpec` and :func:`execute`.

A run is the drifter as it is (``truth``) and as its agent knows it (``known``), what it
measures (``sensors``), the water (``sea``), its faults, the setpoint or mission, the
agent (:class:`Agent`: a controller given the true state, or the on-board pilot over the
readings, optionally under the safety supervisor), the start state, the duration, the
sample time, the plant variant and the run's seed. :func:`execute` builds every part
from the spec and hands them to :func:`drifter.simulate`, the loop; the studies, the
scenarios, the campaigns and the fault table describe their runs as a ``RunSpec``.

Seeds: with ``seed`` set, every random part (the sensors, each random water model, each
random fault) draws from its own stream of the run's one seed
(:func:`drifter.seeding.seed_run`), its own ``seed`` the base of that stream; without,
each part draws from its own seed alone.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from drifter.controllers.base import make_controller
from drifter.params import DrifterParams
from drifter.progress import Progress
from drifter.result import Result

__all__ = ["BACKENDS", "Agent", "RunSpec", "execute"]

# How a pilot runs: the Python objects, or the same pilot as generated C (drifter.embedded).
BACKENDS = ("python", "c")


@dataclass(frozen=True)
class Agent:
    """What steers a run: a controller, alone or in the on-board pilot, supervised or not.

    Attributes
    ----------
    controller : str
        A registered controller name.
    options : mapping
        The controller's options (:func:`drifter.make_controller`).
    pilot : mapping or None
        ``None``: the controller alone, given the true state. A mapping: the on-board
        pilot over the readings, :func:`drifter.make_pilot` with these options beyond the
        controller (``estimator``, ``estimator_options``, ``hold``, ``starts_per_hour``,
        ``follow``, ``deadband``...).
    pilot_defaults : bool
        With a pilot: the controller's ``pilot_defaults`` under ``options`` (the pilot
        as :func:`drifter.make_pilot` makes it by name); False: the controller's own
        defaults (the paper's controllers as the paper tuned them, on readings).
    supervisor : mapping or None
        With a pilot: the safety supervisor over it with these limits
        (:func:`drifter.make_supervisor`); ``None``: none.
    hold : bool
        The controller alone wrapped in the hold (:class:`drifter.controllers.hold.Hold`:
        few starts once settled). The pilot's hold is its ``hold`` option.
    backend : str
        With a pilot: ``"python"``, or ``"c"``: the same pilot as generated C built on the
        host (:func:`drifter.embedded.compiled`; the controllers of
        :data:`drifter.embedded.CONTROLLERS`).
    """

    controller: str = "rate-mpc"
    options: Mapping[str, Any] = field(default_factory=dict)
    pilot: Mapping[str, Any] | None = None
    pilot_defaults: bool = True
    supervisor: Mapping[str, Any] | None = None
    hold: bool = False
    backend: str = "python"

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"agent: backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == "c" and self.pilot is None:
            raise ValueError("agent: backend 'c' runs the on-board pilot; give 'pilot' options too")
        if self.pilot is None and self.supervisor is not None:
            raise ValueError("agent: the supervisor watches a pilot; give 'pilot' options too")
        if self.pilot is not None and self.hold:
            raise ValueError("agent: a pilot's hold is its own 'hold' option, not the agent's")

    def build(self, known: DrifterParams, dt: float) -> Any:
        """The controller, pilot or supervised pilot, knowing ``known``, at sample time ``dt`` [s]."""
        from drifter.pilot import make_pilot

        if self.pilot is None:
            agent: Any = make_controller(self.controller, known, dt=dt, **self.options)
            if self.hold:
                from drifter.controllers.hold import Hold

                agent = Hold(agent)
            return agent
        pilot = dict(self.pilot)
        if self.pilot_defaults:
            agent = make_pilot(self.controller, known, dt=dt, **pilot, **self.options)
        else:
            controller = make_controller(self.controller, known.replace(neutral_offset=0.0), dt=dt,
                                         **self.options)
            agent = make_pilot(controller, known, **pilot)
        if self.backend == "c":
            from drifter.embedded import compiled

            agent = compiled(agent)
        if self.supervisor is not None:
            from drifter.safety.supervisor import make_supervisor

            agent = make_supervisor(agent, known, **self.supervisor)
        return agent


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run (see the module docstring).

    Attributes
    ----------
    agent : Agent or ControllerLike
        What steers the run; a controller or pilot object is used as it is (reset first).
    setpoint : float, sequence of (t_start, depth), callable or Mission
        The depth setpoint [m] (:func:`drifter.simulate.as_setpoint`), or a mission
        (:class:`drifter.mission.Mission`): its setpoint in the run's sea, for the true
        drifter (:meth:`~drifter.mission.Mission.setpoint`).
    duration : float
        Simulated time [s].
    truth : DrifterParams
        The drifter as it is: the plant's parameters.
    known : DrifterParams or None
        The drifter as its agent knows it; ``None``: ``truth``.
    sensors : Sensors or None
        What the drifter measures; ``None``: the truth (a pilot then reads it exactly).
    sea : Sea or None
        The water; ``None``: still water of uniform density.
    faults : sequence of Fault
        Faults of the plant and the sensors (:mod:`drifter.faults`).
    x0 : sequence of 3 floats or None
        Start ``[depth m, velocity m/s, actuator unit]``; ``None``: at rest at the
        surface, the actuator at the true drifter's neutral point there.
    dt : float
        Sample time [s].
    plant : str or Plant
        The plant variant (:func:`drifter.plant.make_plant`), or a plant object (built on
        ``truth``, and with ``sea`` in moving water).
    seed : int or None
        The run's seed (see the module docstring).
    """

    agent: Agent | Any
    setpoint: float | Sequence[tuple[float, float]] | Callable[[float], float]
    duration: float
    truth: DrifterParams = field(default_factory=DrifterParams)
    known: DrifterParams | None = None
    sensors: Any = None
    sea: Any = None
    faults: Sequence[Any] = ()
    x0: Sequence[float] | None = None
    dt: float = 1.0
    plant: Any = "exact"
    seed: int | None = None

    @property
    def knowledge(self) -> DrifterParams:
        """The drifter as the agent knows it."""
        return self.known if self.known is not None else self.truth


def execute(spec: RunSpec, progress: Progress | None = None) -> Result:
    """The run of ``spec``: its parts built, run by :func:`drifter.simulate`."""
    from drifter.seeding import seed_run
    from drifter.simulate import simulate

    agent = spec.agent.build(spec.knowledge, spec.dt) if isinstance(spec.agent, Agent) else spec.agent
    sensors, sea, faults = spec.sensors, spec.sea, list(spec.faults) or None
    if spec.seed is not None:
        sensors, sea, faults = seed_run(spec.seed, sensors=sensors, sea=sea, faults=faults)
    x0 = list(spec.x0) if spec.x0 is not None else [0.0, 0.0, spec.truth.neutral_point(0.0)]
    setpoint = spec.setpoint
    if callable(getattr(setpoint, "setpoint", None)):  # a mission: in this run's (seeded) sea
        setpoint = setpoint.setpoint(sea, 0.0, spec.truth)
    return simulate(agent, setpoint, spec.duration, params=spec.truth, x0=x0, dt=spec.dt,
                    plant=spec.plant, progress=progress, sensors=sensors, sea=sea, faults=faults)
