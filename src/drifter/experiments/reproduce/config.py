"""What ``drifter reproduce`` runs: setpoints, dive protocol, stage lengths, controllers."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from drifter.experiments.dives import DiveProtocol
from drifter.experiments.paper import PAPER_CONTROLLERS
from drifter.tuning.grid import DURATION as TUNING_DURATION

__all__ = ["CONTROLLERS", "DISPLAY", "EXTRA_CONTROLLERS", "ReproduceConfig"]

# Controllers beyond the paper, shown as extra columns and never judged against it.
EXTRA_CONTROLLERS = ("rate-mpc",)
CONTROLLERS = (*PAPER_CONTROLLERS, *EXTRA_CONTROLLERS)
# How figure titles name them (the paper's names; rate-mpc is drifter's own).
DISPLAY = {"mccmpc": "MCCMPC", "pid": "PID", "mpc": "MPC", "dobc": "DOBC", "rate-mpc": "rate-mpc"}

# Dive length [s]: PID's slow limit cycle enters the 2 % band for good only after
# 1000-1600 s at r = 2..10 m, and settling needs the steady window (200 s) in the band
# after that; every controller runs the same length, so the steady windows match.
DIVE_DURATION = 2000.0


@dataclass(frozen=True)
class ReproduceConfig:
    """What ``drifter reproduce`` runs.

    Attributes
    ----------
    setpoints : tuple of float
        Dive depths [m]; the paper: 1..10; ``--quick``: 3 and 10.
    figure_setpoints : tuple of float
        Depths whose responses are plotted (paper Figs. 8-16: 3 m and 10 m).
    protocol : DiveProtocol
        Dive length, sample time, steady window (also the settling hold time), plant.
    tuning_duration : float
        Length [s] of each dive of the Fig. 7 tuning procedure.
    compute_duration : float
        Length [s] of the MCCMPC dive whose steps are timed for Fig. 17.
    workers : int or None
        Processes for the dives and the limits (default: all cores).
    sensed : bool
        Also run Table 1's dives on what a drifter measures (Table 1d): the default sensors
        (:meth:`drifter.sensors.Sensors.default`), each controller in drifter's pilot with
        the EKF and without the hold (the controllers as the paper designed them).
    """

    setpoints: tuple[float, ...] = tuple(float(r) for r in range(1, 11))
    figure_setpoints: tuple[float, ...] = (3.0, 10.0)
    protocol: DiveProtocol = field(default_factory=lambda: DiveProtocol(duration=DIVE_DURATION))
    tuning_duration: float = TUNING_DURATION
    compute_duration: float = 120.0
    workers: int | None = None
    sensed: bool = True

    @classmethod
    def quick(cls) -> ReproduceConfig:
        """The full run restricted to the dives at 3 m and 10 m."""
        return cls(setpoints=(3.0, 10.0))

    def omissions(self) -> list[str]:
        """What this configuration leaves out of, or shortens in, the full run (one line each)."""
        full = ReproduceConfig()
        out = []
        missing = [r for r in full.setpoints if r not in self.setpoints]
        if missing:
            out.append(f"the dives at r = {_list(missing)} m: their rows of Table 1, and their "
                       f"share of every verdict (judged on r = {_list(self.setpoints)} m only)")
        unplotted = [r for r in full.figure_setpoints if r not in self.figure_setpoints]
        if unplotted:
            out.append(f"the response figures at r = {_list(unplotted)} m")
        for name in ("duration", "dt", "window", "plant"):
            ours, theirs = getattr(self.protocol, name), getattr(full.protocol, name)
            if ours != theirs:
                out.append(f"dive {name} {ours:g} instead of {theirs:g}" if isinstance(ours, float)
                           else f"dive {name} {ours} instead of {theirs}")
        if not self.sensed:
            out.append("Table 1d, the dives on the sensors' readings")
        for f in fields(self):
            if f.name.endswith("_duration") and getattr(self, f.name) != getattr(full, f.name):
                out.append(f"{f.name.replace('_', ' ')} {getattr(self, f.name):g} s instead of "
                           f"{getattr(full, f.name):g} s")
        return out


def _list(values: tuple[float, ...] | list[float]) -> str:
    return ", ".join(f"{v:g}" for v in values)
