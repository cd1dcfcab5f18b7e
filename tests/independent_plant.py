"""An independent drifter plant and closed loop, written from MODEL.md only.

This module does NOT import :mod:`drifter.plant` or :mod:`drifter.simulate`: it is the
"someone else's implementation" our controllers are checked against (see
``docs/independent_checks.md``). It uses only ``DrifterParams`` for the numbers.

Two plants, both ``plant(x, u_c, dt) -> x_next`` with ``x = [d m, v m/s, u unit]``:

``IvpPlant``
    MODEL.md's hybrid equations integrated by ``scipy.integrate.solve_ivp`` (DOP853,
    ``rtol = 1e-11``, ``atol = 1e-12``) with terminal events: the actuator reaching its
    target (it then stops exactly there), the drifter rising into the surface, and the
    velocity crossing zero (restart, so ``v|v|`` is smooth on every integrated piece).
    Surface rule (its own, as MODEL.md demands only "physical"): ``d`` never below 0; a
    drifter rising into ``d = 0`` stops there (``v = 0``); at ``d = 0`` with
    ``k_uF u <= 0`` it floats at rest until ``u`` becomes positive.
``SgnRK4Plant``
    The literal ``sgn`` equations (eq. 8 with the pump's minus sign) with fixed-step RK4
    (or Euler) at ``h = 0.01`` s, as a careless implementation would: the actuator
    chatters around ``u_c``; the surface by projection (``d < 0 -> d = 0``, and ``v = 0``
    if rising).

``run(controller, r, duration, plant, ...)`` is a minimal zero-order-hold loop with
optional measurement noise; ``python tests/independent_plant.py`` runs the whole study
and prints the table of ``docs/independent_checks.md``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from drifter.params import DrifterParams

__all__ = [
    "IvpPlant",
    "LoopRecord",
    "SgnRK4Plant",
    "overshoot_pct",
    "run",
    "settle_time",
]


def _valve(p: DrifterParams, d: float) -> float:
    """Valve flow ``f(d) = k_pq sqrt(k_dp d + dp0)`` [unit/s] (0 if the root is negative)."""
    return p.k_pq * math.sqrt(max(0.0, p.k_dp * d + p.dp0))


class IvpPlant:
    """Hybrid MODEL.md plant integrated by ``solve_ivp`` with events.

    Parameters
    ----------
    params : DrifterParams
        The plant's truth (may differ from the controller's model).
    rtol, atol : float
        ``solve_ivp`` tolerances.
    """

    def __init__(self, params: DrifterParams | None = None, rtol: float = 1e-11,
                 atol: float = 1e-12) -> None:
        self.p = params if params is not None else DrifterParams()
        self.rtol, self.atol = rtol, atol

    def __call__(self, x: np.ndarray, u_c: float, dt: float) -> np.ndarray:
        p = self.p
        d, v, u = (float(a) for a in x)
        target = min(max(float(u_c), p.u_min), p.u_max)
        if d <= 0.0:
            d = 0.0
            v = max(v, 0.0)
        t = 0.0
        pieces = 0
        while t < dt:
            pieces += 1
            if pieces > 10_000:
                raise RuntimeError("independent plant: too many event restarts")
            if u == target:
                mode = 0
            else:
                mode = 1 if target > u else -1
            # Floating: at the surface, at rest, net force up or zero (u == 0 with the
            # valve opening is a lift-off at once).
            floating = d <= 0.0 and v <= 0.0 and (u < 0.0 or (u == 0.0 and mode <= 0))
            if floating:
                t, u = self._float(t, dt, u, target, mode)
                d, v = 0.0, 0.0
            else:
                t, d, v, u = self._free(t, dt, d, v, u, target, mode)
        return np.array([d, v, u])

    def _float(self, t: float, dt: float, u: float, target: float,
               mode: int) -> tuple[float, float]:
        """At rest on the surface: only the actuator moves; stop when ``u`` reaches 0 going up."""
        p = self.p
        rate = 0.0 if mode == 0 else (_valve(p, 0.0) if mode > 0 else -p.k_p)
        if rate == 0.0:
            return dt, u
        t_stop = (target - u) / rate
        t_lift = -u / rate if (mode > 0 and target > 0.0) else math.inf
        step = min(dt - t, t_stop, t_lift)
        if step == t_stop:
            return t + step, target
        if step == t_lift:
            return t + step, 0.0
        return t + step, u + rate * step

    def _free(self, t: float, dt: float, d: float, v: float, u: float, target: float,
              mode: int) -> tuple[float, float, float, float]:
        """Integrate the free mechanics until the sample end or the next event."""
        p = self.p
        m, k, kuf, kp = p.m, p.k, p.k_uF, p.k_p
        # Fixed sign of v on this piece: v's own, or at v = 0 the way the force (or, at
        # zero force, the actuator's motion) pushes.
        if v != 0.0:
            s = math.copysign(1.0, v)
        elif kuf * u != 0.0:
            s = math.copysign(1.0, kuf * u)
        else:
            s = 1.0 if mode > 0 else -1.0

        def rhs(_t: float, y: np.ndarray) -> list[float]:
            dd, vv, uu = y
            du = _valve(p, dd) if mode > 0 else (-kp if mode < 0 else 0.0)
            return [vv, (kuf * uu - k * s * vv * vv) / m, du]

        def ev_surface(_t: float, y: np.ndarray) -> float:
            return y[0]

        def ev_reverse(_t: float, y: np.ndarray) -> float:
            return y[1]

        def ev_target(_t: float, y: np.ndarray) -> float:
            return y[2] - target

        ev_surface.terminal = True
        ev_surface.direction = -1
        ev_reverse.terminal = True
        ev_reverse.direction = -s  # v leaves the sign s
        ev_target.terminal = True
        events = [ev_surface, ev_reverse] + ([ev_target] if mode != 0 else [])
        sol = solve_ivp(rhs, (t, dt), [d, v, u], method="DOP853", rtol=self.rtol,
                        atol=self.atol, events=events)
        if sol.status < 0:
            raise RuntimeError(f"independent plant: solve_ivp failed: {sol.message}")
        d1, v1, u1 = (float(a) for a in sol.y[:, -1])
        t1 = float(sol.t[-1])
        if sol.status == 1:
            if sol.t_events[0].size:  # rose into the surface: stops there
                d1, v1 = 0.0, 0.0
            if sol.t_events[1].size:  # reversal: the next piece has the other sign
                v1 = 0.0
            if mode != 0 and sol.t_events[2].size:  # actuator stops at its target
                u1 = target
            if t1 <= t:
                raise RuntimeError(f"independent plant: zero-length piece at x={[d, v, u]}")
        return t1, max(d1, 0.0), v1, u1


class SgnRK4Plant:
    """Literal ``sgn`` plant, fixed-step RK4 (or Euler), surface by projection.

    Parameters
    ----------
    params : DrifterParams
    h : float
        Fixed step [s].
    method : {"rk4", "euler"}
    """

    def __init__(self, params: DrifterParams | None = None, h: float = 0.01,
                 method: str = "rk4") -> None:
        if method not in ("rk4", "euler"):
            raise ValueError(f"method must be 'rk4' or 'euler', got {method!r}")
        self.p = params if params is not None else DrifterParams()
        self.h, self.method = h, method

    def _rhs(self, y: np.ndarray, u_c: float) -> np.ndarray:
        p = self.p
        d, v, u = y
        e = u_c - u
        valve = max(0.0, float(np.sign(e))) * _valve(p, d)
        pump = max(0.0, float(np.sign(-e))) * p.k_p
        return np.array([v, (p.k_uF * u - p.k * v * abs(v)) / p.m, valve - pump])

    def __call__(self, x: np.ndarray, u_c: float, dt: float) -> np.ndarray:
        p = self.p
        u_c = min(max(float(u_c), p.u_min), p.u_max)
        y = np.array(x, dtype=float)
        n = max(1, math.ceil(dt / self.h - 1e-9))
        h = dt / n
        for _ in range(n):
            if self.method == "euler":
                y = y + h * self._rhs(y, u_c)
            else:
                k1 = self._rhs(y, u_c)
                k2 = self._rhs(y + 0.5 * h * k1, u_c)
                k3 = self._rhs(y + 0.5 * h * k2, u_c)
                k4 = self._rhs(y + h * k3, u_c)
                y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            if y[0] < 0.0:
                y[0] = 0.0
                y[1] = max(y[1], 0.0)
            y[2] = min(max(y[2], p.u_min), p.u_max)
        return y


@dataclass
class LoopRecord:
    """Closed-loop samples: ``t, d, v, u`` (N + 1), ``u_c`` (N), true states."""

    t: np.ndarray
    d: np.ndarray
    v: np.ndarray
    u: np.ndarray
    u_c: np.ndarray


def run(controller, r: float | Callable[[float], float], duration: float,
        plant_fn: Callable[[np.ndarray, float, float], np.ndarray],
        x0: tuple[float, float, float] = (0.0, 0.0, 0.0), dt: float = 1.0,
        noise: tuple[float, float, float] | None = None, seed: int = 0) -> LoopRecord:
    """Zero-order-hold loop: controller sees (noisy) ``x_k``, plant holds ``u_c`` for ``dt``.

    Parameters
    ----------
    controller : drifter Controller
        Anything with ``reset()`` and ``step(t, x, r) -> u_c``.
    r : float or callable
        Setpoint [m] (constant or function of time).
    duration : float
        Length [s].
    plant_fn : callable
        ``plant_fn(x, u_c, dt) -> x_next``.
    x0 : tuple
        Initial true state.
    noise : (sigma_d m, sigma_v m/s, sigma_u unit) or None
        Gaussian measurement noise; the measured depth is not clipped at 0.
    """
    setpoint = r if callable(r) else (lambda _t, _r=float(r): _r)
    n = int(round(duration / dt))
    rng = np.random.default_rng(seed)
    xs = np.zeros((n + 1, 3))
    ucs = np.zeros(n)
    xs[0] = x0
    controller.reset()
    for i in range(n):
        t = i * dt
        meas = xs[i].copy()
        if noise is not None:
            meas = meas + rng.normal(0.0, 1.0, 3) * np.asarray(noise)
            meas[0] = max(meas[0], 0.0)  # a pressure sensor does not read above the surface
        ucs[i] = controller.step(t, meas, setpoint(t))
        xs[i + 1] = plant_fn(xs[i], ucs[i], dt)
    t = np.arange(n + 1) * dt
    return LoopRecord(t, xs[:, 0], xs[:, 1], xs[:, 2], ucs)


def settle_time(t: np.ndarray, y: np.ndarray, r: float, band: float) -> float:
    """First sample time after which ``|y - r| <= band`` to the end; ``inf`` if never."""
    out = np.flatnonzero(np.abs(y - r) > band)
    if out.size == 0:
        return float(t[0])
    return math.inf if out[-1] == len(t) - 1 else float(t[out[-1] + 1])


def overshoot_pct(y: np.ndarray, r: float, y0: float) -> float:
    """Largest excursion beyond ``r`` in the step's direction, % of ``|r - y0|``."""
    step = r - y0
    beyond = (y - r) * math.copysign(1.0, step)
    return float(max(0.0, beyond.max()) / abs(step) * 100.0)


