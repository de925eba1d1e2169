"""Equations written once, as scalar Python, for every backend.

A block's mathematics is stated as plain Python functions in a small subset that numba
compiles and that translates line for line to C (:mod:`balsi.core.equations_c`):

- arguments are float arrays, 1-D (``x[i]``) or 2-D (``A[i, j]``); the outputs, which the
  caller passes filled with zeros, are declared with their shapes by :func:`equation`
  (``@equation(y=(2,))``), and so are 2-D inputs (``inputs={"A": (3, 3)}``);
- module-level int and float constants (``N = 3``) are read as literals, and so are tuples
  of non-negative ints given as constants (indices, read with ``T[i]``);
- the body assigns local scalars, writes and reads array entries, calls ``math.*``,
  ``abs``, ``min``, ``max``, ``float``, ``int``, ``len`` (of a 1-D array argument) and the
  other functions of the same equations, loops ``for i in range(...)``, branches
  ``if``/``elif``/``else``, divides integers with ``//`` (non-negative operands) and may
  return a float.

A function can be generic in its sizes: a shape may name dimensions (``y=("N",)``,
``K=("N", "2 * N")``) that the caller gives as ``constants`` when it parses, compiles or
translates it (``N`` then reads as a literal, and so does ``len`` of an argument whose shape
is known), or loop to ``len(x)`` and so follow the arrays it is given. It may also call
*external* functions (``externals``): functions of another statement, a model's
``mass_and_bias`` say, that each backend binds to its own form of them (the Python callable,
the numba kernel imported by name, the C function of the same prefix).

The Python path calls the functions interpreted (no numba import, no compilation), either
as they are (give them lists from ``.tolist()`` and zero-filled outputs) or in their flat
form (:func:`flat_form`): the same body with each output entry a local, returned as one
tuple, which is what hand-written scalar Python would do. The compiled path is a generated module
holding the same source under ``numba.njit`` (:func:`compiled`), and the FMU's C comes
from the same syntax tree. :func:`parse` rejects anything outside the subset, so what
runs in Python is what the other two backends compute.

For example:

>>> import math
>>> @equation(y=(2,))
... def rotate(x, angle, y):
...     c, s = math.cos(angle[0]), math.sin(angle[0])
...     y[0] = c * x[0] - s * x[1]
...     y[1] = s * x[0] + c * x[1]
>>> f = parse(rotate)
>>> f.outputs, f.inputs
(('y',), ('x', 'angle'))
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import functools
import importlib
import inspect
import math
import textwrap
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

from .errors import InvalidArgumentError

__all__ = ["ScalarFunction", "equation", "parse", "parse_all", "numba_source", "compiled", "compiled_name",
           "flat_form", "interpreted", "MATH_FUNCTIONS"]

#: ``math`` functions of the subset and their C names (C99 <math.h>).
MATH_FUNCTIONS = {
    "sin": "sin", "cos": "cos", "tan": "tan", "asin": "asin", "acos": "acos", "atan": "atan",
    "atan2": "atan2", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh", "exp": "exp", "log": "log",
    "sqrt": "sqrt", "hypot": "hypot", "fabs": "fabs", "pow": "pow", "floor": "floor", "ceil": "ceil",
    "copysign": "copysign",
}
#: Built-ins of the subset.
BUILTINS = ("abs", "min", "max", "float", "int", "len", "range")

#: The attribute :func:`equation` sets: ``(outputs, inputs)``, each ``{argument: shape}``.
_MARK = "__balsi_equation__"
_BINOPS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Pow)
_COMPARE = (ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq)


@dataclasses.dataclass(frozen=True)
class ScalarFunction:
    """One function of the subset, parsed and checked.

    Parameters
    ----------
    function : callable
        The Python function (what the Python path calls).
    tree : ast.FunctionDef
        Its syntax tree.
    shapes : dict
        ``{argument: shape}`` of the outputs and of the inputs declared with one, where
        every dimension is known (given as a constant where it is named).
    ranks : dict
        ``{argument: number of indices}`` of every array declared with a shape.
    outputs : tuple of str
        The arguments declared outputs, in order.
    inputs : tuple of str
        The other arguments.
    ints : frozenset of str
        Locals that hold integers (loop counters and what is computed from them).
    locals : tuple of str
        Every local scalar, in order of first assignment.
    returns : bool
        Whether the function returns a float.
    calls : tuple of str
        Names of the functions of the same equations it calls.
    """

    function: Callable[..., Any]
    tree: ast.FunctionDef
    shapes: dict[str, tuple[int, ...]]
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    ints: frozenset[str]
    locals: tuple[str, ...]
    returns: bool
    calls: tuple[str, ...]
    ranks: dict[str, int] = dataclasses.field(default_factory=dict)

    @property
    def name(self) -> str:
        """The function's name."""
        return self.tree.name

    @property
    def arguments(self) -> tuple[str, ...]:
        """All arguments, in order."""
        return tuple(a.arg for a in self.tree.args.args)


