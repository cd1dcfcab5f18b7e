"""Online learning of ``rate-mpc``: the drifter's mechanics and its devices' rates.

:class:`OnlineEstimator` learns ``k_uF / m`` and ``k / m`` by recursive least squares and
the pump and valve rates from targets not reached, so that the prediction
(:mod:`drifter.controllers.rate_model`) follows the drifter it actually drives.
"""

from __future__ import annotations

import numpy as np

from drifter.controllers.rate_model import MechanicsModel
from drifter.params import DrifterParams
from drifter.physics import drag

__all__ = ["RATE_MEMORY", "OnlineEstimator"]

# Full-rate samples a device's learned rate is the mean of.
RATE_MEMORY = 8


class OnlineEstimator:
    """Learns the drifter's mechanics and actuator rates from the measurements.

    - ``beta`` and ``kappa`` by recursive least squares on the velocity change over each
      sample: ``v_{k+1} - v_k = beta int u dt - kappa int v|v| dt``, with ``int u dt``
      from the measured actuator path (full device rate, then hold) and ``int v|v| dt``
      by the trapezoid rule; parameters normalised by the model's values, kept within
      ``[0.5, 2]`` of them, updated only when the sample carries information (the drifter
      moves), so the estimate does not drift at rest.
    - the pump and valve rates. The plant stops exactly at the target, so a target asking
      for the model's full-sample move that was *not* reached means the device ran the
      whole sample: the measured move is its true rate. The rate is the mean of the last
      ``RATE_MEMORY`` such samples, each within ``[0.5, 1]`` of the model's (a target
      reached counts as the model's rate): a measured move carries the actuator
      estimate's noise, and taking each short one as the rate ratcheted it down (a valve
      exactly as modelled learned at 0.75 of its rate over one dive). Smaller targets are
      no rate evidence (an actuator that stops near, not at, its target would otherwise
      ratchet the rate down). A device is *verified* once a full-rate target has either
      fallen short (rate now known) or been reached (rate at least the model's).
      Until then the prediction plans with ``1 - margin`` of its model rate, so that a
      device up to ``margin`` slower than modelled still stops the drifter in time; the
      first full-rate command to an unverified device is issued at its full model rate
      (a probe that brakes harder than planned, never less).

    Parameters
    ----------
    params : DrifterParams
        The controller's model (the prior).
    margin : float
        Fraction of the model's device rate not relied upon before verification.
    forgetting : float
        RLS forgetting factor per informative sample.
    mechanics : bool
        Learn ``k_uF / m`` and ``k / m`` as well as the rates (False: the rates only).
    """

    def __init__(self, params: DrifterParams, margin: float = 0.2,
                 forgetting: float = 0.995, mechanics: bool = True) -> None:
        self.params = params
        self.mechanics = mechanics
        self.nominal = MechanicsModel.from_params(params)
        self.margin = margin
        self.forgetting = forgetting
        self.theta = np.ones(2)
        # Weak prior: the regressors are ~1e-2 m/s per sample, so P ~ 1e4 lets a few
        # informative samples decide.
        self.P = np.eye(2) * 1e4
        self.scale = {"pump": 1.0, "valve": 1.0}  # known device rate / model rate
        self.verified = {"pump": False, "valve": False}
        self._samples = {"pump": 0, "valve": 0}  # full-rate samples measured, up to RATE_MEMORY

    def planning_scale(self, device: str) -> float:
        """Factor on the model rate that the prediction may rely on."""
        return self.scale[device] if self.verified[device] else 1.0 - self.margin

    def model(self) -> MechanicsModel:
        n = self.nominal
        return MechanicsModel(n.beta * self.theta[0], n.kappa * self.theta[1],
                              n.pump_rate * self.planning_scale("pump"),
                              self.planning_scale("valve"))

    def update(self, x_prev: np.ndarray, u_c: float, x: np.ndarray, h: float) -> None:
        """One sample: state ``x_prev``, target ``u_c`` held for ``h`` s, now ``x``."""
        d0, v0, u0 = (float(a) for a in x_prev)
        d1, v1, u1 = (float(a) for a in x)
        du, asked = u1 - u0, u_c - u0
        rate = self._learn_rate(du, asked, 0.5 * (d0 + d1), h)
        if not self.mechanics or d0 <= 0.0 or d1 <= 0.0:
            return  # at the surface the plant holds the drifter: not the free mechanics
        nom = self.nominal
        tau = min(h, abs(du) / rate) if rate > 0 else h
        int_u = u0 * h + du * (h - 0.5 * tau)
        int_vv = 0.5 * h * (drag(v0, 1.0) + drag(v1, 1.0))
        phi = np.array([nom.beta * int_u, -nom.kappa * int_vv])
        if np.dot(phi, phi) < 1e-10:
            return  # (nearly) at rest: no information
        lam = self.forgetting
        Pphi = self.P @ phi
        gain = Pphi / (lam + phi @ Pphi)
        self.theta = np.clip(self.theta + gain * ((v1 - v0) - phi @ self.theta), 0.5, 2.0)
        self.P = (self.P - np.outer(gain, Pphi)) / lam

    def _learn_rate(self, du: float, asked: float, depth: float, h: float) -> float:
        """Update the device rates from one move; return the rate it ran at [unit/s]."""
        if asked == 0.0:
            return 1.0
        device = "valve" if asked > 0 else "pump"
        model_rate = self.params.valve_rate(depth) if asked > 0 else self.nominal.pump_rate
        if model_rate <= 0.0:
            return 1.0
        full = model_rate * h
        if abs(asked) < (1.0 - 1e-3) * full:
            # Only a target asking for the model's full-sample move tests the rate. A
            # smaller target missed by a little is an actuator that stops near, not at,
            # its target (a chattering sgn actuator, flow-sensor noise); taken as a
            # full-sample run it ratcheted the learned rate towards zero (valve scale
            # 0.0006 on a fixed-step sgn plant: the drifter could not dive again).
            return model_rate * self.scale[device]
        # Short by more than 2 % of a full-sample move: an actuator that creeps up to its
        # target (a smooth model, sensor noise) is not taken for a slow device.
        short = abs(asked) - abs(du) > 0.02 * model_rate * h
        if du * asked > 0:
            # Bounded like the RLS parameters: one noisy sample cannot kill a device.
            measured = min(1.0, max(0.5, abs(du) / full)) if short else 1.0
            n = self._samples[device] = min(self._samples[device] + 1, RATE_MEMORY)
            self.scale[device] += (measured - self.scale[device]) / n
        self.verified[device] = True  # fell short (rate now known) or reached: >= model
        return model_rate * self.scale[device]