# -- the study (python tests/independent_plant.py) -------------------------------------

# Perturbed plants: (label, changes as fractions of the paper value).
PERTURBATIONS: list[tuple[str, dict[str, float]]] = [
    *[(f"{key} {s:+d}%", {key: s / 100}) for key in ("k", "k_uF", "k_p", "k_pq")
      for s in (-20, -10, 10, 20)],
    ("k+20% k_uF-20% k_p-20% k_pq-20%", {"k": 0.2, "k_uF": -0.2, "k_p": -0.2, "k_pq": -0.2}),
    ("k-20% k_uF+20% k_p+20% k_pq+20%", {"k": -0.2, "k_uF": 0.2, "k_p": 0.2, "k_pq": 0.2}),
]

NOISE = (0.01, 0.005, 1.0)  # depth m, velocity m/s, actuator unit (1 sigma)


def perturbed(changes: dict[str, float], base: DrifterParams | None = None) -> DrifterParams:
    """``base`` with each named parameter scaled by ``1 + fraction``."""
    base = base if base is not None else DrifterParams()
    return base.replace(**{k: getattr(base, k) * (1.0 + f) for k, f in changes.items()})


@dataclass
class CaseResult:
    """Facts of one closed-loop run on an independent plant."""

    settled: float  # 2 % settling time [s] (inf if never)
    overshoot: float  # [%] of the step
    d_min: float
    d_max: float
    rmse: float  # RMS of the true depth error over the last 200 s [m]
    failures: list[str]