def _fail(fn: str, node: ast.AST | None, what: str) -> InvalidArgumentError:
    line = f" (line {getattr(node, 'lineno', '?')})" if node is not None else ""
    return InvalidArgumentError(f"equations {fn}{line}: {what}")


F = TypeVar("F", bound=Callable[..., Any])


def _dims(shape: Any, label: str) -> tuple[int | str, ...]:
    dims = (shape,) if isinstance(shape, (int, str)) else tuple(shape) if isinstance(shape, (tuple, list)) else None
    if dims is None or not 1 <= len(dims) <= 2 or any(not _dimension(d) for d in dims):
        raise InvalidArgumentError(f"{label}: expected a shape (n,) or (r, c) of positive ints or dimension "
                                   f"expressions such as 'N' or '2 * N', got {shape!r}")
    return dims


def _dimension(d: Any) -> bool:
    if isinstance(d, str):
        try:
            tree = ast.parse(d, mode="eval").body
        except SyntaxError:
            return False
        nodes = list(ast.walk(tree))
        return any(isinstance(n, ast.Name) for n in nodes) and all(
            isinstance(n, (ast.Name, ast.Load, ast.BinOp, ast.Add, ast.Sub, ast.Mult, ast.FloorDiv))
            or (isinstance(n, ast.Constant) and type(n.value) is int) for n in nodes)
    return not isinstance(d, bool) and isinstance(d, int) and d >= 1


def _resolve(d: int | str, values: dict[str, Any]) -> int | str:
    """A dimension's value from the constants, or the expression itself while one is missing."""
    if isinstance(d, int):
        return d
    names = {n.id for n in ast.walk(ast.parse(d, mode="eval")) if isinstance(n, ast.Name)}
    if not all(type(values.get(n)) is int for n in names):
        return d
    value = eval(compile(ast.parse(d, mode="eval"), "<dimension>", "eval"), {"__builtins__": {}},
                 {n: values[n] for n in names})  # checked by _dimension: names, ints and + - * //
    if not isinstance(value, int) or value < 0:  # 0: an empty input (no known parameters, say)
        raise InvalidArgumentError(f"dimension {d!r}: expected an int >= 0 with {values}, got {value!r}")
    return value


def equation(inputs: dict[str, Any] | None = None, **outputs: Any) -> Callable[[F], F]:
    """Declare a function's outputs (``name=shape``) and 2-D inputs; returns it unchanged.

    Parameters
    ----------
    inputs : dict, optional
        ``{argument: shape}`` of input arrays: 2-D ones need it; a 1-D one only where C
        must know its length (``len`` of it, with the dimension given as a constant).
    **outputs
        ``argument=shape`` of each output, ``(n,)`` or ``(rows, cols)``; a dimension may
        be the name (or an expression ``+ - * //`` of names) of a constant.

    Examples
    --------
    >>> @equation(b=(2,))
    ... def f(q, b):
    ...     b[0] = q[0]
    >>> f.__balsi_equation__
    ({'b': (2,)}, {})
    """
    outs = {k: _dims(v, f"equation output {k}") for k, v in outputs.items()}
    ins = {k: _dims(v, f"equation input {k}") for k, v in (inputs or {}).items()}

    def mark(fn: F) -> F:
        setattr(fn, _MARK, (outs, ins))
        return fn

    return mark


