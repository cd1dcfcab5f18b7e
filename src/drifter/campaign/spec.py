"""The campaign spec: what a campaign runs, parsed, checked and enumerated into runs.

A spec is a TOML file with one table, ``[campaign]`` (the format: ``docs/campaigns.md``).
The campaign is the product ``controllers x (setpoints + scenarios) x seeds``: a setpoint
run is a dive from rest at the surface (neutral, ``x0 = [0, 0, truth.neutral_point(0)]``)
to its setpoint; a scenario run (:mod:`drifter.missions.scenario`) is the scenario's mission in its
sea, for its duration, on the drifter of the seed with the scenario's changes
(``[scenario.drifter]``), with the scenario's sensors and sea reseeded by the run's seed.

Random draws, all from the run's one sequence ``SeedSequence(seed)``, each part on its own
stream of it (:mod:`drifter.seeding`; ``child`` keys a stream by the part's name):

- the plant: each perturbed parameter ``p`` with relative half-width ``f`` is
  ``base_p * (1 + f * U)``, ``U = default_rng(child(seed, "perturb", p)).uniform(-1, 1)``:
  a parameter's draw depends on the seed and its name alone (adding a parameter to the
  perturbation leaves the others' draws as they were);
- the sensors' noise: :meth:`drifter.sensors.Sensors.default` (a scenario's: its own
  sensors) on the stream ``child(seed, "sensors")``;
- a scenario's sea: each random water model (turbulence) on ``child(seed, "sea", model,
  rank)``, its own ``seed`` in the scenario file the base of its draws.

Another seed draws another drifter, other noise and other water; the same seed gives the
same drifter, the same noise and the same water to every controller and setpoint (common
random numbers: controllers are compared on the same drifters in the same seas), and
reproduces a run bit for bit.

Every run has a ``run_id``: a hash of its full configuration (controller, setpoint,
seed, run settings, base drifter, perturbation, and the effective options of everything
on board: controller, hold, estimator, sensors), so a run is recognised across restarts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from drifter.controllers import controller_names
from drifter.controllers.base import ControllerLike, controller_class
from drifter.estimators import estimator_names
from drifter.io import jsonable, read_toml, tomlable
from drifter.missions.scenario import Scenario, load_scenario
from drifter.options import Options
from drifter.params import DrifterParams
from drifter.pilot import Pilot
from drifter.plant import plant_names
from drifter.runs import BACKENDS, Agent, RunSpec
from drifter.seeding import PERTURB, child, seed_run
from drifter.sensors import Sensors
from drifter.simulate import check_series_fits

__all__ = ["MAX_RUNS", "SCHEME", "CampaignSpec", "Run", "Settings", "spec_difference"]

# Version of the run_id hash and of the random draws: part of every run_id, so a change
# of either can never pass rows of the old kind off as rows of the new.
SCHEME = 2
SENSORS = ("default", "ideal")
DERIVED = ("on_board", "scheme")  # what the canonical form adds to the [campaign] table
NO_ESTIMATOR = "none"
# The most runs a campaign may hold: each is enumerated and hashed when the campaign
# starts (about 30 us and 300 bytes a run, so 30 s and 300 MB at this limit), and a
# billion seeds were a MemoryError while the spec was read. Split a larger study.
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Settings(Options):
    """How every run of a campaign is run and scored.

    Attributes
    ----------
    dt : float
        Sample time [s].
    duration : float
        Simulated time of a run [s].
    window : float
        Steady window [s] at the end of a run: the steady metrics and the settling hold
        time (:func:`drifter.metrics.summarize`); less than ``duration``.
    plant : str
        Plant variant (:func:`drifter.plant.make_plant`).
    sensors : str
        ``"default"`` (:meth:`Sensors.default`, reseeded by the run's seed) or ``"ideal"``.
    estimator : str
        The pilot's estimator (:func:`drifter.make_estimator`), or ``"none"``: the
        controller is given the true state (the paper's setting; sensors ``"ideal"``).
    hold : bool
        Wrap the controller in the hold (:class:`drifter.controllers.hold.Hold`).
    backend : str
        ``"python"``, or ``"c"``: the pilot as generated C built on the host
        (:mod:`drifter.embedded`; needs an estimator and a C compiler).
    """

    kind: ClassVar[str] = "campaign setting"
    duration: float = 800.0
    window: float = 200.0
    plant: str = "exact"
    sensors: str = "default"
    estimator: str = "ekf"
    hold: bool = True
    backend: str = "python"

    def to_dict(self) -> dict[str, Any]:
        # The Python backend is left out, so campaigns from before the C backend keep their run_ids.
        values = super().to_dict()
        if values["backend"] == "python":
            del values["backend"]
        return values

    def validate(self) -> None:
        self.check_positive("duration", "window")
        if self.window >= self.duration:
            raise ValueError(f"window ({self.window:g} s) must be shorter than duration "
                             f"({self.duration:g} s)")
        if self.duration < self.dt:
            raise ValueError(f"duration ({self.duration:g} s) must be at least dt ({self.dt:g} s)")
        try:
            check_series_fits(self.duration, self.dt)
        except ValueError as exc:
            raise ValueError(f"campaign.duration / campaign.dt: {exc}") from None
        _one_of("plant", self.plant, plant_names())
        _one_of("sensors", self.sensors, SENSORS)
        _one_of("estimator", self.estimator, [*estimator_names(), NO_ESTIMATOR])
        _one_of("backend", self.backend, BACKENDS)
        if self.backend == "c" and self.estimator == NO_ESTIMATOR:
            raise ValueError('backend = "c" runs the on-board pilot: give it an estimator')
        if self.estimator == NO_ESTIMATOR and self.sensors != "ideal":
            raise ValueError('estimator = "none" gives the controller the true state: sensors must be '
                             '"ideal"')


@dataclass(frozen=True)
class Run:
    """One run of a campaign: a controller diving to a setpoint (or in a scenario, ``setpoint``
    NaN) on the drifter of a seed."""

    controller: str
    setpoint: float
    seed: int
    run_id: str
    scenario: str = ""


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed, checked campaign (build it with :meth:`load` or :meth:`from_mapping`).

    Attributes
    ----------
    controllers : tuple of str
        Registered controller names.
    setpoints : tuple of float
        Dive depths [m], each in ``(0, drifter.max_depth]``.
    seeds : tuple of int
        Seeds (each >= 0) of the drifters and their noise.
    scenarios : tuple of str
        Scenario names or TOML files (:func:`drifter.missions.scenario.load_scenario`).
    settings : Settings
    perturb : dict
        Parameter name -> relative half-width ``f`` in ``[0, 1)`` of its uniform draw.
    drifter : DrifterParams
        The drifter as its datasheet says: what the controllers and the estimator know,
        and the centre of the perturbation.
    options : dict
        Controller name -> its options (over its defaults).
    """

    controllers: tuple[str, ...]
    setpoints: tuple[float, ...]
    seeds: tuple[int, ...]
    scenarios: tuple[str, ...] = ()
    settings: Settings = dataclasses.field(default_factory=Settings)
    perturb: Mapping[str, float] = dataclasses.field(default_factory=dict)
    drifter: DrifterParams = dataclasses.field(default_factory=DrifterParams)
    options: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    # Controller name -> the effective options of what runs on board (and the sensors'):
    # building every controller once here fails a bad option now, not in every run.
    on_board_settings: Mapping[str, dict[str, Any]] = dataclasses.field(init=False, repr=False,
                                                                         compare=False)

    LISTS: ClassVar[tuple[str, ...]] = ("controllers", "setpoints", "seeds", "scenarios")
    TABLES: ClassVar[tuple[str, ...]] = ("perturb", "drifter", "options")

    # -- parsing -----------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path, drifter: DrifterParams | None = None) -> CampaignSpec:
        """Read a spec file; any problem is a ``ValueError`` naming the file and the key.

        ``drifter``: the drifter of a spec that has no ``[campaign.drifter]`` table (one
        with such a table is refused: the drifter would be given twice).
        """
        data = read_toml(path)
        if drifter is not None:
            table = data.get("campaign")
            if isinstance(table, dict) and "drifter" in table:
                raise ValueError(f"{path} has a [campaign.drifter] table: give the drifter there or "
                                 "by --params, not both")
            if isinstance(table, dict):
                data["campaign"] = {**table, "drifter": drifter.to_dict()}
        try:
            return cls.from_mapping(data)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> CampaignSpec:
        """Build from a mapping with a ``campaign`` table (as a spec file holds it)."""
        # A campaign folder's spec.toml is a spec too: its derived tables are made anew here
        # (and compared with the folder's when the campaign starts).
        extra = sorted(set(data) - {"campaign", *DERIVED})
        if extra:
            raise ValueError(f"unknown top-level key(s) {extra}; a spec has one table, [campaign]")
        table = data.get("campaign")
        if not isinstance(table, Mapping):
            raise ValueError("a spec needs a [campaign] table")
        known = [*cls.LISTS, *cls.TABLES, *Settings.known()]
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise ValueError(f"unknown key(s) {unknown} in [campaign]; known: {', '.join(known)}")
        drifter = DrifterParams.from_dict(dict(_table(table, "drifter")))
        controllers = _controllers(table.get("controllers"))
        scenarios = _scenarios(table.get("scenarios", []))
        # Dives, scenarios or both: setpoints may be left out only when scenarios are given.
        dives = "setpoints" in table or not scenarios
        setpoints = _setpoints(table.get("setpoints"), drifter) if dives else ()
        seeds = _seeds(table.get("seeds", 1))
        _check_runs(len(controllers) * (len(setpoints) + len(scenarios)), len(seeds))
        return cls(
            controllers=controllers,
            setpoints=setpoints,
            seeds=seeds,
            scenarios=scenarios,
            settings=_settings(table),
            perturb=_perturb(_table(table, "perturb")),
            drifter=drifter,
            options=_options(_table(table, "options"), controllers),
        )

    def __post_init__(self) -> None:
        settings = {c: self._on_board_settings(c) for c in self.controllers}
        object.__setattr__(self, "on_board_settings", settings)
        # Loaded once: a bad scenario fails here; its whole content enters its runs' ids.
        object.__setattr__(self, "_scenarios", {name: load_scenario(name) for name in self.scenarios})
        for name, scenario in self._scenarios.items():
            try:  # a scenario runs for its mission's time
                check_series_fits(scenario.duration, self.settings.dt)
            except ValueError as exc:
                raise ValueError(f"campaign.scenarios: {name!r}: {exc}") from None

    def scenario(self, name: str) -> Scenario:
        """The loaded scenario ``name`` (one of :attr:`scenarios`)."""
        return self._scenarios[name]

    # -- what a run is -----------------------------------------------------------------

    def runs(self) -> list[Run]:
        """Every run, controllers outermost, then setpoints and scenarios, then seeds."""
        dives = [Run(c, r, s, self.run_id(c, r, s)) for c in self.controllers for r in self.setpoints
                 for s in self.seeds]
        seas = [Run(c, math.nan, s, self.run_id(c, math.nan, s, name), name) for c in self.controllers
                for name in self.scenarios for s in self.seeds]
        return sorted(dives + seas, key=lambda run: self.controllers.index(run.controller))

    def run_id(self, controller: str, setpoint: float, seed: int, scenario: str = "") -> str:
        """A stable hash (16 hex digits) of the run's full configuration."""
        run: dict[str, Any] = {"controller": controller, "setpoint": float(setpoint), "seed": int(seed)}
        if scenario:  # the scenario's whole content: an edited scenario file is another run
            run = {"controller": controller, "seed": int(seed),
                   "scenario": jsonable(self.scenario(scenario).to_dict())}
        config = {"run": run,
                  "settings": self.settings.to_dict(), "drifter": self.drifter.to_dict(),
                  "perturb": dict(self.perturb), "on_board": self.on_board_settings[controller],
                  "scheme": SCHEME}
        text = json.dumps(config, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def draws(self, seed: int) -> dict[str, float]:
        """The perturbed parameters of the drifter of ``seed`` (see the module docstring)."""
        base = self.drifter.to_dict()
        return {name: base[name] * factor for name, factor in self.factors(seed).items()}

    def factors(self, seed: int) -> dict[str, float]:
        """The factors ``1 + f U`` of the drifter of ``seed`` on the base drifter's parameters."""
        return {name: 1.0 + f * _uniform(seed, name) for name, f in self.perturb.items()}

    def truth(self, seed: int) -> DrifterParams:
        """The simulated drifter of ``seed``: the base drifter with its draws."""
        return self.drifter.scaled(self.factors(seed))

    def sensors(self, seed: int) -> Sensors | None:
        """The sensors of ``seed`` (``None``: the true state, for ``estimator = "none"``).

        :meth:`Sensors.default` on the run's stream of the sensors, or :meth:`Sensors.ideal`.
        """
        base = self._sensors()
        return None if base is None else seed_run(seed, sensors=base).sensors

    def _sensors(self) -> Sensors | None:
        """The sensors before a run's seed draws their noise."""
        if self.settings.estimator == NO_ESTIMATOR:
            return None
        return Sensors.ideal() if self.settings.sensors == "ideal" else Sensors.default()

    def agent(self, controller: str) -> Agent:
        """What steers a run of ``controller``: alone on the true state, or in the on-board pilot."""
        s = self.settings
        options = dict(self.options.get(controller, {}))
        if s.estimator == NO_ESTIMATOR:
            return Agent(controller, options, hold=s.hold)
        return Agent(controller, options, pilot={"estimator": s.estimator, "hold": s.hold}, backend=s.backend)

    def on_board(self, controller: str) -> ControllerLike | Pilot:
        """A fresh controller (or pilot) of ``controller``, knowing the base drifter."""
        return self.agent(controller).build(self.drifter, self.settings.dt)

    def run_spec(self, run: Run) -> RunSpec:
        """The run of ``run``: its controller on the drifter, sensors and sea of its seed.

        A scenario's drifter changes, sensors (unless the true state is given), sea and
        mission replace the campaign's; the run's seed draws the sensors' noise and the sea.
        """
        s, sensors = self.settings, self._sensors()
        truth, agent = self.truth(run.seed), self.agent(run.controller)
        if not run.scenario:
            return RunSpec(agent, run.setpoint, s.duration, truth, self.drifter, sensors, dt=s.dt,
                           plant=s.plant, seed=run.seed)
        scenario = self.scenario(run.scenario)
        return RunSpec(agent, scenario.mission, scenario.duration, scenario.truth(truth), self.drifter,
                       None if sensors is None else scenario.sensors, scenario.sea, dt=s.dt, plant=s.plant,
                       seed=run.seed)

    def _on_board_settings(self, controller: str) -> dict[str, Any]:
        settings = self.on_board(controller).settings()
        sensors = self.sensors(0)
        if sensors is not None:
            settings["sensors"] = {k: v for k, v in sensors.settings().items() if k != "seed"}
        return settings

    # -- canonical form ----------------------------------------------------------------

    def canonical(self) -> dict[str, Any]:
        """The spec with every default filled in and every effective option, as TOML data.

        Two specs that run the same campaign have the same canonical form; it is what a
        campaign folder keeps (``spec.toml``) and compares a new spec against.
        """
        seeds: Any = list(self.seeds)
        if seeds == list(range(len(seeds))):
            seeds = len(seeds)
        campaign = {"controllers": list(self.controllers), "setpoints": list(self.setpoints),
                    "seeds": seeds, **self.settings.to_dict(), "perturb": dict(self.perturb),
                    "drifter": self.drifter.to_dict(),
                    "options": {k: dict(v) for k, v in self.options.items()}}
        if self.scenarios:
            campaign["scenarios"] = list(self.scenarios)
        return tomlable({"campaign": campaign, "on_board": self.on_board_settings, "scheme": SCHEME})

    def with_controller(self, controller: str, options: Mapping[str, Any]) -> CampaignSpec:
        """The same campaign for ``controller`` alone with ``options`` (over the spec's own)."""
        merged = {**self.options.get(controller, {}), **options}
        return dataclasses.replace(self, controllers=(controller,),
                                   options=_options({controller: merged}, (controller,)))


def spec_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """Lines ``key: old -> new`` for every leaf that differs between two canonical specs."""
    a, b = _flatten(old), _flatten(new)
    lines = []
    for key in sorted(set(a) | set(b)):
        if a.get(key, _MISSING) != b.get(key, _MISSING):
            lines.append(f"{key}: {_show(a.get(key, _MISSING))} -> {_show(b.get(key, _MISSING))}")
    return lines


_MISSING = object()


def _show(value: Any) -> str:
    return "(absent)" if value is _MISSING else json.dumps(value)


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _uniform(seed: int, name: str) -> float:
    """``U`` of parameter ``name`` in run ``seed``: uniform on [-1, 1) from its own stream."""
    return float(np.random.default_rng(child(seed, PERTURB, name)).uniform(-1.0, 1.0))


def _one_of(key: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{key} = {value!r} is not one of: {', '.join(choices)}")


def _table(table: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = table.get(key, {})
    if not isinstance(value, Mapping):
        raise ValueError(f"campaign.{key} must be a table, got {value!r}")
    return value


def _list(value: Any, key: str) -> list[Any]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"campaign.{key} must be a non-empty list, got {value!r}")
    if len(set(map(repr, value))) != len(value):
        raise ValueError(f"campaign.{key} lists a value twice: {value!r}")
    return value


def _controllers(value: Any) -> tuple[str, ...]:
    names = _list(value, "controllers")
    known = controller_names()
    for name in names:
        _one_of("campaign.controllers entry", name, known)
    return tuple(names)


def _setpoints(value: Any, drifter: DrifterParams) -> tuple[float, ...]:
    out = []
    for r in _list(value, "setpoints"):
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 < r <= drifter.max_depth:
            raise ValueError(f"campaign.setpoints: {r!r} is not a dive depth in (0, max_depth = "
                             f"{drifter.max_depth:g}] m")
        out.append(float(r))
    return tuple(out)


def _scenarios(value: Any) -> tuple[str, ...]:
    if value == []:
        return ()
    names = _list(value, "scenarios")
    for name in names:
        if not isinstance(name, str):
            raise ValueError(f"campaign.scenarios: {name!r} is not a scenario name or file")
        try:
            load_scenario(name)
        except ValueError as exc:
            raise ValueError(f"campaign.scenarios: {exc}") from None
    return tuple(names)


def _check_runs(cases: int, seeds: int) -> None:
    """``cases`` (controllers x (setpoints + scenarios)) times ``seeds`` within :data:`MAX_RUNS`."""
    if cases * seeds > MAX_RUNS:
        raise ValueError(f"the campaign has {cases:,} cases x {seeds:,} seeds = {cases * seeds:,} runs, "
                         f"more than {MAX_RUNS:,} (drifter.campaign.spec.MAX_RUNS): split it")


def _seeds(value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ValueError(f"campaign.seeds must be >= 1 (seeds 0 .. seeds - 1), got {value}")
        if value > MAX_RUNS:  # before the range is made
            raise ValueError(f"campaign.seeds = {value:,} is more runs than {MAX_RUNS:,} "
                             "(drifter.campaign.spec.MAX_RUNS)")
        return tuple(range(value))
    seeds = _list(value, "seeds")
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValueError(f"campaign.seeds must be a count or a list of integers >= 0, got {value!r}")
    return tuple(seeds)


def _settings(table: Mapping[str, Any]) -> Settings:
    values = {k: table[k] for k in Settings.known() if k in table}
    if values.get("estimator") == NO_ESTIMATOR:  # the paper's setting: truth, no hold, unless told
        values.setdefault("sensors", "ideal")
        values.setdefault("hold", False)
    return Settings.from_mapping("campaign", values)


def _perturb(table: Mapping[str, Any]) -> dict[str, float]:
    known = DrifterParams().to_dict()
    out = {}
    for name in sorted(table):
        if name not in known:
            raise ValueError(f"campaign.perturb: unknown parameter {name!r}; known: {', '.join(known)}")
        f = table[name]
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 <= f < 1.0:
            raise ValueError(f"campaign.perturb.{name} must be a fraction in [0, 1), got {f!r}")
        out[name] = float(f)
    return out


def _options(table: Mapping[str, Any], controllers: Sequence[str]) -> dict[str, dict[str, Any]]:
    out = {}
    for name in sorted(table):
        options = table[name]
        if name not in controllers:
            raise ValueError(f"campaign.options.{name}: {name!r} is not one of the campaign's controllers "
                             f"({', '.join(controllers)})")
        if not isinstance(options, Mapping):
            raise ValueError(f"campaign.options.{name} must be a table of options")
        if "dt" in options:
            raise ValueError(f"campaign.options.{name}.dt: the sample time is campaign.dt")
        # as the controller takes them (kp = 2 is kp = 2.0): the canonical form compares values
        kind = getattr(controller_class(name), "Options", None)
        coerced = kind.from_mapping(name, options).to_dict() if kind else dict(options)
        out[name] = {k: coerced[k] for k in options}
    return out
