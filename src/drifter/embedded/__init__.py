"""The pilot on the drifter's own computer: generated C, built and run from Python.

:func:`export` writes the default pilot of ``make_pilot(controller, params)`` (or any
:class:`~drifter.pilot.Pilot` of a supported configuration: :func:`export_pilot`) as
portable C99 into a directory: ``drifter_pilot.h`` and ``drifter_pilot.c``, the parts'
sources, and ``drifter_config.h`` with every parameter and option as a constant. Its API::

    typedef double drifter_real;          /* float with precision="single" */
    typedef struct { ... } drifter_pilot;  /* all of the pilot's state: the caller owns it */
    void drifter_pilot_init(drifter_pilot *p);                       /* = Pilot.reset() */
    drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                    drifter_real actuator_unit, drifter_real setpoint_m);

``drifter_pilot_step`` returns what :meth:`Pilot.step <drifter.pilot.Pilot.step>` returns:
the absolute actuator target [unit]; a NaN reading is a missing one. No dynamic memory, no
recursion, no state outside ``drifter_pilot``.

:func:`load` builds such a directory with the host's C compiler (cached) and returns a
:class:`CPilot`, which :func:`drifter.simulate`, scenarios, campaigns and the runtime run
like the Python pilot.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from drifter._version import __version__
from drifter.embedded import _ekf, _mccmpc, _planner, _rate_mpc, build
from drifter.params import DrifterParams
from drifter.pilot import SETPOINT_JUMP, Pilot, make_pilot

__all__ = ["CONTROLLERS", "CPilot", "compiled", "export", "export_pilot", "load"]

# The controllers whose pilot exports, and the module that writes each one's constants.
CONTROLLERS = {"rate-mpc": _rate_mpc, "mccmpc": _mccmpc}
_COMMON = ("drifter_common.h", "drifter_physics.h", "drifter_pilot.c")
_HOST = "drifter_host.c"  # what load() adds to a directory's sources: sizes and read-outs for ctypes
_MANIFEST = "drifter_pilot.json"


def export(controller: str, out: str | os.PathLike, params: DrifterParams | None = None,
           precision: str = "double") -> Path:
    """Write the default pilot of ``make_pilot(controller, params)`` as C into ``out``.

    Parameters
    ----------
    controller : str
        A name of :data:`CONTROLLERS`.
    out : path
        The directory (created; files of the same names are replaced).
    params : DrifterParams, optional
        The drifter as the pilot knows it (paper values by default).
    precision : {"double", "single"}
        ``drifter_real``: ``double`` or ``float``.

    Returns
    -------
    Path
        ``out``.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"export-c: controller {controller!r} has no C pilot; known: {sorted(CONTROLLERS)}")
    return export_pilot(make_pilot(controller, params), out, precision)


def export_pilot(pilot: Pilot, out: str | os.PathLike, precision: str = "double") -> Path:
    """Write ``pilot`` (a :class:`~drifter.pilot.Pilot` of a configuration the C implements) as C.

    A configuration the C does not implement (another estimator or water model, a
    controller not in :data:`CONTROLLERS`) is a ``ValueError`` naming it.
    """
    if precision not in build.PRECISIONS:
        raise ValueError(f"precision must be one of {build.PRECISIONS}, got {precision!r}")
    if not isinstance(pilot, Pilot):
        raise TypeError(f"export_pilot needs a drifter.pilot.Pilot, got {type(pilot).__name__}")
    name = pilot.controller.name
    if name not in CONTROLLERS:
        raise ValueError(f"export-c: controller {name!r} has no C pilot; known: {sorted(CONTROLLERS)}")
    if pilot.estimator.name not in ("ekf", "ekf-bank"):
        raise ValueError(f"export-c: estimator {pilot.estimator.name!r} has no C version; "
                         "the C pilot's is 'ekf' or 'ekf-bank'")
    parts = [(_ekf, pilot.estimator), (CONTROLLERS[name], pilot.controller)]
    if pilot.planner is not None:
        parts.append((_planner, pilot.planner))
    constants = {**_pilot_constants(pilot)}
    sources: list[str] = list(_COMMON)
    generated: dict[str, str] = {}  # the sources generated from the Python's definitions
    for module, obj in parts:
        given = module.constants(obj)
        clash = {k for k in given.keys() & constants.keys() if given[k] != constants[k]}
        if clash:  # two parts sizing or setting the same macro otherwise: neither may win silently
            raise ValueError(f"export-c: the parts disagree on {sorted(clash)}")
        constants.update(given)
        sources += [s for s in module.SOURCES if s not in sources]
        generated.update(module.generated(obj) if hasattr(module, "generated") else {})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    build.copy_sources(sources, out)
    for name, text in generated.items():
        (out / name).write_text(text)
    settings = {"version": __version__, "precision": precision, "name": pilot.name, "dt": pilot.dt,
                "params": pilot.params.to_dict(), "settings": pilot.settings()}
    build.write_config(out / "drifter_config.h", constants, precision, comment=_describe(settings))
    # (drifter_physics.h: the parts' static inline laws, no part of the API)
    headers = [s for s in sources if s.endswith(".h") and s not in ("drifter_common.h", "drifter_physics.h")]
    (out / "drifter_pilot.h").write_text(_pilot_header(settings, headers, pilot.planner is not None,
                                                       pilot.options.water_frame))
    (out / _MANIFEST).write_text(json.dumps(settings, indent=1, default=str) + "\n")
    (out / "README.md").write_text(_readme(settings))
    return out


