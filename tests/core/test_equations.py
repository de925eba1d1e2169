"""balsi.core.equations: the scalar subset, its numba module and its C translation.

The C (gcc, through ctypes) and numba forms are checked against the Python functions they
are translated from; the linear solver written in the subset against numpy.linalg.solve,
and the generated derivatives against central differences of the Python function.
"""

import math
import sys

import numpy as np
import pytest

from balsi.core import InvalidArgumentError
from balsi.core.equations import compiled, equation, numba_source, parse, parse_all
from balsi.core.equations_c import c_source

from support.c_equations import CEquations

N = 4


@equation(inputs={"A0": (N, N)})
def residual(A0, r0, x):
    """|A0 x - r0|² (a helper returning a float, called with whole arrays)."""
    s = 0.0
    for i in range(N):
        e = -r0[i]
        for j in range(N):
            e += A0[i, j] * x[j]
        s += e * e
    return s


@equation(inputs={"A0": (N, N)}, A=(N, N), r=(N,), x=(N,), res=(1,))
def gauss_solve(A0, r0, A, r, x, res):
    """x = A0⁻¹ r0 by Gaussian elimination with partial pivoting (A, r: scratch)."""
    for i in range(N):
        r[i] = r0[i]
        for j in range(N):
            A[i, j] = A0[i, j]
    for k in range(N):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, N):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if p != k:
            for j in range(N):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
            t = r[k]
            r[k] = r[p]
            r[p] = t
        for i in range(k + 1, N):
            f = A[i, k] / A[k, k]
            for j in range(k + 1, N):
                A[i, j] -= f * A[k, j]
            r[i] -= f * r[k]
    for i in range(N - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, N):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]
    res[0] = residual(A0, r0, x)


def scalar_mix(x):
    """Branches, conditional expressions, integer division and powers, returning a float."""
    n = 3
    half = n / 2  # Python's / of ints is a float: 1.5
    s = 0.0
    for i in range(n):
        s += x[i] ** 2 * half - min(x[i], 0.25) + max(abs(x[i]), 0.5)
    if s > 10.0 and x[0] < 0.0:
        s = s - math.sqrt(s)
    elif not s > 1.0 or x[1] == 0.0:
        s = -s ** 3
    else:
        s = s * (2.0 if x[2] >= 0.0 else -0.5)
    return s + math.atan2(x[0], x[1]) + math.hypot(x[1], x[2]) + float(n) + x[0] ** 3.5 * 0.0


@equation(y=(3,))
def smooth(x, y):
    """Every derivative rule of the translator in straight-line code, a loop and a branch."""
    u = math.sin(x[0]) * math.cos(x[1]) + math.exp(0.3 * x[2]) / (1.0 + x[0] ** 2)
    v = math.sqrt(2.0 + x[1] ** 2) - math.atan2(x[2], 1.5 + x[0] ** 2) + math.hypot(x[0], x[2])
    w = math.log(3.0 + x[2] ** 2) * math.tanh(x[0]) + math.tan(0.2 * x[1]) + math.atan(x[2]) - abs(x[1])
    w *= math.cosh(0.1 * x[0]) + math.sinh(0.1 * x[1])
    w /= 2.0 + math.cos(x[2])
    y[0] = u
    for i in range(3):
        y[1] += v * x[i] ** 3 - (u if x[i] > 0.0 else -u)
    if v > 0.0:
        y[2] = w - u / v
    else:
        y[2] = w + u * v


@pytest.fixture(scope="module")
def c_forms(tmp_path_factory):
    return CEquations([gauss_solve, residual, scalar_mix, smooth], tmp_path_factory.mktemp("c"),
                      tangents=["smooth"])


