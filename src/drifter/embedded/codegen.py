"""C from CasADi: a function of the pilot's Python definitions, emitted as straight-line C99.

The pilot's model is written once, in Python (for the EKF's model step:
:func:`drifter.estimators.ekf.model_functions`). :func:`emit` walks the algorithm of such a
function (a CasADi ``SX`` function of dense vectors) and writes it as one C function of
``drifter_real`` arrays: the same operations in the same order, so that in double precision
the C computes what CasADi evaluates for the Python filter, to the bit. The code uses the
``DR_*`` math of ``drifter_common.h`` (float functions with ``--precision single``), keeps its
temporaries in one local array, and is warning-free under ``-std=c99 -pedantic -Wall -Wextra``.
"""

from __future__ import annotations

import functools
from typing import Any

__all__ = ["emit"]


@functools.cache
def _templates() -> dict[int, str]:
    """C for each CasADi operation (``{a}``, ``{b}``: its operands)."""
    import casadi as ca

    return {
        ca.OP_ASSIGN: "{a}", ca.OP_ADD: "{a} + {b}", ca.OP_SUB: "{a} - {b}", ca.OP_MUL: "{a} * {b}",
        ca.OP_DIV: "{a} / {b}", ca.OP_NEG: "-{a}", ca.OP_TWICE: "DR(2.0) * {a}", ca.OP_SQ: "{a} * {a}",
        ca.OP_SQRT: "DR_SQRT({a})", ca.OP_EXP: "DR_EXP({a})", ca.OP_LOG: "DR_LOG({a})",
        ca.OP_SIN: "DR_SIN({a})", ca.OP_COS: "DR_COS({a})", ca.OP_TANH: "DR_TANH({a})",
        ca.OP_FABS: "DR_FABS({a})", ca.OP_FMIN: "DR_FMIN({a}, {b})", ca.OP_FMAX: "DR_FMAX({a}, {b})",
        ca.OP_LT: "{a} < {b}", ca.OP_LE: "{a} <= {b}", ca.OP_EQ: "{a} == {b}", ca.OP_NE: "{a} != {b}",
        ca.OP_NOT: "!{a}", ca.OP_AND: "{a} && {b}", ca.OP_OR: "{a} || {b}",
        # CasADi's sign (0 at 0, NaN at NaN) and if_else_zero (the second operand where the first is not 0).
        ca.OP_SIGN: "{a} < DR(0.0) ? DR(-1.0) : ({a} > DR(0.0) ? DR(1.0) : {a})",
        ca.OP_IF_ELSE_ZERO: "{a} ? {b} : DR(0.0)",
    }


def _literal(value: float) -> str:
    if value != value or value in (float("inf"), float("-inf")):
        raise ValueError(f"codegen: a constant {value!r} has no C literal here")
    return f"DR({float(value)!r})"


def emit(function: Any, name: str) -> tuple[str, str]:
    """The C declaration and definition of ``function`` as ``void name(inputs..., outputs...)``.

    Parameters
    ----------
    function : casadi.Function
        An ``SX`` function of dense column vectors; its inputs and outputs name the C
        function's arrays (``const drifter_real x[4]``, ..., ``drifter_real out[3]``).
    name : str
        The C function's name.

    Returns
    -------
    tuple of str
        ``(declaration, definition)``.

    Raises
    ------
    ValueError
        For an operation, a sparse argument or a constant the emitter does not write.
    """
    import casadi as ca

    if not function.is_a("SXFunction"):
        raise ValueError(f"codegen: {function.name()} is not an SX function")
    arrays = [f"const drifter_real {function.name_in(i)}[{_dense(function, function.sparsity_in(i))}]"
              for i in range(function.n_in())]
    arrays += [f"drifter_real {function.name_out(i)}[{_dense(function, function.sparsity_out(i))}]"
               for i in range(function.n_out())]
    signature = f"void {name}({', '.join(arrays)})"
    templates = _templates()
    lines, used = [], set()
    for k in range(function.n_instructions()):
        op, given = function.instruction_id(k), function.instruction_input(k)
        put = function.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"w[{put[0]}] = {function.name_in(given[0])}[{given[1]}];")
            used.add(given[0])
        elif op == ca.OP_OUTPUT:
            lines.append(f"{function.name_out(put[0])}[{put[1]}] = w[{given[0]}];")
        elif op == ca.OP_CONST:
            lines.append(f"w[{put[0]}] = {_literal(function.instruction_constant(k))};")
        elif op in templates:
            text = templates[op].format(**dict(zip("ab", (f"w[{i}]" for i in given), strict=False)))
            lines.append(f"w[{put[0]}] = {text};" if op == ca.OP_ASSIGN else f"w[{put[0]}] = ({text});")
        else:
            node = function.instructions_sx()[k]
            raise ValueError(f"codegen: operation {ca.print_operator(node, ['A', 'B'][:len(given)])!r} "
                             f"of {function.name()} is not written in C")
    unused = [f"(void){function.name_in(i)};" for i in range(function.n_in()) if i not in used]
    body = [f"drifter_real w[{max(function.sz_w(), 1)}];", *unused, *lines]
    return f"{signature};", f"{signature}\n{{\n" + "".join(f"    {line}\n" for line in body) + "}\n"


def _dense(function: Any, sparsity: Any) -> int:
    if not sparsity.is_dense() or sparsity.size2() != 1:
        raise ValueError(f"codegen: {function.name()} has an argument that is not a dense column")
    return sparsity.size1()
