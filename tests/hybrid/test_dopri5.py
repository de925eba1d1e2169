"""DOPRI5 in compiled code against SciPy's RK45, step by step; its dense output and root location."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import RK45
from scipy.integrate._ivp import rk as scipy_rk
from scipy.integrate._ivp.rk import RkDenseOutput
from scipy.linalg import expm

from balsi.core.errors import InvalidArgumentError
from balsi.hybrid.compiled import dopri5
from balsi.hybrid.compiled.dopri5 import TOO_SMALL, dopri5_source, standalone_module

#: Round-off in the error estimate (a sum of nearly cancelling stages) is amplified by the
#: cancellation: the two implementations add in different orders (SciPy through BLAS), so
#: from the first step on their proposed step sizes differ by 1e-11 relative, on a sensitive
#: step of Van der Pol at rtol 1e-3 by 1.3e-8 (measured). A changed controller moves them by
#: percent.
H_RTOL = 1e-7
#: States may differ by this fraction of the run's rtol.
Y_FRACTION = 1e-3

VAN_DER_POL = "F[0] = Y[1]\nF[1] = ud[0] * (1.0 - Y[0] * Y[0]) * Y[1] - Y[0]"
LINEAR = "F[0] = Y[1]\nF[1] = -ud[0] * Y[0] - ud[1] * Y[1]"
#: 17 pendula on a ring, coupled by springs, and one integrator of the first angle: 35 states.
CHAIN = """
for i in range(17):
    j = (i + 1) % 17
    k = (i + 16) % 17
    F[i] = Y[17 + i]
    F[17 + i] = -ud[0] * np.sin(Y[i]) + ud[1] * (Y[j] - 2.0 * Y[i] + Y[k]) - ud[2] * Y[17 + i]
