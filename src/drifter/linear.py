"""The controller-side model, linearized per branch, as python-control systems.

:func:`state_space` gives ``control.StateSpace`` objects of the smooth model (eq. 15) at an
operating point, on one branch of the complementarity (:mod:`drifter.model`):

``"valve"``
    the pump idle, the valve target ``u_v`` the input;
``"pump"``
    the valve idle, the pump target ``u_p`` the input;
``"hold"``
    both devices idle: the actuator stays where it is, no input acts (``B = 0``).

States ``[depth m, velocity m/s, actuator unit]`` in deviation from the operating point,
output the depth [m], input the device's target [unit]. The matrices are
:func:`drifter.model.jacobian` at the point with the idle device's term dropped, and the
active device's target equal to the actuator output (a device at rest on its target):
the actuator row is then the lag ``-(ks/2) rate (u - u_target)``, a pole at ``-ks f(d) / 2``
(valve, about -56 /s at the surface) or ``-ks k_p / 2`` (pump, -412 /s). With ``dt`` the
system is the exact zero-order hold (eq. 17, :func:`drifter.model.discretize`), the
discretization the controllers use.

What it is good for: small moves about a point, those a device completes within a
sample (``|du| < rate dt``). Larger moves are rate-limited, and a reversal changes the
branch; both are outside a linear model, and inside the exact plant
(:mod:`drifter.plant`). At ``velocity = 0`` the quadratic drag has no slope: the
mechanics are a double integrator.

:func:`pid_transfer_function` is drifter's PID (:mod:`drifter.controllers.pid`) as a
discrete transfer function, for loop analysis on a branch; the caller gives its gains
and sample time (a ``PIDOptions``' ``kp, ki, kd, dt``), so this module needs no controller.

Needs python-control: ``pip install 'drifter[control]'``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from drifter.model import discretize, jacobian
from drifter.params import DrifterParams
from drifter.physics import SIGMOID_STEEPNESS

if TYPE_CHECKING:
    import control

__all__ = ["BRANCHES", "KS", "branch_matrices", "pid_transfer_function", "state_space"]

BRANCHES = ("valve", "pump", "hold")
KS = SIGMOID_STEEPNESS  # the paper's sigmoid steepness (eq. 14): drifter.physics.SIGMOID_STEEPNESS
STATES = ("depth", "velocity", "actuator")
_INPUT = {"valve": "valve_target", "pump": "pump_target", "hold": "target"}


def branch_matrices(branch: str, x: Sequence[float], params: DrifterParams | None = None,
                    ks: float = KS) -> tuple[np.ndarray, np.ndarray]:
    """``Ac`` (3, 3) and ``Bc`` (3, 1) of ``branch`` at the state ``x`` (see the module docstring).

    Parameters
    ----------
    branch : {"valve", "pump", "hold"}
    x : sequence of 3 floats
        Operating point ``[depth m, velocity m/s, actuator unit]``.
    params : DrifterParams, optional
        The model's parameters (paper values by default).
    ks : float
        Sigmoid steepness of eq. (14).

    Returns
    -------
    Ac : ndarray, shape (3, 3)
    Bc : ndarray, shape (3, 1)
        The active device's target column [1/s in the actuator row]; zeros on ``"hold"``.
    """
    if branch not in BRANCHES:
        raise ValueError(f"unknown branch {branch!r}; branches: {list(BRANCHES)}")
    x = np.asarray(x, dtype=float)
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x must be 3 finite numbers [depth m, velocity m/s, actuator unit], got {x!r}")
    valve, pump = branch == "valve", branch == "pump"
    Ac, Bc = jacobian(x, x[2], x[2], params or DrifterParams(), ks, valve=valve, pump=pump)
    column = 0 if valve else 1  # hold: both columns are zero
    return Ac, Bc[:, column:column + 1]


def state_space(branch: str, x: Sequence[float], params: DrifterParams | None = None,
                dt: float | None = None, ks: float = KS) -> control.StateSpace:
    """The linearized model on ``branch`` at ``x`` as a ``control.StateSpace``.

    Parameters
    ----------
    branch, x, params, ks
        As for :func:`branch_matrices`.
    dt : float, optional
        Sample time [s]: the exact zero-order hold at ``dt``; continuous time without it.

    Returns
    -------
    control.StateSpace
        States ``depth, velocity, actuator``; one input (the device's target [unit]);
        output ``depth`` [m].

    Examples
    --------
    >>> from drifter.linear import state_space
    >>> sys = state_space("valve", [5.0, 0.0, 0.0])
    >>> sys.state_labels, sys.input_labels, sys.output_labels
    (['depth', 'velocity', 'actuator'], ['valve_target'], ['depth'])
    >>> round(float(sys.A[2, 2]), 2)   # -ks f(5 m) / 2: the valve's lag [1/s]
    -102.37
    >>> state_space("pump", [5.0, 0.0, 0.0], dt=1.0).dt
    1.0
    """
    import control

    Ac, Bc = branch_matrices(branch, x, params, ks)
    C, D = np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1))
    labels = {"states": list(STATES), "inputs": [_INPUT[branch]], "outputs": ["depth"],
              "name": f"drifter-{branch}"}
    if dt is None:
        return control.ss(Ac, Bc, C, D, **labels)
    if not dt > 0:
        raise ValueError(f"sample time dt must be > 0 s, got {dt!r}")
    Ad, Bd = discretize(Ac, Bc, dt)
    return control.ss(Ad, Bd, C, D, dt, **labels)


def pid_transfer_function(kp: float, ki: float, kd: float, dt: float) -> control.TransferFunction:
    """drifter's PID as a discrete transfer function from depth error [m] to target [unit].

    ``u_k = kp e_k + ki I_k + kd (e_k - e_{k-1}) / dt`` with ``I_k = I_{k-1} + e_k dt``
    (:class:`~drifter.controllers.pid.PID`: forward-Euler integral, backward-difference
    derivative), i.e. ``C(z) = kp + ki dt z / (z - 1) + kd (z - 1) / (dt z)``. Anti-windup
    and derivative on measurement are not in it (saturation is not linear; the latter
    changes no pole).

    Parameters
    ----------
    kp, ki, kd : float
        The gains: ``kp`` [unit/m], ``ki`` [unit/(m s)], ``kd`` [unit s/m] (the paper's:
        2.3, 0.01, 10, the defaults of :class:`~drifter.controllers.pid.PIDOptions`).
    dt : float
        Sample time [s] (the paper's: 1).

    Examples
    --------
    >>> from drifter.controllers.pid import PIDOptions
    >>> from drifter.linear import pid_transfer_function
    >>> o = PIDOptions()                       # the paper's gains
    >>> pid = pid_transfer_function(o.kp, o.ki, o.kd, o.dt)
    >>> pid.dt, [round(float(c), 2) for c in pid.num[0][0]]
    (1.0, [12.31, -22.3, 10.0])
    """
    import control

    if not (np.isfinite([kp, ki, kd]).all() and np.isfinite(dt) and dt > 0):
        raise ValueError(f"the PID needs finite gains and a sample time dt > 0 s, got kp={kp!r}, "
                         f"ki={ki!r}, kd={kd!r}, dt={dt!r}")
    T = dt
    num = (kp * np.array([1.0, -1.0, 0.0]) + ki * T * np.array([1.0, 0.0, 0.0])
           + kd / T * np.array([1.0, -2.0, 1.0]))
    return control.tf(num, [1.0, -1.0, 0.0], T, inputs="error", outputs="target", name="pid")