def check_run(controller, r0: float, r: float, duration: float, plant_fn,
              noise: tuple[float, float, float] | None = None, seed: int = 0) -> CaseResult:
    """Run one case and collect the physical facts and every failed check.

    Checks: no exception, finite states and targets, ``u_min <= u_c <= u_max``, depth
    within ``[0, 1.25 r]`` for a dive (``[r - 0.25 |step|, r0]`` and never at the surface
    for an ascent) and, without noise, settled in the 2 % band before the end.
    """
    p = controller.params
    failures: list[str] = []
    try:
        rec = run(controller, r, duration, plant_fn, x0=(r0, 0.0, 0.0), noise=noise, seed=seed)
    except Exception as exc:  # a failure to report, not to hide
        return CaseResult(math.nan, math.nan, math.nan, math.nan, math.nan,
                          [f"raised {type(exc).__name__}: {exc}"])
    if not (np.all(np.isfinite(rec.d)) and np.all(np.isfinite(rec.u_c))):
        failures.append("non-finite")
    if rec.u_c.min() < p.u_min or rec.u_c.max() > p.u_max:
        failures.append("u_c outside limits")
    step = abs(r - r0)
    lo, hi = (0.0, 1.25 * r) if r > r0 else (r - 0.25 * step, r0)
    if rec.d.min() < lo - 1e-9 or rec.d.max() > hi + 1e-9:
        failures.append(f"left [{lo:.3g}, {hi:.3g}] m: {rec.d.min():.3f}..{rec.d.max():.3f}")
    if r < r0 and r > 0.0 and rec.d.min() <= 0.0:
        failures.append("ascent reached the surface")
    ts = settle_time(rec.t, rec.d, r, 0.02 * step)
    if noise is None and not math.isfinite(ts):
        failures.append("not settled")
    tail = rec.t >= rec.t[-1] - 200.0
    rmse = float(np.sqrt(np.mean((rec.d[tail] - r) ** 2)))
    return CaseResult(ts, overshoot_pct(rec.d, r, r0), float(rec.d.min()),
                      float(rec.d.max()), rmse, failures)


