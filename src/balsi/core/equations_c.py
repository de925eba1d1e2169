"""C from equations written in balsi's scalar subset (:mod:`balsi.core.equations`).

Each function becomes a ``static inline`` C99 function of the same arguments (``const double *``
for inputs, ``double *`` for outputs, 2-D arrays row-major), locals declared ``double``
(``int`` for loop counters and integer arithmetic on them). :func:`c_source` can also
write the forward-mode derivative of a function without calls or returns:
``<name>_d(args..., d_args...)`` gives the outputs' directional derivative along the
direction ``d_<input>`` (an FMU's ``fmi*GetDirectionalDerivative`` is built on it).
Operations keep Python's order of evaluation, so C and Python agree to rounding.
"""

from __future__ import annotations

import ast
from collections.abc import Sequence

from .equations import MATH_FUNCTIONS, ScalarFunction, is_int_expr
from .errors import InvalidArgumentError

__all__ = ["c_source", "c_expression"]

_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}


class _Writer:
    """Emits one function's C; ``prefix`` names the C functions of the equations."""

    def __init__(self, f: ScalarFunction, prefix: str) -> None:
        self.f, self.prefix = f, prefix

    def fail(self, node: ast.AST, what: str) -> InvalidArgumentError:
        return InvalidArgumentError(f"equations {self.f.name} (line {getattr(node, 'lineno', '?')}): {what}")

    # -- expressions -----------------------------------------------------------------
    def index(self, e: ast.Subscript) -> str:
        if isinstance(e.value, ast.Tuple):  # a constant tuple of ints: a C99 compound literal
            items = ", ".join(str(x.value) for x in e.value.elts if isinstance(x, ast.Constant))
            return f"((const int[]){{{items}}})[{self.expr(e.slice)}]"
        assert isinstance(e.value, ast.Name)
        name = e.value.id
        parts = e.slice.elts if isinstance(e.slice, ast.Tuple) else [e.slice]
        for p in parts:
            if not is_int_expr(p, self.f.ints):
                raise self.fail(e, f"index of {name} must be integer arithmetic")
        idx = [self.expr(p) for p in parts]
        if len(idx) == 1:
            return f"{name}[{idx[0]}]"
        return f"{name}[({idx[0]}) * {self.dimension(e, name, 1)} + ({idx[1]})]"

    def dimension(self, node: ast.AST, name: str, axis: int) -> int:
        shape = self.f.shapes.get(name)
        if shape is None:
            raise self.fail(node, f"C needs the size of {name} (axis {axis}): declare its shape with @equation "
                                  "and give the dimensions it names as constants")
        return shape[axis]

    def expr(self, e: ast.expr) -> str:
        if isinstance(e, ast.Constant):
            return str(e.value) if type(e.value) is int else _float(e.value, self, e)
        if isinstance(e, ast.Name):
            return e.id
        if isinstance(e, ast.Subscript):
            return self.index(e)
        if isinstance(e, ast.UnaryOp):
            return f"({'-' if isinstance(e.op, ast.USub) else '+'}{self.expr(e.operand)})"
        if isinstance(e, ast.BinOp):
            return self.binop(e)
        if isinstance(e, ast.IfExp):
            return f"({self.condition(e.test)} ? {self.expr(e.body)} : {self.expr(e.orelse)})"
        if isinstance(e, ast.Call):
            return self.call(e)
        raise self.fail(e, f"cannot translate {type(e).__name__}")  # parse() let nothing else through

    def binop(self, e: ast.BinOp) -> str:
        left, right = self.expr(e.left), self.expr(e.right)
        if isinstance(e.op, ast.Pow):
            k = e.right.value if isinstance(e.right, ast.Constant) else None
            if k == 2:
                return f"({left} * {left})"
            return f"pow({left}, {right})"
        ints = is_int_expr(e.left, self.f.ints) and is_int_expr(e.right, self.f.ints)
        if isinstance(e.op, ast.Div) and ints:
            return f"((double)({left}) / ({right}))"  # Python's / of ints is a float
        if isinstance(e.op, ast.FloorDiv):
            if not ints:
                raise self.fail(e, "// is for integers (non-negative: C truncates)")
            return f"({left} / {right})"
        return f"({left} {_OPS[type(e.op)]} {right})"

    def condition(self, e: ast.expr) -> str:
        if isinstance(e, ast.BoolOp):
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(self.condition(v) for v in e.values) + ")"
        if isinstance(e, ast.UnaryOp):
            return f"(!{self.condition(e.operand)})"
        assert isinstance(e, ast.Compare)
        return f"({self.expr(e.left)} {_CMP[type(e.ops[0])]} {self.expr(e.comparators[0])})"

    def call(self, e: ast.Call) -> str:
        f = e.func
        if isinstance(f, ast.Attribute):
            args = ", ".join(self.expr(a) for a in e.args)
            return f"{MATH_FUNCTIONS[f.attr]}({args})"
        assert isinstance(f, ast.Name)
        if f.id == "float":
            return f"((double)({self.expr(e.args[0])}))"
        if f.id == "int":
            return f"((int)({self.expr(e.args[0])}))"
        if f.id == "len":
            assert isinstance(e.args[0], ast.Name)  # parse() admits only an array argument
            return str(self.dimension(e, e.args[0].id, 0))
        if f.id in ("abs", "min", "max"):
            name = {"abs": "fabs", "min": "fmin", "max": "fmax"}[f.id]
            return f"{name}({', '.join(self.expr(a) for a in e.args)})"
        args = ", ".join(a.id if isinstance(a, ast.Name) and a.id in self.f.arguments else self.expr(a) for a in e.args)
        return f"{self.prefix}{f.id}({args})"

    # -- statements ------------------------------------------------------------------
    def body(self, stmts: Sequence[ast.stmt], indent: str) -> list[str]:
        out: list[str] = []
        for s in stmts:
            out += self.stmt(s, indent)
        return out

    def stmt(self, s: ast.stmt, ind: str) -> list[str]:
        if isinstance(s, ast.Assign):
            t, v = s.targets[0], s.value
            if isinstance(t, ast.Tuple) and isinstance(v, ast.Tuple):
                return [f"{ind}{self.target(a)} = {self.expr(b)};" for a, b in zip(t.elts, v.elts, strict=True)]
            return [f"{ind}{self.target(t)} = {self.expr(v)};"]
        if isinstance(s, ast.AugAssign):
            return [f"{ind}{self.target(s.target)} {_OPS[type(s.op)]}= {self.expr(s.value)};"]
        if isinstance(s, ast.For):
            return self.loop(s, ind)
        if isinstance(s, ast.If):
            out = [f"{ind}if {self.condition(s.test)} {{", *self.body(s.body, ind + "    ")]
            if s.orelse:
                out += [f"{ind}}} else {{", *self.body(s.orelse, ind + "    ")]
            return out + [f"{ind}}}"]
        if isinstance(s, ast.Return):
            return [f"{ind}return {self.expr(s.value)};" if s.value is not None else f"{ind}return;"]
        if isinstance(s, ast.Expr) and isinstance(s.value, ast.Call):
            return [f"{ind}{self.expr(s.value)};"]
        return []  # a docstring or pass

    def target(self, t: ast.expr) -> str:
        return self.index(t) if isinstance(t, ast.Subscript) else self.expr(t)

    def loop(self, s: ast.For, ind: str) -> list[str]:
        assert isinstance(s.iter, ast.Call) and isinstance(s.target, ast.Name)
        args = [self.expr(a) for a in s.iter.args]
        start, stop = ("0", args[0]) if len(args) == 1 else (args[0], args[1])
        step = int(ast.literal_eval(s.iter.args[2])) if len(args) == 3 else 1
        i = s.target.id
        head = f"for ({i} = {start}; {i} {'<' if step > 0 else '>'} {stop}; {i} += {step})"
        return [f"{ind}{head} {{", *self.body(s.body, ind + "    "), f"{ind}}}"]

    # -- the function ----------------------------------------------------------------
    def signature(self, suffix: str = "", tangent: bool = False) -> str:
        f = self.f
        params = [f"{'double' if a in f.outputs else 'const double'} *{a}" for a in f.arguments]
        if tangent:
            params += [f"{'double' if a in f.outputs else 'const double'} *d_{a}" for a in f.arguments]
        ret = "double" if f.returns else "void"
        return f"static inline {ret} {self.prefix}{f.name}{suffix}({', '.join(params) or 'void'})"

    def unused(self, tangent: bool = False) -> list[str]:
        """``(void)`` casts of the arguments the body never reads (C warns of them)."""
        used = {n.id for n in ast.walk(self.f.tree) if isinstance(n, ast.Name)}
        names = [a for a in self.f.arguments if a not in used]
        if tangent:
            names += [f"d_{a}" for a in self.f.arguments if a not in used]
        return [f"    (void){a};" for a in names]

    def declarations(self, tangent: bool = False) -> list[str]:
        f = self.f
        ints = [n for n in f.locals if n in f.ints]
        floats = [n for n in f.locals if n not in f.ints]
        out = []
        if ints:
            out.append(f"    int {', '.join(ints)};")
        if floats:
            out.append(f"    double {', '.join(floats)};")
        if tangent and floats:  # zero: a derivative only some branches set is still defined
            out.append(f"    double {', '.join(f'd_{n} = 0.0' for n in floats)};")
        return out

    def function(self) -> str:
        lines = [self.signature() + " {", *self.declarations(), *self.unused(),
                 *self.body(self.f.tree.body, "    "), "}"]
        return "\n".join(lines)


