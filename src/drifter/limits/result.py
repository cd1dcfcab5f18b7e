"""One physical limit, :class:`LimitResult`, and its JSON form (written and read back strictly)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = ["LimitResult"]


@dataclass(frozen=True)
class LimitResult:
    """One physical limit.

    Results are shared by the in-memory cache, so the arrays are read-only.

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

    def __post_init__(self) -> None:
        for name in ("t", "x", "u_rate"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: every field, arrays as (nested) lists."""
        return {
            "r": self.r, "band": self.band, "d0": self.d0, "T": self.T,
            "T_direct": self.T_direct, "agree": self.agree, "t": self.t.tolist(),
            "x": self.x.tolist(), "u_rate": self.u_rate.tolist(), "arcs": list(self.arcs),
            "T_end": self.T_end,
        }

    @classmethod
    def from_dict(cls, data: Any) -> LimitResult:
        """The inverse of :meth:`to_dict`.

        Raises
        ------
        ValueError
            If ``data`` is not exactly what :meth:`to_dict` writes: a mapping with every
            field and no other, numbers where numbers belong, arrays of consistent shapes.
        """
        names = {f.name for f in fields(cls)}
        if not isinstance(data, dict) or set(data) != names:
            raise ValueError(f"a limit needs exactly the keys {sorted(names)}")
        if not isinstance(data["agree"], bool):
            raise ValueError("'agree' must be true or false")
        t = _numbers(data["t"], "t")
        x = np.array([_numbers(row, "x") for row in _list(data["x"], "x")], dtype=float)
        u_rate = _numbers(data["u_rate"], "u_rate")
        if t.size < 2 or x.shape != (t.size, 3) or u_rate.shape != (t.size - 1,):
            raise ValueError(f"inconsistent shapes: t {t.shape}, x {x.shape}, u_rate {u_rate.shape}")
        return cls(
            r=_number(data["r"], "r"), band=None if data["band"] is None else _number(data["band"], "band"),
            d0=_number(data["d0"], "d0"), T=_number(data["T"], "T"),
            T_direct=_number(data["T_direct"], "T_direct"), agree=data["agree"], t=t, x=x,
            u_rate=u_rate, arcs=tuple(_numbers(data["arcs"], "arcs").tolist()),
            T_end=_number(data["T_end"], "T_end"),
        )


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name!r} must be a number, got {type(value).__name__}")
    try:
        return float(value)
    except OverflowError:  # an integer beyond the float range
        raise ValueError(f"{name!r} is out of range") from None


def _list(value: Any, name: str) -> list[Any]:
    if not isinstance(value, list):
        raise ValueError(f"{name!r} must be a list, got {type(value).__name__}")
    return value


def _numbers(value: Any, name: str) -> np.ndarray:
    return np.array([_number(v, name) for v in _list(value, name)], dtype=float)
