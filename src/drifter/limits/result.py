"""One physical limit, :class:`LimitResult`, and its JSON form (written and read back strictly)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["LimitResult"]


@dataclass(frozen=True)
class LimitResult:
    """One physical limit.

    Attributes
    ----------
    r : float
        Setpoint [m].
    band : float or None
        Band as a fraction of ``|r - d0|`` (``None``: rest at ``r``).
    d0 : float
        Start depth [m] (at rest, neutral actuator).
    T : float
        The limit [s]: time to rest (``band=None``) or band-entry time, from the
        bang-bang shooting solve.
    T_direct : float
        The same limit from the direct (IPOPT) solve [s].
    agree : bool
        Both solves converged and ``|T - T_direct| <= tol``.
    t : ndarray, shape (N + 1,)
        Node times of the direct solution [s] (both phases).
    x : ndarray, shape (N + 1, 3)
        States at the nodes: depth m, velocity m/s, actuator unit.
    u_rate : ndarray, shape (N,)
        Actuator rate over each interval [unit/s] (mean, ``(u_{j+1} - u_j) / h``).
    arcs : tuple of float
        Bang-bang arc durations [s] of the shooting solution, alternating valve/pump,
        starting with the valve for a dive (pump for an ascent).
    T_end : float
        Time at which the drifter finally rests in the band [s] (shooting solution).
    """

    r: float
    band: float | None
    d0: float
    T: float
    T_direct: float
    agree: bool
    t: np.ndarray
    x: np.ndarray
    u_rate: np.ndarray
    arcs: tuple[float, ...]
    T_end: float

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: every field, arrays as (nested) lists."""
        return {
            "r": self.r, "band": self.band, "d0": self.d0, "T": self.T,
            "T_direct": self.T_direct, "agree": self.agree, "t": self.t.tolist(),
            "x": self.x.tolist(), "u_rate": self.u_rate.tolist(), "arcs": list(self.arcs),
            "T_end": self.T_end,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LimitResult:
        """The inverse of :meth:`to_dict`."""
        return cls(
            r=d["r"], band=d["band"], d0=d["d0"], T=d["T"], T_direct=d["T_direct"],
            agree=d["agree"], t=np.asarray(d["t"]), x=np.asarray(d["x"]),
            u_rate=np.asarray(d["u_rate"]), arcs=tuple(d["arcs"]), T_end=d["T_end"],
        )
