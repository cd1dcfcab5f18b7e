"""Tuning a controller's options with Optuna on a campaign objective.

Each trial runs a whole campaign (every setpoint and seed of the spec) for the tuned
controller with the trial's options and scores it by the objective, a weighted sum of
statistics of the campaign's metric columns::

    median(settling_2pct_s) + 2*median(overshoot_pct) + 0.02*mean(starts_per_h)

A term is ``[WEIGHT*]STAT(COLUMN)``: ``STAT`` one of ``mean``, ``median``, ``min``,
``max`` or ``pNN`` (the NN % quantile, e.g. ``p95``); ``COLUMN`` a metric of
:data:`drifter.campaign.execute.METRICS` or ``failed`` (1 for a run that raised, 0
otherwise). Statistics of a metric are over the runs that ended ok; a settling time of a
run that never settled (``inf``) counts as the run's duration. :data:`OBJECTIVES` names
a few. The study is minimised and lives in Optuna's ``storage`` (``sqlite:///tune.db``):
the same command resumes it, running the trials still missing from ``trials`` complete
ones. A study remembers its controller, objective, space and campaign; another of them
under the same study name is refused.

The searched options and their ranges are :data:`SPACES` (or given per option).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drifter.campaign.execute import METRICS
from drifter.campaign.runner import Dask, Local, executor, rows_of
from drifter.campaign.spec import CampaignSpec
from drifter.controllers.base import controller_class
from drifter.progress import Progress, report

__all__ = ["OBJECTIVES", "SPACES", "Objective", "Range", "TuneOutcome", "parse_range", "tune"]


@dataclass(frozen=True)
class Range:
    """A searched option: ``low`` to ``high``, on a log scale (``log``) or as integers (``integer``)."""

    low: float
    high: float
    log: bool = False
    integer: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"a range needs finite low < high, got {self.low!r}:{self.high!r}")
        if self.log and self.low <= 0:
            raise ValueError(f"a log range needs low > 0, got {self.low!r}")

    def suggest(self, trial: Any, name: str) -> float | int:
        """The trial's value of option ``name`` in this range."""
        if self.integer:
            return trial.suggest_int(name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(name, self.low, self.high, log=self.log)

    def contains(self, value: Any) -> bool:
        """``value`` is a number within the range."""
        return isinstance(value, (int, float)) and self.low <= value <= self.high


# The searched options of each controller, with their ranges (docs/campaigns.md, "Tuning").
SPACES: dict[str, dict[str, Range]] = {
    "pid": {"kp": Range(0.2, 20.0, log=True), "ki": Range(1e-4, 0.1, log=True),
            "kd": Range(0.5, 100.0, log=True)},
    "dobc": {"omega_o": Range(0.05, 2.0, log=True), "omega_c": Range(0.005, 0.5, log=True),
             "zeta": Range(0.5, 2.0)},
    "mpc": {"Np": Range(20, 120, integer=True), "Nc": Range(2, 20, integer=True),
            "R": Range(0.01, 10.0, log=True)},
    "mpc-conservative": {"Np": Range(20, 120, integer=True), "Nc": Range(2, 20, integer=True),
                         "R": Range(0.01, 10.0, log=True)},
    "mccmpc": {"Np": Range(20, 120, integer=True), "Nc": Range(2, 20, integer=True),
               "R": Range(0.01, 10.0, log=True), "ks": Range(1.0, 1000.0, log=True)},
    "rate-mpc": {"q_terminal": Range(0.01, 10.0, log=True), "rho": Range(1e-6, 1e-2, log=True),
                 "overshoot_allow": Range(0.0, 0.02), "coarse": Range(5, 30, integer=True)},
}

OBJECTIVES = {
    "settling": "median(settling_2pct_s) + 1000*mean(failed)",
    "balanced": ("median(settling_2pct_s) + 2*median(overshoot_pct) + 0.02*median(starts_per_h) "
                 "+ 1000*mean(surfaced) + 1000*mean(failed)"),
    "steady": "median(steady_p95_m) + 0.0001*median(starts_per_h) + 10*mean(surfaced) + 10*mean(failed)",
    "energy": "median(energy_j) + 1000*mean(surfaced) + 1000*mean(failed)",
}

_TERM = re.compile(r"\s*(?:([0-9.eE-]+)\s*\*\s*)?(mean|median|min|max|p\d{1,2}(?:\.\d+)?)"
                   r"\s*\(\s*(\w+)\s*\)\s*")
_STATS: dict[str, Callable[[np.ndarray], float]] = {"mean": np.mean, "median": np.median, "min": np.min,
                                                    "max": np.max}


@dataclass(frozen=True)
class Objective:
    """A weighted sum of statistics of metric columns (see the module docstring)."""

    text: str
    terms: tuple[tuple[float, str, str], ...]

    @classmethod
    def parse(cls, text: str) -> Objective:
        """An objective from its expression or from a name of :data:`OBJECTIVES`."""
        expression = OBJECTIVES.get(text, text)
        terms = []
        for part in expression.split("+"):
            match = _TERM.fullmatch(part)
            if not match:
                raise ValueError(f"objective term {part.strip()!r} is not [WEIGHT*]STAT(COLUMN) with STAT "
                                 f"mean, median, min, max or pNN; named objectives: {', '.join(OBJECTIVES)}")
            weight, stat, column = match.groups()
            if column not in (*METRICS, "failed"):
                raise ValueError(f"objective column {column!r} is not one of: {', '.join(METRICS)}, failed")
            terms.append((float(weight) if weight else 1.0, stat, column))
        return cls(expression, tuple(terms))

    def __call__(self, rows: Sequence[Mapping[str, Any]], duration: float) -> float:
        """The objective of a campaign's rows (``inf`` when a statistic has no run to go on)."""
        total = 0.0
        for weight, stat, column in self.terms:
            values = _values(rows, column, duration)
            if values.size == 0:
                return math.inf
            total += weight * _statistic(stat, values)
        return float(total)


@dataclass(frozen=True)
class TuneOutcome:
    """A study's best trial: the options to write, its objective, and every trial as a row."""

    controller: str
    study: str
    best_options: dict[str, Any]
    best_value: float
    trials: list[dict[str, Any]]


def parse_range(text: str) -> tuple[str, Range]:
    """``"R=0.1:10:log"`` -> ``("R", Range(0.1, 10, log=True))``; flags ``log`` and ``int``."""
    name, sep, rest = text.partition("=")
    fields = rest.split(":")
    flags = set(fields[2:])
    if not (sep and name and len(fields) >= 2) or flags - {"log", "int"}:
        raise ValueError(f"--param expects NAME=LOW:HIGH[:log][:int], got {text!r}")
    try:
        low, high = float(fields[0]), float(fields[1])
    except ValueError:
        raise ValueError(f"--param {text!r}: LOW and HIGH must be numbers") from None
    return name, Range(low, high, log="log" in flags, integer="int" in flags)


def tune(
    spec: CampaignSpec,
    controller: str,
    objective: Objective,
    trials: int,
    storage: str | None = None,
    study: str | None = None,
    space: Mapping[str, Range] | None = None,
    workers: int | None = None,
    dask: str | None = None,
    seed: int = 0,
    progress: Progress | None = None,
) -> TuneOutcome:
    """Tune ``controller``'s options on ``spec`` (its other controllers are left out).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign each trial runs: setpoints, seeds, settings, drifter, perturbation;
        its options for ``controller``, if any, lie under the trial's.
    objective : Objective
        Minimised.
    trials : int
        Complete trials the study is to have; a resumed study runs the ones missing.
    storage : str, optional
        Optuna storage URL (``sqlite:///tune.db``); in memory by default (not resumable).
    study : str, optional
        Study name (default ``drifter-<controller>``).
    space : dict, optional
        Option -> :class:`Range` (default :data:`SPACES`'s entry for the controller).
    workers, dask
        Where each trial's campaign runs (:func:`drifter.campaign.runner.run_campaign`).
    seed : int
        Seed of the sampler (TPE).
    """
    import optuna

    space = dict(space if space is not None else SPACES.get(controller, {}))
    _check_space(controller, space)
    name = study or f"drifter-{controller}"
    trial_spec = spec.with_controller(controller, {})
    identity = {"controller": controller, "objective": objective.text,
                "space": {k: vars(v) for k, v in sorted(space.items())},
                "campaign": hashlib.sha256(json.dumps(trial_spec.canonical(), sort_keys=True).encode())
                .hexdigest()[:16]}
    sampler = optuna.samplers.TPESampler(seed=seed)
    study_ = optuna.create_study(study_name=name, storage=storage, load_if_exists=True, direction="minimize",
                                 sampler=sampler)
    _claim(study_, identity)
    if not study_.trials:
        defaults = controller_class(controller).Options().to_dict()
        start = {k: defaults[k] for k, r in space.items() if r.contains(defaults.get(k))}
        if len(start) == len(space):  # the defaults first: the best is never worse than them
            study_.enqueue_trial(start)

    def evaluate(trial: Any, where: Local | Dask) -> float:
        options = {k: r.suggest(trial, k) for k, r in space.items()}
        rows = rows_of(spec.with_controller(controller, options), where)
        return objective(rows, spec.settings.duration)

    complete = optuna.trial.TrialState.COMPLETE

    def count(study: Any, _: Any = None) -> None:
        report(progress, "trials", len(study.get_trials(states=(complete,))), trials)

    missing = trials - len(study_.get_trials(states=(complete,)))
    count(study_)
    if missing > 0:
        with executor(workers, dask) as where:  # one cluster for every trial
            study_.optimize(lambda trial: evaluate(trial, where), n_trials=missing, callbacks=[count])
    best = study_.best_trial
    rows = [{"trial": t.number, "state": t.state.name, "value": t.value, **t.params} for t in study_.trials]
    return TuneOutcome(controller, name, dict(best.params), float(best.value), rows)


def _check_space(controller: str, space: Mapping[str, Range]) -> None:
    if not space:
        raise ValueError(f"no search space for {controller!r}: give options with --param NAME=LOW:HIGH")
    known = [k for k in controller_class(controller).Options.known() if k != "dt"]  # dt is the campaign's
    unknown = sorted(set(space) - set(known))
    if unknown:
        raise ValueError(f"cannot tune {unknown} of {controller!r}; its options: {', '.join(known)}")


def _claim(study: Any, identity: dict[str, Any]) -> None:
    """Mark a new study with what it tunes; refuse a stored one made for something else."""
    stored = study.user_attrs.get("drifter")
    if stored is None:
        study.set_user_attr("drifter", identity)
    elif stored != json.loads(json.dumps(identity)):
        changed = sorted(k for k in identity if stored.get(k) != json.loads(json.dumps(identity[k])))
        raise ValueError(f"study {study.study_name!r} in this storage tunes another {', '.join(changed)}; "
                         "give another --study name")


def _values(rows: Sequence[Mapping[str, Any]], column: str, duration: float) -> np.ndarray:
    if column == "failed":
        return np.array([row["status"] == "error" for row in rows], dtype=float)
    values = np.array([float(row[column]) for row in rows if row["status"] == "ok"])
    return np.where(np.isinf(values), duration, values) if column.startswith("settling") else values


def _statistic(stat: str, values: np.ndarray) -> float:
    if stat in _STATS:
        return float(_STATS[stat](values))
    return float(np.quantile(values, float(stat[1:]) / 100.0))