class _Checker(ast.NodeVisitor):
    """Walks a body, rejecting what the subset lacks; collects locals, ints and calls."""

    def __init__(self, fn: str, arrays: set[str], known: set[str]) -> None:
        self.fn, self.arrays, self.known = fn, arrays, known
        self.locals: list[str] = []
        self.loop_vars: set[str] = set()
        self.assigned: dict[str, list[ast.expr]] = {}
        self.calls: list[str] = []
        self.returns: bool | None = None

    def fail(self, node: ast.AST, what: str) -> InvalidArgumentError:
        return _fail(self.fn, node, what)

    # -- statements ------------------------------------------------------------------
    def body(self, stmts: Sequence[ast.stmt]) -> None:
        for s in stmts:
            self.stmt(s)

    def stmt(self, s: ast.stmt) -> None:
        if isinstance(s, ast.Assign):
            if len(s.targets) != 1:
                raise self.fail(s, "chained assignment a = b = ... is outside the subset")
            self.assign(s.targets[0], s.value, s)
        elif isinstance(s, ast.AugAssign):
            if not isinstance(s.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
                raise self.fail(s, "augmented assignment must be +=, -=, *= or /=")
            self.expr(s.value)
            self.target(s.target, s.value, augmented=True)
        elif isinstance(s, ast.For):
            self.loop(s)
        elif isinstance(s, ast.If):
            self.condition(s.test)
            self.body(s.body)
            self.body(s.orelse)
        elif isinstance(s, ast.Return):
            self.returned(s)
        elif isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant) and isinstance(s.value.value, str):
            pass  # a docstring
        elif isinstance(s, ast.Expr) and isinstance(s.value, ast.Call):
            self.expr(s.value)
        elif not isinstance(s, ast.Pass):
            raise self.fail(s, f"{type(s).__name__} statements are outside the subset")

    def assign(self, target: ast.expr, value: ast.expr, s: ast.stmt) -> None:
        if isinstance(target, ast.Tuple):
            if not isinstance(value, ast.Tuple) or len(value.elts) != len(target.elts):
                raise self.fail(s, "tuple assignment needs a tuple of the same length on the right")
            names = {t.id for t in target.elts if isinstance(t, ast.Name)}
            for v in value.elts:
                if names & {n.id for n in ast.walk(v) if isinstance(n, ast.Name)}:
                    raise self.fail(s, "a tuple assignment may not read the names it assigns (swap by hand)")
                self.expr(v)
            for t, v in zip(target.elts, value.elts, strict=True):
                self.target(t, v)
            return
        self.expr(value)
        self.target(target, value)

    def target(self, t: ast.expr, value: ast.expr, augmented: bool = False) -> None:
        if isinstance(t, ast.Name):
            if t.id in self.arrays or t.id in self.known or t.id in BUILTINS or t.id == "math":
                raise self.fail(t, f"cannot assign to {t.id!r} (an argument, function or built-in)")
            if augmented and t.id not in self.assigned:
                raise self.fail(t, f"{t.id!r} is updated before it is assigned")
            if t.id not in self.assigned:
                self.locals.append(t.id)
            self.assigned.setdefault(t.id, []).append(value if not augmented else ast.Constant(0.5))
        elif isinstance(t, ast.Subscript):
            self.subscript(t)
        else:
            raise self.fail(t, "assign to a name or an array entry")

    def loop(self, s: ast.For) -> None:
        it = s.iter
        if not (isinstance(s.target, ast.Name) and isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                and it.func.id == "range" and 1 <= len(it.args) <= 3 and not it.keywords and not s.orelse):
            raise self.fail(s, "loops must be 'for i in range(...)' without else")
        if len(it.args) == 3 and not (_int_constant(it.args[2]) not in (None, 0)):
            raise self.fail(s, "range's step must be a non-zero integer constant")
        for a in it.args:
            self.expr(a)
        name = s.target.id
        if name in self.assigned and name not in self.loop_vars:
            raise self.fail(s, f"loop variable {name!r} is also a float local")
        if name not in self.assigned:
            self.locals.append(name)
            self.assigned[name] = []
        self.loop_vars.add(name)
        self.body(s.body)

    def returned(self, s: ast.Return) -> None:
        has = s.value is not None
        if self.returns is not None and self.returns != has:
            raise self.fail(s, "return a value on every path or on none")
        self.returns = has
        if s.value is not None:
            if isinstance(s.value, ast.Tuple):
                raise self.fail(s, "return one float (write several results into an output array)")
            self.expr(s.value)

    # -- expressions -----------------------------------------------------------------
    def condition(self, e: ast.expr) -> None:
        if isinstance(e, ast.BoolOp):
            for v in e.values:
                self.condition(v)
        elif isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.Not):
            self.condition(e.operand)
        elif isinstance(e, ast.Compare):
            if len(e.ops) != 1 or not isinstance(e.ops[0], _COMPARE):
                raise self.fail(e, "conditions compare two values with <, <=, >, >=, == or !=")
            self.expr(e.left)
            self.expr(e.comparators[0])
        else:
            raise self.fail(e, "a condition must be a comparison (and/or/not of comparisons)")

    def expr(self, e: ast.expr) -> None:
        if isinstance(e, ast.Constant):
            if isinstance(e.value, bool) or not isinstance(e.value, (int, float)):
                raise self.fail(e, f"constant {e.value!r}: only int and float constants")
        elif isinstance(e, ast.Name):
            if e.id not in self.assigned and e.id not in self.arrays:
                raise self.fail(e, f"{e.id!r} is not an argument or a local assigned before")
            if e.id in self.arrays:
                raise self.fail(e, f"array {e.id!r} used whole: index it")
        elif isinstance(e, ast.BinOp):
            if not isinstance(e.op, _BINOPS):
                raise self.fail(e, f"operator {type(e.op).__name__} is outside the subset (+ - * / ** only)")
            self.expr(e.left)
            self.expr(e.right)
        elif isinstance(e, ast.UnaryOp):
            if not isinstance(e.op, (ast.USub, ast.UAdd)):
                raise self.fail(e, "unary operators are - and +")
            self.expr(e.operand)
        elif isinstance(e, ast.IfExp):
            self.condition(e.test)
            self.expr(e.body)
            self.expr(e.orelse)
        elif isinstance(e, ast.Subscript):
            self.subscript(e)
        elif isinstance(e, ast.Call):
            self.call(e)
        else:
            raise self.fail(e, f"{type(e).__name__} expressions are outside the subset")

    def subscript(self, e: ast.Subscript) -> None:
        if isinstance(e.value, ast.Tuple) and isinstance(e.ctx, ast.Load) and all(
                isinstance(x, ast.Constant) and type(x.value) is int for x in e.value.elts):
            pass  # a tuple of ints given as a constant (indices), read only
        elif not isinstance(e.value, ast.Name) or e.value.id not in self.arrays:
            raise self.fail(e, "only the array arguments (and constant tuples of ints, read) can be indexed")
        index = e.slice.elts if isinstance(e.slice, ast.Tuple) else [e.slice]
        for i in index:
            if isinstance(i, ast.Slice):
                raise self.fail(e, "slices are outside the subset: index single entries")
            c = _int_constant(i)
            if c is not None and c < 0:
                raise self.fail(e, "negative indices are outside the subset")
            self.expr(i)

    def call(self, e: ast.Call) -> None:
        if e.keywords:
            raise self.fail(e, "calls take positional arguments only")
        f = e.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "math":
            if f.attr not in MATH_FUNCTIONS:
                raise self.fail(e, f"math.{f.attr} is outside the subset (allowed: {', '.join(MATH_FUNCTIONS)})")
        elif isinstance(f, ast.Name) and f.id in ("abs", "float", "int") and len(e.args) == 1:
            pass
        elif isinstance(f, ast.Name) and f.id == "len":
            a = e.args[0] if len(e.args) == 1 else None
            if not (isinstance(a, ast.Name) and a.id in self.arrays):
                raise self.fail(e, "len takes one array argument")
            return
        elif isinstance(f, ast.Name) and f.id in ("min", "max") and len(e.args) == 2:
            pass
        elif isinstance(f, ast.Name) and f.id in self.known:
            self.calls.append(f.id)
            for a in e.args:  # arrays pass whole to another function of the equations
                if not (isinstance(a, ast.Name) and a.id in self.arrays):
                    self.expr(a)
            return
        else:
            raise self.fail(e, f"call of {ast.unparse(f)} is outside the subset")
        for a in e.args:
            self.expr(a)


