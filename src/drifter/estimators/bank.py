"""A bank of EKFs for still and moving water: the one whose forecasts fit the readings leads.

A drifter's pilot does not know beforehand whether the water it holds in moves. An EKF
for still water (``water = "none"``) is the sharpest there; one that carries the water's
motion (``"waves"`` with the heave, ``"ou"``) is right in moving water but, in still
water, spends its extra states on noise, and its forecasts wander. The bank runs one EKF
per water model on the same readings and weighs each by how well it foresaw the depth
readings: the sum of their predictive log densities
(:attr:`~drifter.estimators.base.GaussianEstimator.log_likelihood`), forgotten over
``memory`` s. The leader is the one estimate the pilot sees (its state, neutral point and
forecasts); another model takes the lead once its weight exceeds the leader's by
``margin`` (nats), so two models that fit alike do not trade the lead on noise.

This is model selection, not a blend: every member stays a consistent filter, and a
forecast from the leader is one model's, never an average of two motions.

A member is a named hypothesis (:data:`MEMBERS`): a water model and, where one model has
more than one way to explain the readings, the priors that lead it one way. A drifter
that holds its depth in internal waves sees only the push the waves put on it, and an
EKF can explain a push mostly of the water's drag (waves of the true amplitude, a little
buoyancy from the heaved isopycnals) or as buoyancy (smaller waves a quarter period off,
strong stratification); which one it settles on depends on its start. ``"waves"`` starts
open to both, ``"waves-drag"`` from little buoyancy and a wider water velocity; the
readings then tell the two apart, and the bank lets the better one lead. A filter that
starts with the water at rest is blind to the drag's push at first (it is quadratic in the
water's velocity, so its gradient vanishes there) and finds the waves by their other
pushes; ``"waves-0"``, ``"waves-120"`` and ``"waves-240"`` start from waves of 3 cm/s at
three phases a third of a turn apart, each already seeing the drag, so that one of them
starts near the true waves whatever their phase. ``"ou"`` carries turbulence, a random
water velocity that the pilot cannot forecast but can hold against in a wider band; it
leads only by ``random_prior`` nats more than it would otherwise need.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from drifter.estimators.base import Estimator
from drifter.estimators.ekf import EKF, WATER_OPTIONS, EKFOptions

__all__ = ["INTERNAL_WAVES", "MEMBERS", "BankOptions", "EKFBank"]

# The bank's member hypotheses: the EKF options of each, over the bank's own. "waves-0",
# "waves-120" and "waves-240" are "waves" started from waves of 3 cm/s at those phases [deg].
MEMBERS: dict[str, dict[str, Any]] = {
    **{water: {"water": water, "heave": water == "waves"} for water in WATER_OPTIONS},
    "waves-drag": {"water": "waves", "heave": True, "heave_std": 0.1, "water_std": 0.05},
    **{f"waves-{deg}": {"water": "waves", "heave": True, "water_start": 0.03,
                        "water_phase": math.radians(deg)} for deg in (0, 120, 240)},
}
# The members for internal waves: a filter of little buoyancy, and waves at three phases.
INTERNAL_WAVES: tuple[str, ...] = ("waves-drag", "waves-0", "waves-120", "waves-240")


@dataclasses.dataclass(frozen=True)
class BankOptions(EKFOptions):
    """Options of :class:`EKFBank`: every :class:`~drifter.estimators.ekf.EKFOptions` (given to
    each member, less ``water`` and ``heave``), and

    Attributes
    ----------
    models : tuple of str
        The members, names of :data:`MEMBERS` (a water option of the EKF, ``"waves"`` with
        the heave, ``"waves-drag"``, ``"waves-0"``, ``"waves-120"``, ``"waves-240"``), the
        first the leader at the start.
    memory : float
        Forgetting time [s] of a member's weight.
    margin : float
        Weight [nats] by which a member must beat the leader to take the lead. In still water
        a drifter's model errors (a neutral offset far from its prior, a reading late by a
        sample, a coarse pressure quantum) let a waves member explain the arrival's misfit
        better for a while, by up to about 100 nats; in internal waves of 3 m the waves
        members' weight passes still water's by 100 nats within 5 minutes and by several
        hundred after (``tests/test_bank.py``: 789 after 900 s). With a margin of 20 such
        faults handed the lead to a waves member, whose wandering forecasts cost a still-water
        hold 2-10 times its starts (an offset of -80 units: 228 an hour, 24 with the still
        model leading).
    random_prior : float
        Weight [nats] that a member of random water (``"ou"``: turbulence) gives up when the
        lead is decided. Its forecast helps a planner least (its water's push decays to
        nothing, and its band is wide), and it explains internal waves nearly as well as a
        waves member, by up to about 180 nats more where it took the lead first; in
        turbulence it explains the readings by 400-500 nats more than the waves members after
        10 minutes. So it leads only where no member that forecasts the water comes close.
    evidence_speed : float
        A sample weighs only while the leader's estimated speed is below this [m/s]: in a
        dive every member is still learning its drifter (its neutral point, the change of it
        with depth), and the one with more states absorbs that misfit best, which says
        nothing of the water (a still-water dive let a waves member lead for 380 s).
    max_rejections : int
        As the EKF's, but 2 by default (the EKF's 5): a member's model of the water can be
        wrong for a while (a wave's phase or period not yet learned), and a member that
        ignores the depth for five samples drifts off it, its forecasts with it.
    """

    models: tuple[str, ...] = ("none", "ou", *INTERNAL_WAVES)
    memory: float = 300.0
    margin: float = 100.0
    random_prior: float = 150.0
    evidence_speed: float = 0.02
    max_rejections: int = 2

    def validate(self) -> None:
        super().validate()
        self.check_positive("memory", "margin", "evidence_speed")
        self.check_positive("random_prior", allow_zero=True)
        models = tuple(self.models)
        unknown = [m for m in models if m not in MEMBERS]
        if not models or unknown or len(set(models)) != len(models):
            raise ValueError(f"bank option 'models' must be distinct members ({sorted(MEMBERS)}), "
                             f"got {list(models)}")
        if self.water != "none" or self.heave:
            raise ValueError("a bank's members take their water from 'models': "
                             "leave 'water' and 'heave' unset")


class EKFBank(Estimator):
    """EKFs for several waters on the same readings; the best-fitting one leads (module docstring).

    Attributes
    ----------
    members : dict of str to EKF
        The filters, by member name.
    leader : str
        The member that leads.
    weights : dict of str to float
        Each member's forgotten log-likelihood [nats].
    """

    name: ClassVar[str] = "ekf-bank"
    Options = BankOptions

    def _setup(self) -> None:
        o = self.options
        shared = {f.name: getattr(o, f.name) for f in dataclasses.fields(EKFOptions)
                  if f.name not in ("water", "heave")}
        self.members = {m: EKF(self.params, **{**shared, **MEMBERS[m]}) for m in o.models}
        self._priors = {m: o.random_prior if member.random_water()[0] > 0.0 else 0.0
                        for m, member in self.members.items()}

    def _reset(self) -> None:
        for member in self.members.values():
            member.reset()
        self.leader = self.options.models[0]
        self.weights = dict.fromkeys(self.members, 0.0)

    @property
    def lead(self) -> EKF:
        """The filter that leads."""
        return self.members[self.leader]

    def _start(self, t: float, depth: float, actuator: float) -> None:
        for member in self.members.values():
            member.update(t, depth, actuator, 0.0 if math.isnan(actuator) else actuator)

    def _advance(self, dt: float, u_c: float, depth: float, actuator: float) -> None:
        t = self._t + dt
        forget = math.exp(-dt / self.options.memory)
        weighs = abs(float(self.lead.x[1])) < self.options.evidence_speed  # its velocity state
        for name, member in self.members.items():
            member.update(t, depth, actuator, u_c)
            if weighs:
                self.weights[name] = forget * self.weights[name] + member.log_likelihood
        score = {name: weight - self._priors[name] for name, weight in self.weights.items()}
        best = max(score, key=score.get)
        if score[best] > score[self.leader] + self.options.margin:
            self.leader = best

    @property
    def rejected(self) -> int:
        return self.lead.rejected

    @rejected.setter
    def rejected(self, value: int) -> None:  # Estimator.reset sets it
        pass

    @property
    def restarts(self) -> int:
        return sum(member.restarts for member in self.members.values())

    @restarts.setter
    def restarts(self, value: int) -> None:
        pass

    def estimate(self) -> tuple[float, float, float, float]:
        return self.lead.estimate()

    def _neutral(self, depth: float) -> float:
        return self.lead.neutral_point(depth)

    def net_std(self) -> float:
        return self.lead.net_std()

    def neutral_std(self) -> float:
        return self.lead.neutral_std()

    def push_forecast(self, taus: np.ndarray) -> np.ndarray:
        return self.lead.push_forecast(taus)

    def water_forecast(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.lead.water_forecast(taus)

    def random_water(self) -> tuple[float, float]:
        return self.lead.random_water()

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), "models": list(self.options.models)}
