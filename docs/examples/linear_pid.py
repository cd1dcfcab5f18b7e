"""The PID on the valve branch with python-control: Bode plot of the loop, closed-loop poles.

Run: ``python docs/examples/linear_pid.py [--out docs/figures]``; writes ``linear_pid.png``
and prints the closed-loop poles with their damping, frequency and period.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import control
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drifter import DrifterParams  # noqa: E402
from drifter.controllers.pid import PIDOptions  # noqa: E402
from drifter.linear import pid_transfer_function, state_space  # noqa: E402
from drifter.report import save_figure  # noqa: E402

params = DrifterParams()
plant = state_space("valve", [3.0, 0.0, 0.0], params, dt=1.0)  # at rest at 3 m, ZOH at 1 Hz
gains = PIDOptions()  # the paper's gains: kp 2.3, ki 0.01, kd 10, at dt = 1 s
pid = pid_transfer_function(gains.kp, gains.ki, gains.kd, gains.dt)
loop = pid * plant  # depth error [m] -> depth [m], the loop opened at the error
closed = control.feedback(loop, 1)

poles = control.poles(closed)
wn, zeta, _ = control.damp(closed, doprint=False)  # continuous equivalents at dt = 1 s
for z, w, damping in zip(poles, wn, zeta, strict=True):
    period = f"{2 * np.pi / abs(np.angle(z)):.0f} s" if z.imag else "-"
    print(f"pole z = {complex(z):.5f}  |z| = {abs(z):.5f}  damping {damping:+.4f}  "
          f"natural frequency {w:.4f} rad/s  period {period}")


def figure(out: Path) -> Path:
    """Bode plot of the loop and the closed-loop poles in the z-plane, saved as ``out/linear_pid.png``."""
    w = np.logspace(-3.5, np.log10(np.pi), 400)  # up to the Nyquist frequency [rad/s]
    resp = control.frequency_response(loop, w)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    axes[0].loglog(w, resp.magnitude)
    axes[0].axhline(1.0, color="k", lw=0.6)
    axes[0].set(xlabel="frequency [rad/s]", ylabel="|C G|", title="loop gain")
    phase = np.degrees(np.unwrap(resp.phase))
    phase -= 360.0 * np.round((phase[0] + 270.0) / 360.0)  # three integrators: -270 deg at low frequency
    crossover = w[np.argmin(np.abs(np.log(resp.magnitude)))]
    for ax in axes[:2]:
        ax.axvline(crossover, color="C3", lw=0.8, ls="--")
    axes[1].semilogx(w, phase)
    axes[1].axhline(-180.0, color="k", lw=0.6)
    axes[1].set(xlabel="frequency [rad/s]", ylabel="phase [deg]", title="loop phase")
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    axes[2].plot(circle.real, circle.imag, "k", lw=0.6)
    axes[2].plot(poles.real, poles.imag, "x", ms=8)
    axes[2].set(xlim=(0.95, 1.01), ylim=(-0.04, 0.04), xlabel="Re z", ylabel="Im z",
                title="closed-loop poles (zoom at z = 1)")
    fig.suptitle("PID (kp 2.3, ki 0.01, kd 10) on the valve branch at rest at 3 m, dt = 1 s")
    fig.tight_layout()
    return save_figure(fig, out / "linear_pid.png")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent.parent / "figures")
    print(figure(ap.parse_args().out))