def _int_constant(e: ast.expr) -> int | None:
    if isinstance(e, ast.Constant) and type(e.value) is int:
        return e.value
    if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub):
        c = _int_constant(e.operand)
        return None if c is None else -c
    return None


def is_int_expr(e: ast.expr, ints: set[str] | frozenset[str]) -> bool:
    """Whether ``e`` is integer arithmetic (constants, integer locals, ``len`` and ``int``
    with + - * //)."""
    if isinstance(e, ast.Constant):
        return type(e.value) is int
    if isinstance(e, ast.Name):
        return e.id in ints
    if isinstance(e, ast.UnaryOp):
        return is_int_expr(e.operand, ints)
    if isinstance(e, ast.BinOp) and isinstance(e.op, (ast.Add, ast.Sub, ast.Mult, ast.FloorDiv)):
        return is_int_expr(e.left, ints) and is_int_expr(e.right, ints)
    if isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in ("len", "int"):
        return True
    return isinstance(e, ast.Subscript) and isinstance(e.value, ast.Tuple)  # a constant tuple of ints


def _infer_ints(ck: _Checker) -> frozenset[str]:
    ints = {n for n in ck.locals if all(v is not None for v in ck.assigned[n])}
    while True:
        keep = {n for n in ints if n in ck.loop_vars or all(is_int_expr(v, ints) for v in ck.assigned[n])}
        if keep == ints:
            return frozenset(ints)
        ints = keep


