"""The controller step as one expression graph, lowered to a straight-line program.

An exported controller is a CasADi SX Function ``step(x, in) -> (x_next, out)``.  Its
algorithm (CasADi's instruction list: one elementary operation per line, on a work vector) is
lowered once to :class:`Program`, from which :mod:`._c` writes C99 and :mod:`._python` plain
Python: both execute the same operations in the same order on IEEE doubles, so they agree to
the last bit except where a libm function (sin, cos, atan2 ...) rounds differently.  The
floating-point operations of a step are counted from the same list.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["Instr", "Program", "lower", "rhs", "assignments", "FLOP_OPS"]

#: binary infix operators: CasADi op code -> symbol (same in C and Python)
BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
#: comparisons and logic (results 0.0 / 1.0)
COMPARE = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}
LOGIC = {ca.OP_AND: "and", ca.OP_OR: "or"}
#: unary functions: op code -> name of the C99 <math.h> function (Python: math.<name>)
UNARY = {ca.OP_SQRT: "sqrt", ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan",
         ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_FABS: "fabs", ca.OP_ATAN: "atan",
         ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_TANH: "tanh", ca.OP_FLOOR: "floor",
         ca.OP_CEIL: "ceil"}
FUNC2 = {ca.OP_ATAN2: "atan2", ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow"}
#: operations counted as floating-point operations (everything but moves, inputs, constants)
FLOP_OPS = (set(BINARY) | set(COMPARE) | set(LOGIC) | set(UNARY) | set(FUNC2)
            | {ca.OP_FMIN, ca.OP_FMAX, ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_INV,
               ca.OP_SIGN, ca.OP_NOT, ca.OP_IF_ELSE_ZERO})
_SUPPORTED = FLOP_OPS | {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN}


@dataclass(frozen=True)
class Instr:
    """One line: ``w[out] = op(w[args])``; for an input ``args = (input, nonzero)``, for an
    output ``out = (output, nonzero)``; ``const`` holds a constant's value."""

    op: int
    out: tuple[int, ...]
    args: tuple[int, ...]
    const: float = 0.0


@dataclass(frozen=True)
class Program:
    """A straight-line program of ``work`` doubles (the lowered step).

    Attributes
    ----------
    code : tuple of Instr
    work : int
        Size of the work vector.
    n_in : tuple of int
        Length of each input (``x``, ``in``).
    n_out : tuple of int
        Length of each output (``x_next``, ``out``).
    """

    code: tuple[Instr, ...]
    work: int
    n_in: tuple[int, ...]
    n_out: tuple[int, ...]

    @property
    def flops(self) -> int:
        """Floating-point operations per step (each arithmetic, comparison, select and libm
        call counted as one)."""
        return sum(1 for i in self.code if i.op in FLOP_OPS)


def lower(f: ca.Function) -> Program:
    """The instruction list of the SX Function ``f`` (dense inputs and outputs)."""
    if not f.is_a("SXFunction"):
        raise TypeError("lower() needs an SX Function")
    for k in range(f.n_in()):
        if not f.sparsity_in(k).is_dense():
            raise ValueError(f"input {k} of {f.name()} must be dense")
    f = _dense_outputs(f)
    code = []
    for k in range(f.n_instructions()):
        op = int(f.instruction_id(k))
        if op not in _SUPPORTED:
            raise ValueError(f"operation {op} of {f.name()} has no C/Python form")
        ins = tuple(int(v) for v in f.instruction_input(k))
        outs = tuple(int(v) for v in f.instruction_output(k))
        const = float(f.instruction_constant(k)) if op == ca.OP_CONST else 0.0
        code.append(Instr(op, outs, ins, const))
    return Program(tuple(code), int(f.sz_w()),
                   tuple(int(f.nnz_in(k)) for k in range(f.n_in())),
                   tuple(int(f.nnz_out(k)) for k in range(f.n_out())))


def _dense_outputs(f: ca.Function) -> ca.Function:
    """``f`` with every output densified (a structural zero becomes a stored 0)."""
    if all(f.sparsity_out(k).is_dense() for k in range(f.n_out())):
        return f
    args = [ca.SX.sym(f.name_in(k), f.sparsity_in(k)) for k in range(f.n_in())]
    outs = [ca.densify(o) for o in f.call(args)]
    return ca.Function(f.name(), args, outs, f.name_in(), f.name_out())


