"""C emitted from CasADi functions (drifter.embedded.codegen) computes what CasADi evaluates."""

from __future__ import annotations

import ctypes

import casadi
import numpy as np
import pytest

from drifter.embedded import _ekf, build, codegen
from drifter.estimators import make_estimator
from drifter.estimators.ekf import model_functions
from drifter.params import DrifterParams

pytestmark = pytest.mark.skipif(
    build.compiler() is None, reason="no C compiler (set $CC, or apt-get install gcc): the C not built")


def _every_operation() -> casadi.Function:
    """A function of two inputs using every operation the emitter writes."""
    x, y = casadi.SX.sym("x", 3), casadi.SX.sym("y", 2)
    a, b, c = x[0], x[1], x[2]
    out = [a + b, a - b, a * b, a / b, -a, a + a, a * a, casadi.sqrt(casadi.fabs(a)), casadi.exp(b),
           casadi.log(casadi.fabs(c) + 1.0), casadi.sin(a), casadi.cos(b), casadi.tanh(c), casadi.fmin(a, b),
           casadi.fmax(a, c), a < b, a <= c, a == y[0], a != y[1], casadi.logic_not(a < b),
           casadi.logic_and(a < b, b < c), casadi.logic_or(a < b, c < 0.0), casadi.sign(a), casadi.sign(y[0]),
           casadi.if_else(a < y[1], b / y[0], c * 0.3), 1.5 * a + 2.0]
    return casadi.Function("every", [x, y], [casadi.vertcat(*out)], ["x", "y"], ["out"])


def _library(tmp_path, functions: dict[str, casadi.Function], precision: str = "double") -> ctypes.CDLL:
    out = tmp_path / f"gen_{precision}"
    build.copy_sources(("drifter_common.h",), out)
    build.write_config(out / "drifter_config.h", {}, precision)
    text = '#include "drifter_common.h"\n\n'
    text += "\n".join(codegen.emit(function, name)[1] for name, function in functions.items())
    (out / "emitted.c").write_text(text)
    return ctypes.CDLL(str(build.build_shared(out)))


def _call(lib: ctypes.CDLL, name: str, function: casadi.Function, *args: np.ndarray) -> np.ndarray:
    out = np.zeros(function.size1_out(0))
    arrays = [np.ascontiguousarray(a, dtype=float) for a in args]
    pointers = [a.ctypes.data_as(ctypes.c_void_p) for a in [*arrays, out]]
    getattr(lib, name)(*pointers)
    return out


def _assert_the_same(lib: ctypes.CDLL, functions: dict, name: str, x: np.ndarray, inputs: np.ndarray) -> None:
    """The emitted drifter_ekf_NAME gives what CasADi evaluates, to the bit."""
    expected = np.array(functions[name](x, inputs)).ravel()
    np.testing.assert_array_equal(_call(lib, f"drifter_ekf_{name}", functions[name], x, inputs), expected)


def test_every_operation_is_casadis_to_the_bit(tmp_path):
    function = _every_operation()
    lib = _library(tmp_path, {"every": function})
    rng = np.random.default_rng(1)
    cases = [rng.normal(0.0, 2.0, 5) for _ in range(200)]
    cases += [np.array([0.0, 1.0, -1.0, 0.0, 0.0]), np.array([-0.0, 2.0, 3.0, 1.0, -0.0]),
              np.array([1.0, 1.0, 1.0, 1.0, 1.0])]  # sign(0), ties, equalities, if_else's both sides
    for case in cases:
        x, y = case[:3], case[3:]
        expected = np.array(function(x, y)).ravel()
        np.testing.assert_array_equal(_call(lib, "every", function, x, y), expected)


def test_the_ekf_model_step_is_the_python_filters_to_the_bit(tmp_path):
    # The C pilot's model step (drifter_ekf_model.c) against the functions the Python EKF evaluates.
    params = DrifterParams().replace(pump_min_on=0.2, valve_min_on=0.05, air_volume=5.0)
    functions = model_functions(make_estimator("ekf", params))
    lib = _library(tmp_path, {f"drifter_ekf_{name}": f for name, f in functions.items()})
    rng = np.random.default_rng(2)
    for _ in range(200):
        x = np.array([rng.uniform(-0.1, 30.0), rng.normal(0.0, 0.2), *rng.uniform(0.0, 80.0, 2)])
        move = np.array([x[2] + rng.choice([0.0, rng.normal(0.0, 5.0)]), float(rng.integers(2)), 1.0])
        rk4 = np.array([rng.uniform(0.0, 1.0), x[0], x[1], 0.5, rng.normal(0.0, 8.0), rng.uniform(0.0, 1.0)])
        for name, inputs in (("move", move), ("rk4", rk4)):
            _assert_the_same(lib, functions, name, x, inputs)


def test_the_moving_water_model_is_the_python_filters_to_the_bit(tmp_path):
    # The water's velocity (an Ornstein-Uhlenbeck state): its decay over a step and its push on
    # the neutral point, with a lead.
    functions = model_functions(make_estimator("ekf", DrifterParams(), water="ou", lead=20.0))
    lib = _library(tmp_path, {f"drifter_ekf_{name}": f for name, f in functions.items()})
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = np.array([rng.uniform(0.0, 30.0), rng.normal(0.0, 0.2), *rng.uniform(0.0, 80.0, 2),
                      rng.normal(0.0, 0.05)])
        cases = {"move": [x[2] + rng.normal(0.0, 5.0), 1.0, 1.0], "rk4": [0.5, x[0], x[1], 0.5, 3.0, 0.2],
                 "turn": [rng.uniform(0.5, 3.0)], "shifted": [rng.normal(30.0, 10.0)]}
        for name, inputs in cases.items():
            _assert_the_same(lib, functions, name, x, np.array(inputs))


def test_the_exported_model_is_written_from_the_estimator():
    estimator = make_estimator("ekf", DrifterParams().replace(k_p=3.25))
    files = _ekf.generated(estimator)
    assert set(files) == {"drifter_ekf_model.h", "drifter_ekf_model.c"}
    assert "DR(3.25)" in files["drifter_ekf_model.c"]  # the pump's rate, folded in
    with pytest.raises(ValueError, match="water"):
        _ekf.generated(make_estimator("ekf", DrifterParams(), water="push"))
    moving = _ekf.generated(make_estimator("ekf", DrifterParams(), water="ou"))
    assert "DR(120.0)" in moving["drifter_ekf_model.c"]  # the water's correlation time [s]


def test_what_the_emitter_does_not_write_is_refused():
    x = casadi.SX.sym("x", 2)
    with pytest.raises(ValueError, match="not written in C"):
        codegen.emit(casadi.Function("f", [x], [casadi.atan2(x[0], x[1])]), "f")
    m, y = casadi.SX.sym("m", 2, 2), casadi.MX.sym("y")
    with pytest.raises(ValueError, match="dense column"):
        codegen.emit(casadi.Function("g", [m], [m[0, 0]]), "g")
    with pytest.raises(ValueError, match="SX function"):
        codegen.emit(casadi.Function("h", [y], [2.0 * y]), "h")