def test_linear_solver_written_in_the_subset_matches_numpy_in_python_numba_and_c(c_forms):
    rng = np.random.default_rng(3)
    jit = compiled([gauss_solve, residual], "test_gauss").gauss_solve_kernel
    for _ in range(200):
        A0 = rng.normal(size=(N, N)) + 0.1 * np.eye(N)
        A0[0, 0] = 1e-3 * A0[0, 0]  # forces pivoting
        r0 = rng.normal(size=N)
        expected = np.linalg.solve(A0, r0)
        outs = {}
        for name in ("python", "numba", "c"):
            A, r, x, res = np.zeros((N, N)), np.zeros(N), np.zeros(N), np.zeros(1)
            if name == "python":
                gauss_solve(A0, r0, A, r, x, res)
            elif name == "numba":
                A[:], x[:] = np.nan, np.nan  # the kernel form zeroes its outputs first
                jit(A0, r0, A, r, x, res)
            else:
                c_forms("gauss_solve", A0, r0, A, r, x, res)
            outs[name] = x
            assert res[0] < 1e-20
        np.testing.assert_allclose(outs["python"], expected, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(outs["numba"], outs["python"], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(outs["c"], outs["python"], rtol=1e-13, atol=1e-13)


def test_branches_ints_and_returns_agree_between_python_numba_and_c(c_forms):
    rng = np.random.default_rng(4)
    jit = compiled([scalar_mix], "test_mix").scalar_mix
    for _ in range(500):
        x = rng.normal(0.0, 2.0, 3)
        x[1] = 0.0 if rng.uniform() < 0.1 else x[1]
        x[0] = abs(x[0])  # x ** 3.5 of a negative number is complex in Python
        want = scalar_mix(x.tolist())
        assert math.isclose(jit(x), want, rel_tol=1e-13, abs_tol=1e-13)
        assert math.isclose(c_forms("scalar_mix", x), want, rel_tol=1e-13, abs_tol=1e-13)


def test_generated_derivative_matches_central_differences_of_the_python_function(c_forms):
    rng = np.random.default_rng(5)
    for _ in range(100):
        x, dx = rng.normal(0.0, 1.0, 3), rng.normal(0.0, 1.0, 3)
        y, dy = np.zeros(3), np.zeros(3)
        c_forms("smooth_d", x, y, dx, dy)
        ref = np.zeros(3)
        smooth(x.tolist(), ref)
        np.testing.assert_allclose(y, ref, rtol=1e-13, atol=1e-13)
        h = 1e-5
        up, down = np.zeros(3), np.zeros(3)
        smooth((x + h * dx).tolist(), up)
        smooth((x - h * dx).tolist(), down)
        if np.abs(up - down).max() > 1e3 * h:  # a branch flipped between the two points
            continue
        np.testing.assert_allclose(dy, (up - down) / (2 * h), rtol=1e-6, atol=1e-7)


def test_numba_module_holds_the_same_source_and_zeroing_kernels():
    src = numba_source(parse_all([smooth]))
    assert "def smooth(x, y):" in src and "def smooth_kernel(x, y):" in src and "y[:] = 0.0" in src
    assert "@equation" not in src  # the decorator is for the Python path and the translator only


def test_c_of_the_equations_is_plain_c99():
    src = c_source(parse_all([smooth]), "demo_", tangents=["smooth"])
    assert "static inline void demo_smooth(const double *x, double *y)" in src
    assert "static inline void demo_smooth_d(const double *x, double *y, const double *d_x, double *d_y)" in src


def _bad(src):
    namespace = {"math": math, "equation": equation}
    module = type(sys)("bad_equations")
    module.__dict__.update(namespace)
    import linecache

    filename = f"<bad {abs(hash(src))}>"
    linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
    exec(compile(src, filename, "exec"), module.__dict__)
    return module.__dict__["f"]


@pytest.mark.parametrize(
    "src, message",
    [
        ("def f(x):\n    return x[0:2]\n", "slices"),
        ("def f(x):\n    return x[-1]\n", "negative indices"),
        ("def f(x):\n    while x[0] > 0:\n        pass\n", "While statements"),
        ("def f(x):\n    return np.cos(x[0])\n", "call of np.cos"),
        ("def f(x):\n    return math.gamma(x[0])\n", "math.gamma"),
        ("def f(x):\n    return x\n", "used whole"),
        ("def f(x):\n    return y\n", "'y' is not an argument"),
        ("def f(x):\n    x[0] = 1.0\n", "not declared an output"),
        ("def f(x):\n    return x[0], x[0]\n", "return one float"),
        ("def f(x):\n    a = b = x[0]\n    return a\n", "chained assignment"),
        ("def f(x):\n    if 0.0 < x[0] < 1.0:\n        return 1.0\n    return 0.0\n", "compare two values"),
        ("def f(x):\n    return x[0] % 2.0\n", "operator Mod"),
        ("def f(x):\n    for i in range(2):\n        pass\n    else:\n        pass\n", "without else"),
        ("def f(x):\n    a, b = x[0], a\n    return b\n", "may not read the names"),
        ("def f(x):\n    return 'a'\n", "only int and float constants"),
        ("def f(x, *y):\n    return x[0]\n", "plain positional"),
        ("@equation(z=(2,))\ndef f(x):\n    return x[0]\n", "names 'z', which is not an argument"),
        ("def f(x):\n    return x[0, 1]\n", "indexed with 2 indices"),
        ("def f(x):\n    a += 1.0\n    return a\n", "updated before it is assigned"),
    ],
)
def test_outside_the_subset_is_an_error_naming_the_line(src, message):
    with pytest.raises(InvalidArgumentError, match=message) as err:
        parse(_bad(src))
    assert "equations f" in str(err.value)


@pytest.mark.parametrize("shape", [(0,), (2, 2, 2), "3", (True,), 1.5])
def test_equation_rejects_bad_shapes(shape):
    with pytest.raises(InvalidArgumentError, match="equation output y: expected a shape"):
        equation(y=shape)


def test_equation_rejects_a_bad_input_shape_and_c_rejects_bad_prefixes_and_tangents():
    with pytest.raises(InvalidArgumentError, match="equation input A: expected a shape"):
        equation(inputs={"A": ("N + ",)})
    with pytest.raises(InvalidArgumentError, match="prefix must be a C identifier"):
        c_source(parse_all([smooth]), "1x")
    with pytest.raises(InvalidArgumentError, match="tangents: 'nope'"):
        c_source(parse_all([smooth]), "x_", tangents=["nope"])


def test_derivative_of_a_function_with_calls_is_refused():
    with pytest.raises(InvalidArgumentError, match="no derivative of residual"):
        c_source(parse_all([gauss_solve, residual]), "x_", tangents=["gauss_solve"])
    with pytest.raises(InvalidArgumentError, match="without calls or return values"):
        c_source(parse_all([residual]), "x_", tangents=["residual"])


def test_functions_calling_each_other_in_a_circle_are_refused():
    f = _bad("def f(x):\n    return g(x)\n")
    g = _bad("def f(x):\n    return f(x)\n")
    g.__name__ = "g"
    with pytest.raises(InvalidArgumentError, match="circle"):
        parse_all([f, g])


def test_flat_form_returns_what_the_function_writes_and_exists_only_for_constant_indices():
    from balsi.core.equations import flat_form
    from balsi.models import two_link_equations as eq

    rng = np.random.default_rng(6)
    flat = flat_form(eq.momentum_equation)
    for _ in range(100):
        q, qd, tau = (rng.normal(size=2).tolist() for _ in range(3))
        W = np.zeros((4, 8))
        eq.momentum_equation(q, qd, tau, [-1.0], W)
        assert flat(q, qd, tau, [-1.0]) == tuple(W.ravel().tolist())  # the same operations: bit for bit
    assert flat_form(gauss_solve, ['residual']) is None  # computed indices and a call
    assert flat_form(scalar_mix) is None  # returns a value, no outputs
