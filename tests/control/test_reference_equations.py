"""The reference generators' statement against closed forms it does not use.

``balsi.control.reference_equations`` is plain Python, so it is called here as it is. The
checks are independent of how it is written:

- the minimum-jerk move against the quintic that numpy solves from its six boundary
  conditions (r = r0, ṙ = r̈ = 0 at the start; r = r1, ṙ = r̈ = 0 at the end), and its
  rates against central differences of its positions;
- the sinusoid against the imaginary part of o + A e^{i(ωt + φ)} and of its derivatives
  (iω)^k A e^{i(ωt + φ)};
- the set-point against [q_des, 0, 0];

and the blocks' bad input against the typed errors.
"""

import numpy as np
import pytest

from balsi.control import MinimumJerkReference, SinusoidalReference
from balsi.control.reference_equations import minimum_jerk, set_point, sinusoid
from balsi.core import InvalidArgumentError

from support.model_cases import close


def _move(rng):
    n = int(rng.integers(1, 7))
    return n, rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n), float(rng.uniform(0.3, 3.0)), float(
        rng.uniform(-1.0, 2.0))


def _jerk(t, q0, q1, T, t0):
    y = [np.nan] * (3 * len(q0))
    minimum_jerk([t], q0.tolist(), q1.tolist(), [T], [t0], y)
    return np.array(y)


def _quintic(q0, q1, T):
    """The coefficients (ascending powers of t − t0) of each joint's quintic, from the boundary conditions."""
    rows = []
    for u in (0.0, T):
        rows.append([u**k for k in range(6)])
        rows.append([k * u ** (k - 1) if k >= 1 else 0.0 for k in range(6)])
        rows.append([k * (k - 1) * u ** (k - 2) if k >= 2 else 0.0 for k in range(6)])
    A = np.array(rows)
    return [np.polynomial.Polynomial(np.linalg.solve(A, [a, 0.0, 0.0, b, 0.0, 0.0])) for a, b in zip(q0, q1)]


@pytest.mark.parametrize("seed", range(5))
def test_minimum_jerk_is_the_quintic_of_its_boundary_conditions(seed):
    rng = np.random.default_rng(seed)
    n, q0, q1, T, t0 = _move(rng)
    polys = _quintic(q0, q1, T)
    for t in np.concatenate(([t0, t0 + T], rng.uniform(t0, t0 + T, 50))):
        y = _jerk(t, q0, q1, T, t0)
        want = [[p.deriv(k)(t - t0) for p in polys] for k in range(3)]
        close(y, np.concatenate(want), 1e-10)
    # at rest at both ends, on the end points (t0 + T − t0 may miss T by a rounding)
    np.testing.assert_array_equal(_jerk(t0, q0, q1, T, t0), np.concatenate((q0, np.zeros(2 * n))))
    close(_jerk(t0 + T, q0, q1, T, t0), np.concatenate((q1, np.zeros(2 * n))), 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_minimum_jerk_holds_its_ends_outside_the_move(seed):
    rng = np.random.default_rng(10 + seed)
    n, q0, q1, T, t0 = _move(rng)
    for t in rng.uniform(t0 - 5.0, t0, 10):
        np.testing.assert_array_equal(_jerk(t, q0, q1, T, t0), np.concatenate((q0, np.zeros(2 * n))))
    for t in rng.uniform(t0 + T, t0 + T + 5.0, 10):
        close(_jerk(t, q0, q1, T, t0), np.concatenate((q1, np.zeros(2 * n))), 1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_minimum_jerk_rates_are_central_differences_of_its_positions(seed):
    rng = np.random.default_rng(20 + seed)
    n, q0, q1, T, t0 = _move(rng)
    h = 1e-5 * T
    for t in rng.uniform(t0 + 10 * h, t0 + T - 10 * h, 30):
        lo, mid, hi = _jerk(t - h, q0, q1, T, t0), _jerk(t, q0, q1, T, t0), _jerk(t + h, q0, q1, T, t0)
        scale = np.abs(q1 - q0).max() + 1.0
        # truncation h² r'''/6 and h² r''''/6 with r''' ≤ 60 d / T³, r'''' ≤ 360 d / T⁴
        np.testing.assert_allclose((hi[:n] - lo[:n]) / (2 * h), mid[n : 2 * n], atol=1e-6 * scale / T**3)
        np.testing.assert_allclose((hi[n : 2 * n] - lo[n : 2 * n]) / (2 * h), mid[2 * n :], atol=1e-5 * scale / T**4)


@pytest.mark.parametrize("seed", range(5))
def test_sinusoid_is_the_imaginary_part_of_a_complex_exponential(seed):
    rng = np.random.default_rng(30 + seed)
    n = int(rng.integers(1, 7))
    A, w, phi, o = rng.uniform(-2.0, 2.0, n), rng.uniform(-5.0, 5.0, n), rng.uniform(-4.0, 4.0, n), rng.normal(size=n)
    for t in rng.uniform(-10.0, 10.0, 50):
        y = [np.nan] * (3 * n)
        sinusoid([t], A.tolist(), w.tolist(), phi.tolist(), o.tolist(), y)
        z = A * np.exp(1j * (w * t + phi))
        close(np.array(y), np.concatenate((o + z.imag, (1j * w * z).imag, ((1j * w) ** 2 * z).imag)), 1e-12)


def test_set_point_is_at_rest():
    q = np.random.default_rng(40).normal(size=5)
    y = [np.nan] * 15
    set_point(q.tolist(), y)
    np.testing.assert_array_equal(y, np.concatenate((q, np.zeros(10))))


@pytest.mark.parametrize(
    ("make", "what"),
    [
        (lambda: SinusoidalReference("a", 1.0), "amplitude"),
        (lambda: SinusoidalReference(1.0, [1.0, None]), "frequency"),
        (lambda: SinusoidalReference(1.0, 1.0, n_dof=True), "n_dof"),
        (lambda: SinusoidalReference(1.0, 1.0, n_dof=2.5), "n_dof"),
        (lambda: SinusoidalReference(1.0, 1.0, offset=[np.inf]), "offset"),
        (lambda: MinimumJerkReference([0.0], [1.0], 1.0, t_start="soon"), "t_start"),
        (lambda: MinimumJerkReference([0.0], [1.0], 1.0, t_start=np.nan), "t_start"),
    ],
)
def test_bad_reference_parameters_are_typed_errors_naming_them(make, what):
    with pytest.raises(InvalidArgumentError, match=what):
        make()
