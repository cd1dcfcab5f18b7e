"""The result of :func:`drifter.identify.identify`: estimates, intervals, summary and plot."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drifter.logs import DrifterLog
from drifter.params import DrifterParams

__all__ = ["Identification"]


@dataclass
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    params : DrifterParams
        Base parameters with every identified value replaced.
    ci : dict[str, tuple[float, float]]
        95 % confidence interval of each identified parameter.
    residuals : dict[str, float]
        RMS residuals: ``depth`` [m] overall and ``depth:<log name>`` per log, ``pump``
        [unit] of the pump line fit, ``valve rate`` [unit/s] of the valve fit.
    warnings : list[str]
        What the logs could not determine well (also issued as IdentificationWarning).
    method : dict[str, str]
        How each parameter was obtained.
    logs : list[DrifterLog]
    simulated : list[ndarray]
        Fitted depth of each log [m] (empty if the drag fit was skipped).
    correlation : dict[str, float]
        Correlation of paired estimates (``k,k_uF`` and ``k_pq,dp0``).
    unidentified : dict[str, str]
        Parameters the logs do not determine (kept from the base config), and why.
    combinations : dict[str, tuple[float, tuple[float, float]]]
        What the logs do determine of refused parameters: a combination such as
        ``k_uF/k`` (terminal velocities), its estimate and 95 % interval.
    conditioning : dict[str, float]
        Condition number of each fit's information matrix ``J'J`` (``pump``, ``valve``,
        ``drag``; relative units, nuisances eliminated; ``inf`` singular).
    """

    params: DrifterParams
    ci: dict[str, tuple[float, float]]
    residuals: dict[str, float]
    warnings: list[str]
    method: dict[str, str]
    logs: list[DrifterLog] = field(repr=False, default_factory=list)
    simulated: list[np.ndarray] = field(repr=False, default_factory=list)
    correlation: dict[str, float] = field(default_factory=dict)
    unidentified: dict[str, str] = field(default_factory=dict)
    combinations: dict[str, tuple[float, tuple[float, float]]] = field(default_factory=dict)
    conditioning: dict[str, float] = field(default_factory=dict)

    def summary(self, base: DrifterParams | None = None) -> str:
        """A plain-text table: estimate, 95 % interval, base value, method."""
        lines = [f"{'param':6s} {'estimate':>12s} {'95% CI':>27s} {'base':>10s}  method"]
        for name in ("m", "k", "k_uF", "k_p", "k_pq", "k_dp", "dp0"):
            value = getattr(self.params, name)
            lo_hi = self.ci.get(name)
            ci = f"[{lo_hi[0]:.5g}, {lo_hi[1]:.5g}]" if lo_hi else "-"
            ref = f"{getattr(base, name):.5g}" if base is not None else ""
            lines.append(f"{name:6s} {value:12.5g} {ci:>27s} {ref:>10s}  {self.method.get(name, '')}")
        units = {"pump": " unit", "valve rate": " unit/s"}
        lines.append("residual RMS: " + ", ".join(
            f"{k} {v:.4g}{units.get(k, ' m')}" for k, v in self.residuals.items()))
        for key, value in self.correlation.items():
            lines.append(f"correlation of estimates {key}: {value:+.4f}")
        for key, (value, (lo, hi)) in self.combinations.items():
            lines.append(f"determined combination {key}: {value:.5g}, 95% CI [{lo:.5g}, {hi:.5g}]")
        if self.conditioning:
            lines.append("condition number of the information: " + ", ".join(
                f"{k} {v:.3g}" for k, v in self.conditioning.items()))
        lines.extend(f"warning: {w}" for w in self.warnings)
        return "\n".join(lines)

    def plot(self, path: str | Path) -> Path:
        """Measured vs simulated depth with the actuator (left) and the depth residual
        (right) of every log, saved as PNG."""
        import matplotlib.pyplot as plt

        from drifter.report import save_figure

        n = len(self.logs)
        fig, axes = plt.subplots(n, 2, figsize=(12, 2.6 * n + 0.6), squeeze=False,
                                 gridspec_kw={"width_ratios": [2, 1]})
        sims = self.simulated or [None] * n
        for (ax, res), log, sim in zip(axes, self.logs, sims, strict=True):
            ax.plot(log.t, log.depth, ".", ms=2, color="0.4", label="measured depth")
            if sim is not None:
                ax.plot(log.t, sim, "-", lw=1.2, color="C0", label="simulated (identified)")
                res.plot(log.t, 100.0 * (log.depth - sim), ".", ms=2, color="C3")
            res.axhline(0.0, color="k", lw=0.6)
            res.set_ylabel("measured - sim. [cm]")
            ax.invert_yaxis()
            ax.set_ylabel("depth [m]")
            ax.set_title(log.name, fontsize="small")
            twin = ax.twinx()
            twin.plot(log.t, log.actuator, "-", lw=0.8, color="C1")
            twin.set_ylabel("actuator [unit]", color="C1")
            ax.legend(loc="lower left", fontsize="x-small")
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 1].set_xlabel("time [s]")
        fig.tight_layout()
        return save_figure(fig, path, dpi=100)