def study_controllers() -> list[str]:
    """Every registered controller, plus rate-nlp if its module exists."""
    from drifter.controllers import controller_names

    names = controller_names()
    if "rate-nlp" not in names:
        try:
            import drifter.controllers.rate_nlp  # noqa: F401  (registers it if it can)
        except ImportError:
            pass
        from drifter.controllers import controller_names as again

        names = again()
    return names


@dataclass
class StudyRow:
    """One run of the study."""

    controller: str
    plant: str
    kind: str  # "nominal" | "perturbed" | "noise"
    r0: float
    r: float
    label: str
    res: CaseResult

    @property
    def case(self) -> str:
        return f"{self.r0:g} -> {self.r:g} m"

    def cell(self) -> str:
        fail = "; ".join(self.res.failures)
        return f"{self.res.settled:g} / {self.res.overshoot:.1f}" + (f" ({fail})" if fail else "")


def crosscheck(params: DrifterParams, seed: int = 1, sequences: int = 40,
               steps: int = 40) -> tuple[float, int]:
    """Largest ``|x_ours - x_independent|`` over random target sequences, surface samples.

    Half the sequences start at 0-0.5 m with small targets around ``u = 0`` (surface
    contact, floating, lift-off); the others anywhere in 0-15 m with small, large
    (end-stop) and hold targets and sample times of 0.05-5 s. Each step starts both
    plants from the independent plant's state.
    """
    from drifter.plant import Plant

    ours, theirs = Plant(params), IvpPlant(params)
    rng = np.random.default_rng(seed)
    worst, surface = 0.0, 0
    for seq in range(sequences):
        near = seq % 2 == 0
        x = (np.array([rng.uniform(0, 0.5), 0.0, rng.uniform(-5, 5)]) if near
             else np.array([rng.uniform(0, 15), 0.0, rng.uniform(-30, 30)]))
        for _ in range(steps):
            kind = rng.integers(4)
            if near or kind == 0:
                u_c = x[2] + rng.uniform(-6, 6)
            elif kind == 1:
                u_c = x[2] + rng.uniform(-1, 1)
            elif kind == 2:
                u_c = rng.uniform(params.u_min, params.u_max)
            else:
                u_c = x[2]
            dt = 1.0 if near or rng.random() < 0.8 else rng.uniform(0.05, 5.0)
            a, b = ours.step(x.copy(), float(u_c), float(dt)), theirs(x.copy(), float(u_c), float(dt))
            worst = max(worst, float(np.max(np.abs(a - b))))
            surface += int(b[0] == 0.0)
            x = b
    return worst, surface


