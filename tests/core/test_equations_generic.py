"""Equations generic in their sizes and calling externals: dimensions, len, int, // and bound callees.

One function is run interpreted, under numba and as C (gcc through ctypes), for sizes
given as constants and for sizes read with ``len``; each must agree with numpy's product
and cumulative sums. The error paths name the argument and what was expected.
"""

import ast
import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from balsi.core import InvalidArgumentError
from balsi.core.equations import compiled, equation, interpreted, parse, parse_all
from balsi.core.equations_c import c_source

K: int  # a dimension the tests give
PICK: tuple[int, ...]  # indices the tests give


@equation(inputs={"A": ("K", "2 * K"), "x": ("2 * K",)}, y=("K",))
def matvec(A, x, y):
    """y = A x, rows and columns from the dimensions."""
    for i in range(K):  # noqa: F821 - given as a constant
        s = 0.0
        for j in range(len(x)):
            s += A[i, j] * x[j]
        y[i] = s


@equation(inputs={"index": ("K",)}, y=("K",))
def gather_and_scale(x, index, y):
    """y_i = scale(x[index_i]) with float indices turned into ints, and a floor division."""
    for i in range(len(index)):
        k = int(index[i])
        y[i] = scale(x[k], (k + 1) // 2)  # noqa: F821 - an external


@equation(y=("K",))
def picked(x, y):
    """y_i = x[PICK[i]] with PICK a tuple constant: literals in numba and C."""
    for i in range(len(PICK)):  # noqa: F821 - given as a constant
        y[i] = x[PICK[i]]  # noqa: F821


def test_tuple_constants_are_literal_indices_in_python_numba_and_c(tmp_path):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    x = np.arange(10.0) ** 2
    dims = {"K": 3, "PICK": (7, 0, 4)}
    f = parse(picked, constants=dims)
    assert "(7, 0, 4)[i]" in ast.unparse(f.tree) and "range(3)" in ast.unparse(f.tree)
    y = [0.0] * 3
    interpreted([picked], dims)["picked"](x.tolist(), y)
    yn = np.zeros(3)
    compiled([picked], "tuple_test", constants=dims).picked(x, yn)
    source = c_source(parse_all([picked], dims), "tc_")
    assert "((const int[]){7, 0, 4})[i]" in source
    (tmp_path / "t.c").write_text(source + "void run(const double *x, double *y) { tc_picked(x, y); }\n")
    lib = tmp_path / "libt.so"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-Wpedantic", "-fPIC", "-shared",
                    str(tmp_path / "t.c"), "-o", str(lib)], check=True, capture_output=True, text=True)
    run = ctypes.CDLL(str(lib)).run
    run.argtypes = [np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")] * 2
    yc = np.zeros(3)
    run(x, yc)
    for out in (y, yn, yc):
        np.testing.assert_array_equal(out, [49.0, 0.0, 16.0])
    # an empty tuple: its loops run no times in every backend
    empty = {"K": 1, "PICK": ()}
    y = [5.0]
    interpreted([picked], empty)["picked"](x.tolist(), y)
    compiled([picked], "tuple_test_empty", constants=empty).picked(x, yn)
    assert y == [5.0] and "range(0)" in ast.unparse(parse(picked, constants=empty).tree)


def _external_scale_c():
    return "static inline double ext_scale(double v, int m) { return v * (double)m; }\n"


def test_dimensions_len_and_int_agree_in_python_numba_and_c(tmp_path):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    rng = np.random.default_rng(3)
    k = 3
    A, x = rng.normal(size=(k, 2 * k)), rng.normal(size=2 * k)
    index = np.array([5.0, 0.0, 3.0])
    expected_y = A @ x
    expected_g = np.array([x[5] * 3, x[0] * 0, x[3] * 2])
    # Python, interpreted: sizes from len and from the constants
    py = interpreted([matvec, gather_and_scale], {"K": k}, {"scale": lambda v, m: v * m})
    y, g = [0.0] * k, [0.0] * k
    py["matvec"](A, x.tolist(), y)
    py["gather_and_scale"](x.tolist(), index.tolist(), g)
    np.testing.assert_allclose(y, expected_y, rtol=1e-14)
    np.testing.assert_allclose(g, expected_g, rtol=1e-14)
    # with the dimensions given, len(x) is the literal 6 (x's shape is known)
    assert "range(6)" in ast.unparse(parse(matvec, constants={"K": k}).tree)
    mod = compiled([matvec], "generic_test", constants={"K": k})
    yn = np.zeros(k)
    mod.matvec(A, x, yn)
    np.testing.assert_allclose(yn, expected_y, rtol=1e-14)
    # C: scale is bound by the prefix
    source = _external_scale_c() + c_source(parse_all([matvec, gather_and_scale], {"K": k}, ("scale",)), "ext_")
    source += ("void run(const double *A, const double *x, const double *index, double *y, double *g) "
               "{ ext_matvec(A, x, y); ext_gather_and_scale(x, index, g); }\n")
    (tmp_path / "g.c").write_text(source)
    lib = tmp_path / "libg.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared", str(tmp_path / "g.c"),
                    "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
    run = ctypes.CDLL(str(lib)).run
    arr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    run.argtypes = [arr] * 5
    yc, gc = np.zeros(k), np.zeros(k)
    run(np.ascontiguousarray(A), x, np.zeros(3) + index, yc, gc)
    np.testing.assert_allclose(yc, expected_y, rtol=1e-14)
    np.testing.assert_allclose(gc, expected_g, rtol=1e-14)


def test_c_needs_the_dimensions_and_floor_division_needs_integers():
    with pytest.raises(InvalidArgumentError, match="'K' is not an argument or a local"):
        parse(matvec)  # K not given
    with pytest.raises(InvalidArgumentError, match="C needs the size of index"):
        c_source(parse_all([gather_and_scale], externals=("scale",)), "x_")  # len(index) with K not given

    def halves(x):
        return x[0] // 2.0

    with pytest.raises(InvalidArgumentError, match="// is for integers"):
        c_source(parse_all([halves]), "x_")


def test_bad_dimensions_and_externals_are_refused():
    with pytest.raises(InvalidArgumentError, match="equation output y: expected a shape"):
        equation(y=("K +",))
    with pytest.raises(InvalidArgumentError, match="equation output y: expected a shape"):
        equation(y=("3",))  # a dimension expression names a constant
    with pytest.raises(InvalidArgumentError, match="dimension 'K - 5': expected an int >= 0"):
        parse(_minus_five, constants={"K": 3})
    with pytest.raises(InvalidArgumentError, match=r"externals: \['matvec'\] are also among the functions"):
        parse_all([matvec], {"K": 2}, ("matvec",))
    with pytest.raises(InvalidArgumentError, match="len takes one array argument"):
        parse(_len_of_a_number)
    with pytest.raises(InvalidArgumentError, match=r"picked \(line 4\): len takes one array argument"):
        parse(picked, constants={"K": 2, "PICK": (1, -1)})  # a negative index: no tuple constant, PICK unknown


@equation(y=("K - 5",))
def _minus_five(x, y):
    y[0] = x[0]


def _len_of_a_number(x):
    n = len(x[0])
    return float(n)