def _float(value: object, w: _Writer, node: ast.AST) -> str:
    assert isinstance(value, (int, float))  # parse() admits no other constants
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise w.fail(node, f"constant {text} has no C literal")
    return text if any(c in text for c in ".e") else text + ".0"


class _Tangent(_Writer):
    """Forward-mode derivative: every float ``x`` gets ``d_x``, emitted before ``x`` changes."""

    def d(self, e: ast.expr) -> str | None:
        """The derivative of ``e`` as C, or None when it is zero."""
        if isinstance(e, ast.Constant) or is_int_expr(e, self.f.ints):
            return None
        if isinstance(e, ast.Name):
            return f"d_{e.id}"
        if isinstance(e, ast.Subscript):
            return "d_" + self.index(e)
        if isinstance(e, ast.UnaryOp):
            de = self.d(e.operand)
            return None if de is None else (f"(-{de})" if isinstance(e.op, ast.USub) else de)
        if isinstance(e, ast.IfExp):
            a, b = self.d(e.body), self.d(e.orelse)
            return None if a is None and b is None else f"({self.condition(e.test)} ? {a or '0.0'} : {b or '0.0'})"
        if isinstance(e, ast.BinOp):
            return self.d_binop(e)
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Attribute):
            return self.d_math(e)
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in ("float", "abs"):
            de = self.d(e.args[0])
            if de is None or e.func.id == "float":
                return de
            return f"({self.expr(e.args[0])} >= 0.0 ? {de} : -{de})"
        raise self.fail(e, f"no derivative of {ast.unparse(e)} (calls of other functions, min and max)")

    def d_binop(self, e: ast.BinOp) -> str | None:
        a, b = self.expr(e.left), self.expr(e.right)
        da, db = self.d(e.left), self.d(e.right)
        if isinstance(e.op, (ast.Add, ast.Sub)):
            op = _OPS[type(e.op)]
            if da is None and db is None:
                return None
            if db is None:
                return da
            return f"({da or '0.0'} {op} {db})"
        if isinstance(e.op, ast.Mult):
            terms = ([f"{da} * {b}"] if da else []) + ([f"{a} * {db}"] if db else [])
            return f"({' + '.join(terms)})" if terms else None
        if isinstance(e.op, ast.Div):
            if db is None:
                return None if da is None else f"({da} / {b})"
            return f"(({da or '0.0'} - {a} / {b} * {db}) / {b})"
        # a ** b
        if db is not None:
            return f"(pow({a}, {b}) * ({db} * log({a}){f' + {b} * {da} / {a}' if da else ''}))"
        if da is None:
            return None
        return f"({b} * pow({a}, {b} - 1) * {da})"

    def d_math(self, e: ast.Call) -> str | None:
        assert isinstance(e.func, ast.Attribute)
        name, args = e.func.attr, e.args
        xs = [self.expr(a) for a in args]
        ds = [self.d(a) for a in args]
        if all(d is None for d in ds):
            return None
        x, dx = xs[0], ds[0] or "0.0"
        rules = {
            "sin": lambda: f"(cos({x}) * {dx})",
            "cos": lambda: f"(-sin({x}) * {dx})",
            "tan": lambda: f"({dx} / (cos({x}) * cos({x})))",
            "exp": lambda: f"(exp({x}) * {dx})",
            "log": lambda: f"({dx} / {x})",
            "sqrt": lambda: f"({dx} / (2.0 * sqrt({x})))",
            "sinh": lambda: f"(cosh({x}) * {dx})",
            "cosh": lambda: f"(sinh({x}) * {dx})",
            "tanh": lambda: f"((1.0 - tanh({x}) * tanh({x})) * {dx})",
            "atan": lambda: f"({dx} / (1.0 + {x} * {x}))",
            "fabs": lambda: f"({x} >= 0.0 ? {dx} : -{dx})",
            "atan2": lambda: f"(({xs[1]} * {dx} - {x} * {ds[1] or '0.0'}) / ({x} * {x} + {xs[1]} * {xs[1]}))",
            "hypot": lambda: f"(({x} * {dx} + {xs[1]} * {ds[1] or '0.0'}) / hypot({x}, {xs[1]}))",
        }
        if name not in rules:
            raise self.fail(e, f"no derivative rule for math.{name}")
        return rules[name]()

    def stmt(self, s: ast.stmt, ind: str) -> list[str]:
        if isinstance(s, ast.Assign):
            pairs = (list(zip(s.targets[0].elts, s.value.elts, strict=True))
                     if isinstance(s.targets[0], ast.Tuple) and isinstance(s.value, ast.Tuple)
                     else [(s.targets[0], s.value)])
            out = []
            for t, v in pairs:
                if not (isinstance(t, ast.Name) and t.id in self.f.ints):
                    out.append(f"{ind}d_{self.target(t)} = {self.d(v) or '0.0'};")
                out.append(f"{ind}{self.target(t)} = {self.expr(v)};")
            return out
        if isinstance(s, ast.AugAssign):
            return self.d_augmented(s, ind)
        if isinstance(s, (ast.Return, ast.Expr)) and not (
            isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)
        ):
            raise self.fail(s, "the derivative is written for functions without calls or return values")
        return super().stmt(s, ind)

    def d_augmented(self, s: ast.AugAssign, ind: str) -> list[str]:
        t = self.target(s.target)
        if isinstance(s.target, ast.Name) and s.target.id in self.f.ints:
            return super().stmt(s, ind)
        v, dv = self.expr(s.value), self.d(s.value) or "0.0"
        if isinstance(s.op, (ast.Add, ast.Sub)):
            d = f"{ind}d_{t} {_OPS[type(s.op)]}= {dv};"
        elif isinstance(s.op, ast.Mult):
            d = f"{ind}d_{t} = d_{t} * {v} + {t} * {dv};"
        else:
            d = f"{ind}d_{t} = (d_{t} - {t} / {v} * {dv}) / {v};"
        return [d, f"{ind}{t} {_OPS[type(s.op)]}= {v};"]

    def function(self) -> str:
        floats = [n for n in self.f.locals if n not in self.f.ints]
        lines = [self.signature("_d", tangent=True) + " {", *self.declarations(tangent=True),
                 *self.unused(tangent=True), *self.body(self.f.tree.body, "    "),
                 *[f"    (void)d_{n};" for n in floats], "}"]
        return "\n".join(lines)