def noise_channels(names: list[str], duration: float) -> None:
    """Steady RMSE [m] with one noise channel at a time (prints a markdown table)."""
    from drifter.controllers import make_controller

    paper = DrifterParams()
    channels = [("depth 1 cm", (NOISE[0], 0, 0)), ("velocity 5 mm/s", (0, NOISE[1], 0)),
                ("actuator 1 unit", (0, 0, NOISE[2])), ("all", NOISE)]
    print("\nSteady RMSE of the true depth [m] (last 200 s of a dive from the surface), "
          "one noise channel at a time (`ivp`)\n")
    print("| controller | r m | " + " | ".join(c for c, _ in channels) + " |")
    print("|---|---|" + "---|" * len(channels))
    for name in names:
        for r in (3.0, 10.0):
            cells = [check_run(make_controller(name, paper), 0.0, r, duration,
                               IvpPlant(paper), noise=nz).rmse for _, nz in channels]
            print(f"| {name} | {r:g} | " + " | ".join(f"{c:.3f}" for c in cells) + " |",
                  flush=True)


class CarelessSurfacePlant(SgnRK4Plant):
    """Literal sgn plant, Euler, depth clipped at 0 but the velocity left as it is."""

    def __call__(self, x: np.ndarray, u_c: float, dt: float) -> np.ndarray:
        p = self.p
        u_c = min(max(float(u_c), p.u_min), p.u_max)
        y = np.array(x, dtype=float)
        n = max(1, math.ceil(dt / self.h - 1e-9))
        for _ in range(n):
            y = y + dt / n * self._rhs(y, u_c)
            y[0] = max(y[0], 0.0)
        return y


def extras(names: list[str]) -> None:
    """Edge cases outside the paper's dives (prints a markdown table)."""
    from drifter.controllers import make_controller

    paper = DrifterParams()
    cases = [  # label, r, x0, duration, plant, controller options
        ("r = 0 from 10 m", 0.0, (10.0, 0.0, 0.0), 400.0, IvpPlant(paper), {}),
        ("r = 0.2 m", 0.2, (0.0, 0.0, 0.0), 400.0, IvpPlant(paper), {}),
        ("r = 50 m", 50.0, (0.0, 0.0, 0.0), 1000.0, IvpPlant(paper), {}),
        ("5 -> 8 m moving (v 0.15, u 40)", 8.0, (5.0, 0.15, 40.0), 400.0, IvpPlant(paper), {}),
        ("floating u = -50 -> 3 m", 3.0, (0.0, 0.0, -50.0), 400.0, IvpPlant(paper), {}),
        ("careless surface 0 -> 3 m", 3.0, (0.0, 0.0, 0.0), 300.0,
         CarelessSurfacePlant(paper), {}),
        ("dt = 0.5 s, 0 -> 5 m", 5.0, (0.0, 0.0, 0.0), 400.0, IvpPlant(paper), {"dt": 0.5}),
        ("dt = 2 s, 0 -> 5 m", 5.0, (0.0, 0.0, 0.0), 400.0, IvpPlant(paper), {"dt": 2.0}),
    ]
    print("\nEdge cases (`ivp` unless named): settled 2 % [s] / overshoot [%] (failures)\n")
    print("| case | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for label, r, x0, duration, plant, opts in cases:
        cells = []
        for name in names:
            dt = opts.get("dt", 1.0)
            try:
                rec = run(make_controller(name, paper, **opts), r, duration, plant, x0=x0,
                          dt=dt)
            except Exception as exc:  # the finding to print
                cells.append(f"raised {type(exc).__name__}")
                continue
            step = abs(r - x0[0])
            ts = settle_time(rec.t, rec.d, r, 0.02 * step)
            os_ = overshoot_pct(rec.d, r, x0[0])
            bad = [] if np.all(np.isfinite(rec.d)) else ["NaN"]
            cells.append(f"{ts:g} / {os_:.1f}" + (f" ({', '.join(bad)})" if bad else ""))
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)
    print("\nAscents from rest at 10 m with a longer horizon (`make_controller(name, Np=...)`):"
          " settled 2 % [s] / overshoot [%] / shallowest depth [m]\n")
    print("| controller | Np | 10 -> 2 m | 10 -> 5 m |")
    print("|---|---|---|---|")
    for name in ("mccmpc", "mpc"):
        for n_p in (None, 60, 120):
            cells = []
            for r in (2.0, 5.0):
                opts = {} if n_p is None else {"Np": n_p}
                rec = run(make_controller(name, paper, **opts), r, 400.0, IvpPlant(paper),
                          x0=(10.0, 0.0, 0.0))
                cells.append(f"{settle_time(rec.t, rec.d, r, 0.02 * (10 - r)):g} / "
                             f"{overshoot_pct(rec.d, r, 10.0):.1f} / {rec.d.min():.3f}")
            print(f"| {name} | {n_p or 'default'} | " + " | ".join(cells) + " |", flush=True)