def rhs(ins: Instr, name, lang: str) -> str:
    """The right-hand side of ``ins`` in ``lang`` ("c" or "py"); ``name(k)`` names work entry k.

    Selects, comparisons, sign and fmin/fmax are written as conditional expressions with the
    same NaN rules in both languages (CasADi's: ``sign(NaN) = NaN``, ``if_else_zero(NaN, y) =
    y``, fmin/fmax ignore a NaN second argument), so no libm difference can enter there.
    """
    op, a = ins.op, [name(k) for k in ins.args]
    c = lang == "c"
    if op == ca.OP_CONST:
        return _const(ins.const)
    if op == ca.OP_ASSIGN:
        return a[0]
    if op in BINARY:
        return f"{a[0]} {BINARY[op]} {a[1]}"
    if op in COMPARE:
        return _cond(f"{a[0]} {COMPARE[op]} {a[1]}", "1.0", "0.0", c)
    if op in LOGIC:
        both = f"{a[0]} != 0 {'&&' if c else 'and'} {a[1]} != 0" if op == ca.OP_AND else \
            f"{a[0]} != 0 {'||' if c else 'or'} {a[1]} != 0"
        return _cond(both, "1.0", "0.0", c)
    if op in UNARY:
        fn = UNARY[op]
        if fn in ("floor", "ceil") and not c:
            return f"float(math.{fn}({a[0]}))"
        return f"{fn}({a[0]})" if c else f"math.{fn}({a[0]})"
    if op in FUNC2:
        fn = FUNC2[op]
        return f"{fn}({a[0]}, {a[1]})" if c else f"math.{fn}({a[0]}, {a[1]})"
    return _special(op, a, c)


def _special(op: int, a: list[str], c: bool) -> str:
    if op == ca.OP_NEG:
        return f"-{a[0]}"
    if op == ca.OP_SQ:
        return f"{a[0]} * {a[0]}"
    if op == ca.OP_TWICE:
        return f"2.0 * {a[0]}"
    if op == ca.OP_INV:
        return f"1.0 / {a[0]}"
    if op == ca.OP_SIGN:
        return _cond(f"{a[0]} < 0", "-1.0", _cond(f"{a[0]} > 0", "1.0", a[0], c), c)
    if op == ca.OP_NOT:
        return _cond(f"{a[0]} == 0", "1.0", "0.0", c)
    if op == ca.OP_IF_ELSE_ZERO:
        return _cond(f"{a[0]} == 0", "0.0", a[1], c)
    if op == ca.OP_FMIN:
        return _cond(f"{a[0]} <= {a[1]} {'||' if c else 'or'} {a[1]} != {a[1]}", a[0], a[1], c)
    if op == ca.OP_FMAX:
        return _cond(f"{a[0]} >= {a[1]} {'||' if c else 'or'} {a[1]} != {a[1]}", a[0], a[1], c)
    raise ValueError(f"operation {op} has no C/Python form")


def _cond(test: str, yes: str, no: str, c: bool) -> str:
    return f"(({test}) ? {yes} : {no})" if c else f"({yes} if {test} else {no})"


def _const(v: float) -> str:
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError(f"a non-finite constant {v!r} in the controller step")
    return repr(float(v))


def assignments(prog: Program, lang: str, *, work: str, state: tuple[str, str],
                io: tuple[str, str], indent: str, end: str) -> list[str]:
    """The step's statements in ``lang`` ("c" or "py"), one per instruction of ``prog``.

    ``work`` formats work entry k (``"w[{}]"``, ``"w{}"``); ``state`` names the state in and
    out arrays, ``io`` the input and output arrays; ``indent`` starts and ``end`` ends each
    line.  Both emitters call this, so the C and the Python step run the same statements in
    the same order.
    """
    def name(k: int) -> str:
        return work.format(k)

    lines = []
    for ins in prog.code:
        if ins.op == ca.OP_INPUT:
            src = state[0] if ins.args[0] == 0 else io[0]
            lines.append(f"{indent}{name(ins.out[0])} = {src}[{ins.args[1]}]{end}")
        elif ins.op == ca.OP_OUTPUT:
            dst = state[1] if ins.out[0] == 0 else io[1]
            lines.append(f"{indent}{dst}[{ins.out[1]}] = {name(ins.args[0])}{end}")
        else:
            lines.append(f"{indent}{name(ins.out[0])} = {rhs(ins, name, lang)}{end}")
    return lines