F[34] = Y[0]
"""


def vdp(t, y, mu=5.0):  # type: ignore[no-untyped-def]
    return np.array([y[1], mu * (1.0 - y[0] ** 2) * y[1] - y[0]])


def chain(t, y, p=(2.0, 0.7, 0.05)):  # type: ignore[no-untyped-def]
    q, v = y[:17], y[17:34]
    return np.concatenate([v, -p[0] * np.sin(q) + p[1] * (np.roll(q, -1) - 2 * q + np.roll(q, 1)) - p[2] * v, q[:1]])


def ours(mod, y0, t_end, ud, rtol, atol, guard_dirs=(0,), max_steps=200_000):  # type: ignore[no-untyped-def]
    n = y0.size
    steps = np.zeros((max_steps, 4))
    ys = np.zeros((max_steps, 2, n))
    ks = np.zeros((max_steps, 7, n))
    roots = np.zeros(len(guard_dirs), dtype=np.int64)
    counts = np.zeros(1, dtype=np.int64)
    m, status, t_root = mod.run(0.0, y0, t_end, rtol, np.full(n, atol), np.inf, 0.0, ud,
                                np.array(guard_dirs, dtype=np.int64), steps, ys, ks, roots, counts)
    return steps[:m], ys[:m], ks[:m], status, t_root, roots, int(counts[0])


def scipys(fun, y0, t_end, rtol, atol):  # type: ignore[no-untyped-def]
    solver = RK45(fun, 0.0, y0, t_end, rtol=rtol, atol=atol)
    rows, ys, dense = [], [], []
    while solver.status == "running":
        solver.step()
        if solver.status == "failed":
            break
        rows.append((solver.t_old, solver.t, solver.h_abs))
        ys.append(solver.y.copy())
        dense.append(solver.dense_output())
    return np.array(rows), np.array(ys), dense, solver


@pytest.fixture(scope="module")
def vdp_module():  # type: ignore[no-untyped-def]
    return standalone_module(VAN_DER_POL, 2)


def assert_same_steps(mine, theirs, rtol):  # type: ignore[no-untyped-def]
    steps, ys = mine
    rows, dense = theirs
    assert steps.shape[0] == rows.shape[0]
    np.testing.assert_allclose(steps[:, 0], rows[:, 0], rtol=H_RTOL, atol=1e-14)  # t_old
    np.testing.assert_allclose(steps[:, 1], rows[:, 1], rtol=H_RTOL, atol=1e-14)  # t
    np.testing.assert_allclose(steps[:, 2], rows[:, 2], rtol=H_RTOL)              # next h_abs
    # the states at our step ends, against SciPy's solution there (its step ends differ by round-off)
    y_ref = np.array([sol(t) for sol, t in zip(dense, steps[:, 1])])
    np.testing.assert_allclose(ys[:, 1], y_ref, rtol=0, atol=Y_FRACTION * rtol * max(1.0, np.abs(y_ref).max()))


def test_the_tableau_and_controller_are_scipys():
    np.testing.assert_array_equal(dopri5.C, RK45.C)
    a = np.zeros((6, 5))
    for s, row in enumerate(dopri5.A):
        a[s, : len(row)] = row
    np.testing.assert_array_equal(a, RK45.A)
    np.testing.assert_array_equal(dopri5.B, RK45.B)
    np.testing.assert_array_equal(dopri5.E, RK45.E)
    np.testing.assert_array_equal(dopri5.P, RK45.P)
    assert (dopri5.SAFETY, dopri5.MIN_FACTOR, dopri5.MAX_FACTOR) == (
        scipy_rk.SAFETY, scipy_rk.MIN_FACTOR, scipy_rk.MAX_FACTOR)
    assert dopri5.ERROR_EXPONENT == -1 / (RK45.error_estimator_order + 1)


@pytest.mark.parametrize("rtol, atol", [(1e-3, 1e-6), (1e-6, 1e-9), (1e-9, 1e-12)])
def test_van_der_pol_steps_agree_with_scipy(vdp_module, rtol, atol):  # type: ignore[no-untyped-def]
    y0 = np.array([2.0, 0.0])
    steps, ys, _, status, _, _, n_rhs = ours(vdp_module, y0, 20.0, np.array([5.0]), rtol, atol)
    rows, _, dense, solver = scipys(vdp, y0, 20.0, rtol, atol)
    assert status == 0
    assert rows.shape[0] > 50  # a run with many accepted and rejected steps
    assert_same_steps((steps, ys), (rows, dense), rtol)
    assert n_rhs == solver.nfev  # the same first step, rejections and FSAL reuse


def test_linear_system_against_its_exact_solution_and_scipy():
    k, c = 4.0, 0.3
    mod = standalone_module(LINEAR, 2)
    y0 = np.array([1.0, -0.5])
    steps, ys, _, status, _, _, _ = ours(mod, y0, 10.0, np.array([k, c]), 1e-10, 1e-12)
    rows, _, dense, _ = scipys(lambda t, y: np.array([y[1], -k * y[0] - c * y[1]]), y0, 10.0, 1e-10, 1e-12)
    assert status == 0
    assert_same_steps((steps, ys), (rows, dense), 1e-10)
    a = np.array([[0.0, 1.0], [-k, -c]])
    exact = np.array([expm(a * t) @ y0 for t in steps[:, 1]])
    np.testing.assert_allclose(ys[:, 1], exact, rtol=0, atol=1e-8)


def test_a_35_state_system_steps_agree_with_scipy():
    mod = standalone_module(CHAIN, 35)
    y0 = np.concatenate([0.3 * np.sin(np.arange(17.0)), np.zeros(17), [0.0]])
    steps, ys, _, status, _, _, _ = ours(mod, y0, 5.0, np.array([2.0, 0.7, 0.05]), 1e-8, 1e-10)
    rows, _, dense, _ = scipys(chain, y0, 5.0, 1e-8, 1e-10)
    assert status == 0
    assert_same_steps((steps, ys), (rows, dense), 1e-8)


def test_dense_output_is_scipys_inside_steps(vdp_module):  # type: ignore[no-untyped-def]
    y0 = np.array([2.0, 0.0])
    steps, ys, ks, _, _, _, _ = ours(vdp_module, y0, 20.0, np.array([5.0]), 1e-6, 1e-9)
    rows, _, dense, _ = scipys(vdp, y0, 20.0, 1e-6, 1e-9)
    out = np.empty(2)
    for m in range(0, steps.shape[0], 7):
        t_old, t_new = steps[m, 0], steps[m, 1]
        own = RkDenseOutput(t_old, t_new, ys[m, 0], ks[m].T.dot(RK45.P))  # SciPy's formula, our stages
        for x in (0.1, 0.37, 0.5, 0.81, 1.0):
            tq = t_old + x * (t_new - t_old)
            tq_ref = rows[m, 0] + x * (rows[m, 1] - rows[m, 0])
            vdp_module.dense(tq, steps[m], ys[m, 0], ks[m], out)
            np.testing.assert_allclose(out, own(tq), rtol=1e-13, atol=1e-14)
            np.testing.assert_allclose(out, dense[m](tq_ref), rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("direction, expected", [(0, math.pi / 2), (-1, math.pi / 2), (1, 1.5 * math.pi)])
def test_root_location_finds_the_analytic_crossing_in_its_direction(direction, expected):  # type: ignore[no-untyped-def]
    mod = standalone_module("F[0] = Y[1]\nF[1] = -Y[0]", 2, "G[0] = Y[0]", 1)  # x = cos t
    steps, ys, ks, status, t_root, roots, _ = ours(mod, np.array([1.0, 0.0]), 10.0, np.zeros(1), 1e-10, 1e-12,
                                                   guard_dirs=(direction,))
    assert status == 1
    assert t_root == pytest.approx(expected, abs=1e-9)
    assert steps[-1, 0] < t_root <= steps[-1, 1]  # inside the last step
    assert roots[0] == (1 if expected > math.pi else -1)
    # the right end of the bracket: on the crossing side there, armed a few ulps before
    s = float(roots[0])
    out = np.empty(2)
    mod.dense(t_root, steps[-1], ys[-1, 0], ks[-1], out)
    assert s * out[0] >= 0.0
    mod.dense(t_root - 4 * np.finfo(float).eps * t_root, steps[-1], ys[-1, 0], ks[-1], out)
    assert s * out[0] < 0.0


def test_simultaneous_crossings_are_one_instant_at_the_latest():
    # two guards crossing 1e-13 s apart (within the simultaneity tolerance) and one later
    mod = standalone_module("F[0] = 1.0", 1, "G[0] = Y[0] - 0.5\nG[1] = Y[0] - 0.5 - 1e-13\nG[2] = Y[0] - 0.6", 3)
    steps = np.zeros((100, 4))
    ys, ks = np.zeros((100, 2, 1)), np.zeros((100, 7, 1))
    roots, counts = np.zeros(3, dtype=np.int64), np.zeros(1, dtype=np.int64)
    m, status, t_root = mod.run(0.0, np.zeros(1), 1.0, 1e-6, np.full(1, 1e-9), 1.0, 1.0, np.zeros(1),
                                np.ones(3, dtype=np.int64), steps, ys, ks, roots, counts)
    assert status == 1
    assert list(roots) == [1, 1, 0]
    assert t_root == pytest.approx(0.5 + 1e-13, abs=1e-15)


def test_a_changed_safety_factor_no_longer_agrees_with_scipy():
    mod = standalone_module(VAN_DER_POL, 2, safety=0.8)
    y0 = np.array([2.0, 0.0])
    steps, ys, _, _, _, _, _ = ours(mod, y0, 20.0, np.array([5.0]), 1e-6, 1e-9)
    rows, _, dense, _ = scipys(vdp, y0, 20.0, 1e-6, 1e-9)
    with pytest.raises(AssertionError):
        assert_same_steps((steps, ys), (rows, dense), 1e-6)


def test_a_step_too_small_fails_where_scipy_fails():
    mod = standalone_module("F[0] = Y[0] * Y[0]", 1)  # blows up at t = 1
    y0 = np.array([1.0])
    steps, _, _, status, t_stop, _, _ = ours(mod, y0, 2.0, np.zeros(1), 1e-6, 1e-9)
    rows, _, _, solver = scipys(lambda t, y: y * y, y0, 2.0, 1e-6, 1e-9)
    assert status == TOO_SMALL and solver.status == "failed"
    assert t_stop == pytest.approx(solver.t, rel=1e-9)
    assert steps.shape[0] == rows.shape[0]


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(InvalidArgumentError, match="n: expected"):
        standalone_module("F[0] = 0.0", 0)
    with pytest.raises(InvalidArgumentError, match="n_guards: expected"):
        standalone_module("F[0] = 0.0", 1, n_guards=-1)
    with pytest.raises(InvalidArgumentError, match="safety: expected"):
        dopri5_source(safety=1.5)