def run_study(names: list[str], duration: float, parts: list[str]) -> list[StudyRow]:
    """Every controller x plant x case of ``docs/independent_checks.md``."""
    from drifter.controllers import make_controller

    paper = DrifterParams()
    plants = {
        "ivp": lambda q: IvpPlant(q),
        "sgn-rk4": lambda q: SgnRK4Plant(q),
        "sgn-euler": lambda q: SgnRK4Plant(q, method="euler"),
    }
    cases = [(0.0, r) for r in (1.0, 3.0, 5.0, 10.0)] + [(10.0, 2.0), (10.0, 5.0)]
    rows: list[StudyRow] = []

    def record(row: StudyRow) -> None:
        rows.append(row)
        print(f"{row.controller:17s} {row.plant:9s} {row.case:10s} {row.label:34s} "
              f"ts={row.res.settled:<6g} os={row.res.overshoot:6.2f}% "
              f"{'; '.join(row.res.failures) or 'ok'}", file=sys.stderr, flush=True)

    for name in names:
        # rate-nlp solves an IPOPT problem every sample (~0.1 s): a reduced set.
        slow = name == "rate-nlp"
        dur = min(duration, 400.0) if slow else duration
        if "nominal" in parts:
            for plant, build in plants.items():
                if slow and plant == "sgn-euler":
                    continue
                for r0, r in (cases[1:2] if slow and plant != "ivp" else cases):
                    res = check_run(make_controller(name, paper), r0, r, dur, build(paper))
                    record(StudyRow(name, plant, "nominal", r0, r, "", res))
        if "perturbed" in parts:
            for label, changes in (PERTURBATIONS[-2:] if slow else PERTURBATIONS):
                for r0, r in ((0.0, 10.0),) if slow else ((0.0, 3.0), (0.0, 10.0)):
                    res = check_run(make_controller(name, paper), r0, r, dur,
                                    IvpPlant(perturbed(changes)))
                    record(StudyRow(name, "ivp", "perturbed", r0, r, label, res))
        if "noise" in parts:
            for r0, r in ((0.0, 10.0),) if slow else ((0.0, 3.0), (0.0, 10.0), (10.0, 2.0)):
                res = check_run(make_controller(name, paper), r0, r, dur, IvpPlant(paper),
                                noise=NOISE)
                record(StudyRow(name, "ivp", "noise", r0, r, "noise", res))
    return rows