class _Constants(ast.NodeTransformer):
    def __init__(self, values: dict[str, Any], lengths: dict[str, int]) -> None:
        self.values, self.lengths = values, lengths

    def visit_Name(self, node: ast.Name) -> ast.expr:
        if isinstance(node.ctx, ast.Load) and node.id in self.values:
            value = self.values[node.id]
            if isinstance(value, tuple):  # an empty one still types (its loops run 0 times)
                items: list[ast.expr] = [ast.Constant(x) for x in value or (0,)]
                return ast.copy_location(ast.Tuple(elts=items, ctx=ast.Load()), node)
            return ast.copy_location(ast.Constant(value), node)
        return node

    def visit_Call(self, node: ast.Call) -> ast.expr:
        f, args = node.func, node.args
        if isinstance(f, ast.Name) and f.id == "len" and len(args) == 1 and isinstance(args[0], ast.Name):
            name = args[0].id
            if name in self.lengths:
                return ast.copy_location(ast.Constant(self.lengths[name]), node)
            value = self.values.get(name)
            if isinstance(value, tuple):
                return ast.copy_location(ast.Constant(len(value)), node)
        return self.generic_visit(node)  # type: ignore[return-value]


def _constant_values(tree: ast.FunctionDef, namespace: dict[str, Any],
                     constants: Mapping[str, Any] | None) -> dict[str, Any]:
    bound = {a.arg for a in tree.args.args}
    bound |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
    merged = {**namespace, **(constants or {})}
    return {k: v for k, v in merged.items() if k not in bound and not k.startswith("__") and _is_constant(v)}


def _is_constant(v: Any) -> bool:
    """An int, a float or a tuple of ints (indices known when the code is written out)."""
    return type(v) in (int, float) or (type(v) is tuple and all(type(x) is int and x >= 0 for x in v))


def _inline_constants(tree: ast.FunctionDef, values: dict[str, Any], lengths: dict[str, int]) -> ast.FunctionDef:
    """Module-level numbers and the given constants become literals (numba and C then
    need no globals), and so does ``len`` of an argument whose shape is known."""
    new = copy.copy(tree)
    new.body = [_Constants(values, lengths).visit(s) for s in tree.body]
    return ast.fix_missing_locations(new)