def _pilot_constants(pilot: Pilot) -> dict[str, float | int | bool]:
    """The pilot's own options and the drifter's parameters the glue reads."""
    p, o = pilot.params, pilot.options
    return {"DRIFTER_PILOT_HOLD": pilot.planner is not None, "DRIFTER_PILOT_FOLLOW": o.follow,
            "DRIFTER_PILOT_DEADBAND": o.deadband, "DRIFTER_PILOT_DEADBAND_RANGE": o.deadband_range,
            "DRIFTER_PILOT_PULSE_FACTOR": o.pulse_factor, "DRIFTER_PILOT_DT": pilot.dt,
            "DRIFTER_PILOT_WATER_FRAME": o.water_frame, "DRIFTER_PILOT_SETPOINT_JUMP": SETPOINT_JUMP,
            "DRIFTER_U_MIN": p.u_min, "DRIFTER_U_MAX": p.u_max, "DRIFTER_K_P": p.k_p,
            "DRIFTER_PUMP_MIN_ON": p.pump_min_on, "DRIFTER_VALVE_MIN_ON": p.valve_min_on,
            "DRIFTER_K_PQ": p.k_pq, "DRIFTER_K_DP": p.k_dp, "DRIFTER_DP0": p.dp0}


def _describe(settings: Mapping[str, Any]) -> str:
    params = ", ".join(f"{k} = {v!r}" for k, v in settings["params"].items())
    return (f"Pilot {settings['name']} generated by drifter {settings['version']} "
            f"({settings['precision']}).\nParameters: {params}.\nEvery option: drifter_pilot.json.")


def _pilot_header(settings: Mapping[str, Any], headers: list[str], hold: bool, water_frame: bool) -> str:
    parts = "\n".join(f'#include "{h}"' for h in headers if h != "drifter_pilot.h")
    planner = "    drifter_planner planner;      /* the hold planner */\n" if hold else ""
    water = ("    drifter_real r_ref;           /* the water frame's setpoint: at its last jump [m] */\n"
             "    drifter_real r_last;          /* the last setpoint [m] */\n") if water_frame else ""
    comment = "\n".join(f" * {line}".rstrip() for line in _describe(settings).splitlines())
    return f"""/* drifter_pilot.h: the on-board pilot of a drifter, as C.
{comment}
 *
 * drifter_pilot_step returns the absolute actuator target [unit] for the readings at t [s]
 * (depth [m], actuator [unit]; NaN: missing) and the setpoint [m]. Call it every
 * DRIFTER_PILOT_DT s. No dynamic memory, no state outside drifter_pilot.
 */
#ifndef DRIFTER_PILOT_H
#define DRIFTER_PILOT_H

#include <math.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {{
#endif

#include "drifter_common.h"
{parts}

#define DRIFTER_VERSION_STRING \\
    "drifter {settings['version']} pilot {settings['name']} {settings['precision']}"

typedef struct {{
    drifter_bank estimator;       /* the depth and actuator readings' filters */
    drifter_controller controller;
{planner}    int holding;                  /* the planner holds */
    int has_command;              /* a target has been issued */
    drifter_real command;         /* the last target [unit] */
    drifter_real at;              /* the neutral point when it was issued [unit] */
    drifter_real x_hat[3];        /* depth [m], velocity [m/s], net actuator [unit] */
    drifter_real neutral;         /* the estimated neutral point [unit] */
    drifter_real frame;           /* the neutral point of the controller's last state [unit] */
{water}}} drifter_pilot;

void drifter_pilot_init(drifter_pilot *p);
drifter_real drifter_pilot_step(drifter_pilot *p, drifter_real t, drifter_real depth_m,
                                drifter_real actuator_unit, drifter_real setpoint_m);
const char *drifter_pilot_version(void);

#ifdef __cplusplus
}}
#endif

#endif /* DRIFTER_PILOT_H */
"""