def print_summary(rows: list[StudyRow], full: bool = False) -> None:
    """Markdown tables: nominal cells per plant, perturbed and noise digests, optional full."""
    names = list(dict.fromkeys(row.controller for row in rows))
    for plant in ("ivp", "sgn-rk4", "sgn-euler"):
        sel = [row for row in rows if row.kind == "nominal" and row.plant == plant]
        if not sel:
            continue
        cases = list(dict.fromkeys(row.case for row in sel))
        print(f"\nNominal plant `{plant}`: settled 2 % [s] / overshoot [%] (failures)\n")
        print("| controller | " + " | ".join(cases) + " |")
        print("|---|" + "---|" * len(cases))
        for name in names:
            cells = {row.case: row.cell() for row in sel if row.controller == name}
            if cells:
                print(f"| {name} | " + " | ".join(cells.get(c, "-") for c in cases) + " |")
    sel = [row for row in rows if row.kind == "perturbed"]
    if sel:
        print("\nPerturbed plants (`ivp`, controller keeps the paper's values): runs passing "
              "every check, worst overshoot, slowest 2 % settling, failing cases\n")
        print("| controller | pass | worst overshoot % | slowest settling s | failing |")
        print("|---|---|---|---|---|")
        for name in names:
            mine = [row for row in sel if row.controller == name]
            if not mine:
                continue
            ok = sum(not row.res.failures for row in mine)
            worst = max(row.res.overshoot for row in mine)
            slowest = max(row.res.settled for row in mine)
            bad = [f"{row.case} {row.label}: {', '.join(row.res.failures)}"
                   for row in mine if row.res.failures]
            failing = "; ".join(bad[:3]) + (f"; ... and {len(bad) - 3} more" if len(bad) > 3
                                            else "") if bad else "-"
            print(f"| {name} | {ok}/{len(mine)} | {worst:.1f} | {slowest:g} | {failing} |")
    sel = [row for row in rows if row.kind == "noise"]
    if sel:
        print("\nMeasurement noise (1 cm, 5 mm/s, 1 unit; `ivp`): steady RMSE of the true "
              "depth over the last 200 s [m], overshoot [%], failures\n")
        cases = list(dict.fromkeys(row.case for row in sel))
        print("| controller | " + " | ".join(cases) + " |")
        print("|---|" + "---|" * len(cases))
        for name in names:
            cells = {row.case: f"{row.res.rmse:.3f} / {row.res.overshoot:.1f}"
                     + (f" ({'; '.join(row.res.failures)})" if row.res.failures else "")
                     for row in sel if row.controller == name}
            if cells:
                print(f"| {name} | " + " | ".join(cells.get(c, "-") for c in cases) + " |")
    if full:
        print("\n| controller | plant | case | label | settled 2 % [s] | overshoot % | "
              "depth range m | steady RMSE m | failures |")
        print("|---|---|---|---|---|---|---|---|---|")
        for row in rows:
            r = row.res
            print(f"| {row.controller} | {row.plant} | {row.case} | {row.label} | "
                  f"{r.settled:g} | {r.overshoot:.2f} | {r.d_min:.3f}..{r.d_max:.3f} | "
                  f"{r.rmse:.4f} | {'; '.join(r.failures) or 'ok'} |")


def main(argv: list[str] | None = None) -> int:
    """Print the study's tables (markdown) to stdout, progress to stderr."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", nargs="*", default=None)
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--parts", nargs="*",
                    default=["crosscheck", "nominal", "perturbed", "noise", "noise-channels",
                             "extras"])
    ap.add_argument("--full", action="store_true", help="also print every run")
    args = ap.parse_args(argv)
    names = args.controllers or study_controllers()
    if "crosscheck" in args.parts:
        print("\nExact plant vs independent plant: largest state difference over 40 random "
              "sequences of 40 targets (half at the surface)\n")
        print("| parameters | worst abs difference | samples ending at d = 0 |")
        print("|---|---|---|")
        for label, changes in [("paper", {}), ("k+20% k_p+20% k_pq-20%",
                                                {"k": 0.2, "k_p": 0.2, "k_pq": -0.2})]:
            worst, surface = crosscheck(perturbed(changes))
            print(f"| {label} | {worst:.2e} | {surface} |")
    rows = run_study(names, args.duration, args.parts)
    print_summary(rows, full=args.full)
    if "noise-channels" in args.parts:
        noise_channels([n for n in names if n != "rate-nlp"], args.duration)
    if "extras" in args.parts:
        extras([n for n in names if n != "rate-nlp"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