def parse(function: Callable[..., Any], known: Sequence[str] = (),
          constants: Mapping[str, Any] | None = None) -> ScalarFunction:
    """Parse and check one function of the subset.

    Parameters
    ----------
    function : callable
        A module-level Python function.
    known : sequence of str
        Names of the other functions of the same equations (and of the externals), which
        it may call.
    constants : mapping, optional
        Values of the dimensions and constants it names (ints, floats, tuples of ints), over
        the module's own.

    Returns
    -------
    ScalarFunction

    Raises
    ------
    InvalidArgumentError
        If the function uses anything outside the subset (the message names the line).
    """
    name = getattr(function, "__name__", repr(function))
    try:
        source = textwrap.dedent(inspect.getsource(function))
    except (OSError, TypeError) as exc:
        raise InvalidArgumentError(
            f"equations {name}: expected a Python function with source, got {function!r}"
        ) from exc
    tree = ast.parse(source).body[0]
    if not isinstance(tree, ast.FunctionDef) or len(tree.decorator_list) > 1:
        raise _fail(name, tree, "expected a plain 'def' (decorated with @equation at most)")
    values = _constant_values(tree, getattr(function, "__globals__", {}), constants)
    outs, ins = getattr(function, _MARK, ({}, {}))
    declared = {k: tuple(_resolve(d, values) for d in v) for k, v in {**ins, **outs}.items()}
    shapes = {k: tuple(d for d in v if isinstance(d, int)) for k, v in declared.items()}
    shapes = {k: v for k, v in shapes.items() if len(v) == len(declared[k])}
    ranks = {k: len(v) for k, v in declared.items()}
    lengths = {k: v[0] for k, v in shapes.items() if len(v) == 1}
    tree = _inline_constants(tree, values, lengths)
    args = tree.args
    if args.vararg or args.kwarg or args.kwonlyargs or args.defaults or args.posonlyargs:
        raise _fail(name, tree, "arguments must be plain positional (no defaults, *args or keywords)")
    arrays = {a.arg for a in args.args}
    for k in list(outs) + list(ins):
        if k not in arrays:
            raise _fail(name, tree, f"@equation names {k!r}, which is not an argument")
    outputs = [a.arg for a in args.args if a.arg in outs]
    ck = _Checker(name, arrays, set(known) - {name})
    ck.body(tree.body)
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name):
            ndim = len(node.slice.elts) if isinstance(node.slice, ast.Tuple) else 1
            want = ranks.get(node.value.id, 1)
            if ndim != want:
                raise _fail(name, node, f"{node.value.id} is indexed with {ndim} indices; declare 2-D arrays' "
                                        "shapes with @equation")
        if (isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Store) and isinstance(node.value, ast.Name)
                and node.value.id not in outputs):
            raise _fail(name, node, f"{node.value.id} is written but not declared an output with @equation")
    inputs = tuple(a.arg for a in args.args if a.arg not in outputs)
    return ScalarFunction(
        function=function, tree=tree, shapes=shapes, ranks=ranks, outputs=tuple(outputs), inputs=inputs,
        ints=_infer_ints(ck), locals=tuple(ck.locals), returns=bool(ck.returns), calls=tuple(dict.fromkeys(ck.calls)),
    )


def parse_all(functions: Sequence[Callable[..., Any]], constants: Mapping[str, Any] | None = None,
              externals: Sequence[str] = ()) -> tuple[ScalarFunction, ...]:
    """Parse functions that may call each other; returned callees first.

    ``constants`` as for :func:`parse`; ``externals`` names functions they may call that
    are not among them (each backend binds them: see :func:`numba_source`,
    :func:`interpreted`, and the C prefix of :func:`~balsi.core.equations_c.c_source`).

    Examples
    --------
    >>> def half(x): return 0.5 * x[0]
    >>> @equation(y=(1,))
    ... def twice_half(x, y):
    ...     y[0] = 2.0 * half(x)
    >>> [f.name for f in parse_all([twice_half, half])]
    ['half', 'twice_half']
    """
    names = [getattr(f, "__name__", "") for f in functions]
    clash = sorted(set(names) & set(externals))
    if clash:
        raise InvalidArgumentError(f"externals: {clash} are also among the functions")
    parsed = {n: parse(f, [*names, *externals], constants) for n, f in zip(names, functions, strict=True)}
    ordered: list[ScalarFunction] = []
    visiting: set[str] = set()

    def visit(n: str) -> None:
        if any(f.name == n for f in ordered):
            return
        if n in visiting:
            raise InvalidArgumentError(f"equations {n}: functions call each other in a circle")
        visiting.add(n)
        for callee in parsed[n].calls:
            if callee not in externals:
                visit(callee)
        ordered.append(parsed[n])

    for n in names:
        visit(n)
    return tuple(ordered)


def _strip(tree: ast.FunctionDef) -> str:
    """The function's source without its decorator and annotations."""
    clean = copy.copy(tree)
    clean.args = ast.arguments(posonlyargs=[], args=[ast.arg(arg=a.arg) for a in tree.args.args], kwonlyargs=[],
                               kw_defaults=[], defaults=[])
    clean.decorator_list, clean.returns = [], None
    return ast.unparse(ast.fix_missing_locations(clean))