def _readme(settings: Mapping[str, Any]) -> str:
    return f"""# drifter pilot `{settings['name']}` ({settings['precision']} precision)

Generated by drifter {settings['version']}. Every parameter and option is a constant of
`drifter_config.h`; `drifter_pilot.json` lists them as the Python pilot reported them.

Build with any C99 compiler, e.g. on the host:

    cc -std=c99 -O2 -c *.c        # or: cc -std=c99 -O2 your_main.c *.c -lm

Use:

    #include "drifter_pilot.h"
    static drifter_pilot pilot;               /* the caller owns all of its state */
    drifter_pilot_init(&pilot);
    /* every {settings['dt']:g} s: */
    target = drifter_pilot_step(&pilot, t, depth_m, actuator_unit, setpoint_m);

`drifter_pilot_step` returns the absolute actuator target [unit]; a NaN reading is a missing
one (the filter predicts through it). There is no dynamic memory and no state outside
`drifter_pilot`.
"""


class CPilot:
    """A generated C pilot built on the host, run like :class:`~drifter.pilot.Pilot`.

    Attributes
    ----------
    name, dt, params : str, float, DrifterParams
        As the exported pilot's.
    estimator : object
        Its ``estimate()`` gives the C estimator's ``(depth, velocity, actuator, neutral)``.
    directory : Path
        The generated sources.
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        manifest = self.directory / _MANIFEST
        if not manifest.exists():
            raise FileNotFoundError(f"{self.directory} holds no exported pilot (no {_MANIFEST})")
        self._settings = json.loads(manifest.read_text())
        self.name = f"{self._settings['name']}[c]"
        self.dt = float(self._settings["dt"])
        self.params = DrifterParams.from_dict(self._settings["params"])
        self.precision = self._settings["precision"]
        real = ctypes.c_float if self.precision == "single" else ctypes.c_double
        self._real = real
        lib = ctypes.CDLL(str(build.build_shared(self.directory, extra=[build.CSRC / _HOST])))
        lib.drifter_pilot_step.restype = real
        lib.drifter_pilot_step.argtypes = [ctypes.c_void_p, real, real, real, real]
        lib.drifter_host_size.restype = ctypes.c_size_t
        lib.drifter_host_estimate.argtypes = [ctypes.c_void_p, ctypes.POINTER(real)]
        lib.drifter_host_failures.restype = ctypes.c_int
        self._lib = lib
        self._state = ctypes.create_string_buffer(int(lib.drifter_host_size()))
        self._out = (real * 4)()
        self.estimator = _Estimate(self)
        self.reset()

    def reset(self) -> None:
        self._lib.drifter_pilot_init(self._state)

    def step(self, t: float, depth: float, actuator: float, r: float) -> float:
        """The absolute actuator target [unit] (see :meth:`drifter.pilot.Pilot.step`)."""
        return float(self._lib.drifter_pilot_step(self._state, t, depth, actuator, r))

    @property
    def solver_failures(self) -> int:
        return int(self._lib.drifter_host_failures(self._state))

    def settings(self) -> dict[str, Any]:
        return {**self._settings["settings"], "backend": "c", "precision": self.precision}

    def _estimate(self) -> tuple[float, float, float, float]:
        self._lib.drifter_host_estimate(self._state, self._out)
        return tuple(float(x) for x in self._out)  # type: ignore[return-value]


class _Estimate:
    """The C pilot's estimator as the loop reads it (``estimate()``)."""

    name = "ekf"

    def __init__(self, pilot: CPilot) -> None:
        self._pilot = pilot

    def estimate(self) -> tuple[float, float, float, float]:
        return self._pilot._estimate()


def load(directory: str | os.PathLike) -> CPilot:
    """Build an exported pilot's directory on the host (cached) and return it as a :class:`CPilot`.

    A missing C compiler or a failed build is a ``RuntimeError`` saying what failed.
    """
    return CPilot(directory)


def compiled(pilot: Pilot, precision: str = "double") -> CPilot:
    """``pilot`` as a :class:`CPilot`: exported into a cache directory named by the export's
    content (under ``$DRIFTER_CACHE``, default ``~/.cache/drifter``) and built there once."""
    root = build.cache_dir() / "pilots"
    root.mkdir(parents=True, exist_ok=True)
    partial: Path | None = Path(tempfile.mkdtemp(dir=root))
    try:
        export_pilot(pilot, partial, precision)
        digest = hashlib.sha256()
        for path in sorted(partial.iterdir()):
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
        directory = root / digest.hexdigest()[:20]
        if not (directory / _MANIFEST).exists():
            with contextlib.suppress(OSError):  # another process cached the same export first
                os.replace(partial, directory)
                partial = None
    finally:
        if partial is not None:
            shutil.rmtree(partial, ignore_errors=True)
    return CPilot(directory)