def c_expression(f: ScalarFunction, node: ast.expr, prefix: str = "") -> str:
    """One expression of ``f`` as C (for tests and tools).

    Examples
    --------
    >>> from balsi.core.equations import parse
    >>> import math
    >>> def g(x): return math.cos(x[0]) ** 2 / 3
    >>> f = parse(g)
    >>> c_expression(f, f.tree.body[0].value)
    '((cos(x[0]) * cos(x[0])) / 3)'
    """
    return _Writer(f, prefix).expr(node)


def c_source(functions: Sequence[ScalarFunction], prefix: str, tangents: Sequence[str] = (), guard: str = "") -> str:
    """C99 source (a header of ``static`` functions) for parsed equations.

    Parameters
    ----------
    functions : sequence of ScalarFunction
        From :func:`~balsi.core.equations.parse_all` (callees first).
    prefix : str
        Put before every function's name (a C identifier prefix, e.g. ``"two_link_"``).
    tangents : sequence of str
        Functions to also write the derivative ``<prefix><name>_d`` of.
    guard : str
        Include-guard macro; default from the prefix.

    Returns
    -------
    str

    Examples
    --------
    >>> from balsi.core.equations import equation, parse_all
    >>> @equation(y=(1,))
    ... def square(x, y):
    ...     y[0] = x[0] * x[0]
    >>> src = c_source(parse_all([square]), "demo_", tangents=["square"])
    >>> print(src[src.index("static inline void demo_square_d"):].splitlines()[1])
        d_y[0] = (d_x[0] * x[0] + x[0] * d_x[0]);
    """
    if not prefix.replace("_", "a").isalnum() or prefix[:1].isdigit():
        raise InvalidArgumentError(f"prefix must be a C identifier part, got {prefix!r}")
    names = {f.name for f in functions}
    for t in tangents:
        if t not in names:
            raise InvalidArgumentError(f"tangents: {t!r} is not one of the functions {sorted(names)}")
    macro = guard or f"BALSI_{prefix.upper().strip('_')}_EQUATIONS_H"
    parts = [
        "/* Generated by balsi.core.equations_c from the Python equations: do not edit. */",
        f"#ifndef {macro}", f"#define {macro}", "", "#include <math.h>", "",
    ]
    for f in functions:
        parts += [_Writer(f, prefix).function(), ""]
        if f.name in tangents:
            parts += [_Tangent(f, prefix).function(), ""]
    return "\n".join(parts + [f"#endif /* {macro} */", ""])