def numba_source(functions: Sequence[ScalarFunction], stem: str = "equations",
                 externals: dict[str, str] | None = None) -> str:
    """A module with every function under ``numba.njit`` and, per function with outputs,
    ``<name>_kernel``: the same with its outputs zeroed first (callers of compiled kernels
    pass scratch, the equations expect zeros). ``externals`` maps the name of each
    external function the equations call to the ``"module:function"`` numba function it
    is (imported under that name).

    Examples
    --------
    >>> @equation(y=(1,))
    ... def half(x, y):
    ...     y[0] = 0.5 * x[0]
    >>> print(numba_source(parse_all([half])).splitlines()[-3])
    def half_kernel(x, y):
    """
    out = [f'"""Generated by balsi.core.equations from {stem}: do not edit."""', "import math", "", "import numba", ""]
    for name, ref in sorted((externals or {}).items()):
        module, _, fn = ref.partition(":")
        if not module or not fn.isidentifier():
            raise InvalidArgumentError(f"externals[{name!r}]: expected 'module:function', got {ref!r}")
        out.append(f"from {module} import {fn} as {name}")
    for f in functions:
        out += ["", '@numba.njit(cache=True, inline="always")', _strip(f.tree), ""]
        if f.outputs:
            args = ", ".join(f.arguments)
            out += ["", '@numba.njit(cache=True, inline="always")', f"def {f.name}_kernel({args}):"]
            out += [f"    {o}[{', '.join([':'] * f.ranks[o])}] = 0.0" for o in f.outputs]
            out += [f"    {f.name}({args})", ""]
    return "\n".join(out)


def compiled(functions: Sequence[Callable[..., Any]], stem: str, constants: Mapping[str, Any] | None = None,
             externals: dict[str, str] | None = None) -> Any:
    """The numba-compiled module of ``functions`` (imports numba; compiles on first call).

    Parameters
    ----------
    functions : sequence of callable
        The equations (all the functions they call included, but the externals).
    stem : str
        A readable part of the generated module's name.
    constants : dict, optional
        Dimensions and constants, as for :func:`parse` (literals of the generated source).
    externals : dict, optional
        ``{name: "module:function"}`` of the numba functions the externals are.

    Returns
    -------
    module
        With each function (jitted) and ``<name>_kernel`` for those with outputs.
    """
    import sys

    from .kernels import require_numba

    require_numba()
    name = compiled_name(functions, stem, constants, externals)
    importlib.import_module(name)
    return sys.modules[name]


def compiled_name(functions: Sequence[Callable[..., Any]], stem: str, constants: Mapping[str, Any] | None = None,
                  externals: dict[str, str] | None = None) -> str:
    """The name of :func:`compiled`'s module, written but not imported (no numba, no compilation).

    A ``"name:function"`` reference to it resolves in any process
    (:func:`balsi.core.kernels.resolve`); the arguments are those of :func:`compiled`. Made
    once per process for the same functions, arguments and kernel cache folder: parsing and
    generating a module cost ~10 ms, which every new block paid (three times in each run of a
    sweep); new function objects (a reloaded module) or another folder make it anew.
    """
    from .kernels import kernel_cache_dir

    key = (tuple(functions), stem, _frozen(constants), _frozen(externals), str(kernel_cache_dir()))
    try:
        hash(key)
    except TypeError:  # constants that cannot be hashed (lists): made every time
        return _generated_name(functions, stem, constants, externals)
    return _cached_name(*key)


def _frozen(mapping: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...] | None:
    return None if mapping is None else tuple(sorted(mapping.items()))


@functools.lru_cache(maxsize=128)
def _cached_name(functions: tuple[Callable[..., Any], ...], stem: str, constants: tuple[tuple[str, Any], ...] | None,
                 externals: tuple[tuple[str, str], ...] | None, cache_dir: str) -> str:
    return _generated_name(functions, stem, None if constants is None else dict(constants),
                           None if externals is None else dict(externals))


def _generated_name(functions: Sequence[Callable[..., Any]], stem: str, constants: Mapping[str, Any] | None,
                    externals: dict[str, str] | None) -> str:
    from .kernels import kernel_module

    parsed = parse_all(functions, constants, tuple(externals or ()))
    return kernel_module(numba_source(parsed, stem, externals), stem, load=False)


def interpreted(functions: Sequence[Callable[..., Any]], constants: Mapping[str, Any] | None = None,
                externals: dict[str, Callable[..., Any]] | None = None) -> dict[str, Callable[..., Any]]:
    """The functions as plain Python with the constants inlined and the externals bound.

    What the Python path calls when the equations name dimensions or externals: the
    same checked syntax trees, executed by the interpreter (no numba).

    Parameters
    ----------
    functions : sequence of callable
        The equations (all the functions they call included, but the externals).
    constants : dict, optional
        As for :func:`parse`.
    externals : dict, optional
        ``{name: callable}``: the Python form of each external function.

    Returns
    -------
    dict
        ``{name: callable}``, same arguments as the originals.

    Examples
    --------
    >>> @equation(y=("N",))
    ... def scaled(x, y):
    ...     for i in range(N):
    ...         y[i] = twice(x[i])
    >>> y = [0.0, 0.0]
    >>> interpreted([scaled], {"N": 2}, {"twice": lambda v: 2.0 * v})["scaled"]([1.0, 3.0], y)
    >>> y
    [2.0, 6.0]
    """
    bound = dict(externals or {})
    parsed = parse_all(functions, constants, tuple(bound))
    namespace: dict[str, Any] = {"math": math, **bound}
    for f in parsed:
        module = ast.fix_missing_locations(ast.Module(body=[ast.parse(_strip(f.tree)).body[0]], type_ignores=[]))
        exec(compile(module, f"<equations {f.name}>", "exec"), namespace)  # our own checked syntax tree
    return {f.name: namespace[f.name] for f in parsed}


class _Flatten(ast.NodeTransformer):
    """Output entries with constant indices become locals ``_o_<name>_<i>_<j>``."""

    def __init__(self, outputs: tuple[str, ...]) -> None:
        self.outputs = outputs

    def visit_Subscript(self, node: ast.Subscript) -> ast.expr:
        if not (isinstance(node.value, ast.Name) and node.value.id in self.outputs):
            return self.generic_visit(node)  # type: ignore[return-value]
        index = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        consts = [_int_constant(i) for i in index]
        if any(c is None for c in consts):
            raise LookupError(node.value.id)  # a computed index: no flat form
        return ast.copy_location(ast.Name(id=_flat_name(node.value.id, consts), ctx=node.ctx), node)


def _flat_name(name: str, index: Sequence[int | None]) -> str:
    return "_o_" + name + "".join(f"_{i}" for i in index)


def flat_form(function: Callable[..., Any], known: Sequence[str] = ()) -> Callable[..., tuple[float, ...]] | None:
    """The function with its outputs as a returned tuple, or None when it has no flat form.

    ``flat(*inputs)`` returns every entry of every output, row-major, in argument order:
    what ``function(*inputs, *outputs)`` writes into zero-filled outputs. Functions that
    index an output with a computed index, pass one to another function or return a value
    have no flat form (call them as they are). ``known``: as for :func:`parse`.

    Examples
    --------
    >>> @equation(y=(2,))
    ... def double(x, y):
    ...     y[1] = 2.0 * x[0]
    >>> flat_form(double)([3.0])
    (0.0, 6.0)
    """
    f = parse(function, known)
    if not f.outputs or f.returns or f.calls:
        return None
    tree = copy.deepcopy(f.tree)
    try:
        body = [_Flatten(f.outputs).visit(s) for s in tree.body]
        names = [_flat_name(o, idx) for o in f.outputs for idx in _indices(f.shapes[o])]
    except LookupError:  # also a KeyError: an output whose dimensions were not given
        return None
    zeros = ast.parse("\n".join(f"{n} = 0.0" for n in names)).body
    ret = ast.parse("return (" + ", ".join(names) + ",)").body
    tree.body = zeros + body + ret
    tree.args = ast.arguments(posonlyargs=[], args=[ast.arg(arg=a) for a in f.inputs], kwonlyargs=[],
                              kw_defaults=[], defaults=[])
    tree.decorator_list, tree.returns = [], None
    module = ast.fix_missing_locations(ast.Module(body=[tree], type_ignores=[]))
    namespace: dict[str, Any] = {"math": math}
    exec(compile(module, f"<flat form of {f.name}>", "exec"), namespace)  # our own checked syntax tree
    flat: Callable[..., tuple[float, ...]] = namespace[f.name]
    return flat


def _indices(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    if len(shape) == 1:
        return [(i,) for i in range(shape[0])]
    return [(i, j) for i in range(shape[0]) for j in range(shape[1])]
