"""Z and G from the running moments against brute-force double quadrature of (17)–(18)."""


import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import balsi
from balsi.core import HybridIOSystem
from balsi.identify import BaLSIIdentifier, MomentumRegression, RunningMoments, StateSpaceRegression

from support.quadrature import cumulative, double_integrals, gauss_grid
from support.trajectories import StoredTrajectory


def relative_error(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def moments_by_identifier(replay, regression, theta, unknown, horizon):
    """Run the identifier (periodic events only, so the moments recentre every T) on a replay."""
    ident = BaLSIIdentifier(regression, theta, unknown=unknown, trigger=False, period=5.0)
    loop = ct.interconnect([replay, ident], inputs=[], outputs=[ident.output_labels[0]], check_unused=False)
    res = balsi.simulate(loop, None, horizon, t_eval=[0.0, horizon])
    return ident.gram(res.x[:, -1], horizon)


@pytest.fixture(scope="module")
def arm_500s():
    return StoredTrajectory(500.0, "setpoint")


@pytest.mark.parametrize("unknown", [["a1", "a2", "a3", "a4"], ["a1", "a2", "a3", "a4", "b1", "b2c", "b2s"]])
@pytest.mark.slow
def test_arm_moments_equal_double_quadrature_over_500s(arm_500s, unknown):
    tr, arm = arm_500s, arm_500s.arm
    names = arm.parameter_names
    unk = [names.index(n) for n in unknown]
    known = [i for i in range(7) if i not in unk]
    theta = arm.base_parameters()
    G, Z = moments_by_identifier(tr.replay_block(), MomentumRegression(arm), theta, unknown, tr.horizon)

    # Brute force: Φ = Y_M − ∫Y_CG and P = ∫(τ + Y_CG,known θ_known) on a fine grid, then
    # the double integrals summed over every pair of nodes.
    edges = np.unique(np.r_[np.arange(0.0, 40.0, 0.5), np.linspace(40.0, tr.horizon, 48)])
    nodes, weights = gauss_grid(edges, 10)

    def ycg(t):
        s = tr.signals(t)
        return arm.momentum_rate_regressor(s[:2], s[2:4])

    def torque_rhs(t):
        s = tr.signals(t)
        return s[4:6] + ycg(t)[:, known] @ theta[known]

    int_ycg = cumulative(lambda t: ycg(t)[:, unk], edges, nodes, 10)
    P = cumulative(torque_rhs, edges, nodes, 10)
    YM = np.array([arm.momentum_regressor(*np.split(tr.signals(t)[:4], 2))[:, unk] for t in nodes])
    G_ref, Z_ref = double_integrals(YM - int_ycg, P, weights)
    assert relative_error(G, G_ref) <= 1e-6
    assert relative_error(Z, Z_ref) <= 1e-6
    # G has full rank here, and the data determine θ: Z = G θ.
    np.testing.assert_allclose(np.linalg.solve(G_ref, Z_ref), theta[unk], rtol=1e-6, atol=1e-8)


@pytest.mark.slow
def test_arm_moments_under_persistent_motion():
    tr = StoredTrajectory(100.0, "sine")
    arm = tr.arm
    theta = arm.base_parameters()
    G, Z = moments_by_identifier(tr.replay_block(), MomentumRegression(arm), theta, None, tr.horizon)
    edges = np.arange(0.0, tr.horizon + 1e-9, 0.5)
    nodes, weights = gauss_grid(edges, 10)

    def ycg(t):
        s = tr.signals(t)
        return arm.momentum_rate_regressor(s[:2], s[2:4])

    Phi = np.array([arm.momentum_regressor(*np.split(tr.signals(t)[:4], 2)) for t in nodes])
    Phi = Phi - cumulative(ycg, edges, nodes, 10)
    P = cumulative(lambda t: tr.signals(t)[4:6], edges, nodes, 10)
    G_ref, Z_ref = double_integrals(Phi, P, weights)
    assert relative_error(G, G_ref) <= 1e-6
    assert relative_error(Z, Z_ref) <= 1e-6


class Thermal:
    """ẋ = −a (x − 300) + b u with u = 1 + ½ sin(ωt), x(0) = 300: a state far from zero."""

    a, b, ambient, w = 0.5, 0.02, 300.0, 0.3

    def __init__(self):
        a, w = self.a, self.w
        self.gain, self.den = self.b / a, a * a + w * w
        self.c = -(self.gain - 0.5 * self.b * w / self.den)

    def x(self, t):
        a, w, b = self.a, self.w, self.b
        return (self.ambient + self.gain + 0.5 * b * (a * np.sin(w * t) - w * np.cos(w * t)) / self.den
                + self.c * np.exp(-a * t))

    def u(self, t):
        return 1.0 + 0.5 * np.sin(self.w * t)

    def int_deviation(self, t):  # ∫_0^t (x − 300), analytically
        a, w, b = self.a, self.w, self.b
        return (self.gain * t + 0.5 * b * (a * (1 - np.cos(w * t)) / w - np.sin(w * t)) / self.den
                + self.c * (1 - np.exp(-a * t)) / a)

    def int_u(self, t):
        return t + 0.5 * (1 - np.cos(self.w * t)) / self.w


@pytest.mark.slow
def test_offset_state_moments_over_500s_where_the_naive_formula_loses_digits():
    """A state near 300 (a temperature in K): P(t) = x(t) barely moves around a large value."""
    sysm, H = Thermal(), 500.0
    reg = StateSpaceRegression(
        lambda t, x, u: np.zeros(1), lambda t, x, u: np.array([[-(x[0] - sysm.ambient), u[0]]]),
        ["x"], ["u"], ["a", "b"],
    )
    replay = HybridIOSystem(None, lambda t, x, u, p: np.array([sysm.x(t), sysm.u(t)]), inputs=[], outputs=["x", "u"],
                            name="replay", feedthrough=False)
    G, Z = moments_by_identifier(replay, reg, [1.0, 1.0], None, H)
    nodes, weights = gauss_grid(np.arange(0.0, H + 1e-9, 2.0), 16)
    Phi = np.stack([-sysm.int_deviation(nodes), sysm.int_u(nodes)], axis=1)[:, None, :]
    G_ref, Z_ref = double_integrals(Phi, sysm.x(nodes)[:, None], weights)
    err_centred = max(relative_error(G, G_ref), relative_error(Z, Z_ref))
    assert err_centred <= 1e-6
    np.testing.assert_allclose(np.linalg.solve(G, Z), [sysm.a, sysm.b], rtol=1e-6)

    # The naive formula 2L∫ΦᵀP − 2(∫Φ)ᵀ(∫P) on moments integrated from zero with the same
    # solver and tolerances loses digits: P ≈ 300 makes both terms large.
    def naive_rhs(t, z):
        phi = np.array([-sysm.int_deviation(t), sysm.int_u(t)])
        p = sysm.x(t)
        return np.r_[phi, p, phi * p]

    sol = solve_ivp(naive_rhs, (0, H), np.zeros(5), method="DOP853", rtol=1e-9, atol=1e-11)
    s_phi, s_p, s_phip = sol.y[:2, -1], sol.y[2, -1], sol.y[3:, -1]
    Z_naive = 2 * (H * s_phip - s_phi * s_p)
    err_naive = relative_error(Z_naive, Z_ref)
    assert err_naive > 20 * err_centred


def test_recentring_leaves_G_Z_and_the_residual_unchanged():
    rng = np.random.default_rng(7)
    mom = RunningMoments(3, 4)
    state = rng.normal(size=mom.size)
    state[mom.i_gram] = np.abs(state[mom.i_gram]) + 5.0
    theta = rng.normal(size=4)
    G0, Z0 = mom.gram(state, 2.5)
    h0 = mom.residual(state, 2.5, theta)
    mom.recentre(state, 2.5)
    G1, Z1 = mom.gram(state, 2.5)
    np.testing.assert_allclose(G1, G0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Z1, Z0, rtol=1e-12, atol=1e-12)
    assert mom.residual(state, 2.5, theta) == pytest.approx(h0, rel=1e-12)
    assert np.all(state[mom.i_sum] == 0.0)


def test_residual_is_the_least_squares_cost():
    # h(ϑ) = ∫∫|p − qϑ|² equals ϑᵀGϑ − 2ϑᵀZ + H; at the true θ of noise-free data it vanishes.
    tr = StoredTrajectory(20.0, "setpoint")
    arm = tr.arm
    theta = arm.base_parameters()
    ident = BaLSIIdentifier(MomentumRegression(arm), theta, unknown=["a1", "a2", "a3", "a4"], trigger=False, period=5.0)
    loop = ct.interconnect([tr.replay_block(), ident], inputs=[], outputs=["a1_hat"], check_unused=False)
    res = balsi.simulate(loop, None, 20.0, t_eval=[0.0, 20.0])
    x = res.x[:, -1]
    G, Z = ident.gram(x, 20.0)
    h_true = ident.moments.residual(x, 20.0, theta[:4])
    h_off = ident.moments.residual(x, 20.0, theta[:4] + 0.01)
    assert abs(h_true) <= 1e-9 * h_off
    assert h_off == pytest.approx(h_true + 0.01**2 * np.sum(G) - 0.02 * np.sum(Z - G @ theta[:4]), rel=1e-6)
    assert all(ev.info["residual"] <= 1e-9 * np.trace(G) for ev in res.events)


def test_moment_state_count_does_not_depend_on_the_horizon():
    arm = balsi.models.TwoLinkArm()
    ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters(), unknown=["a1", "a2", "a3", "a4"])
    # m = 2 equations, p = 4 unknowns, Ψ = [Φ | P] is 2 x 5: J = ∫Ψ_int − C 10,
    # ∫(Ψ − C) 10 and ∫(Ψ − C)ᵀ(Ψ − C) 15 (symmetric, stored once); held: θ̂ (7),
    # threshold, τ_i, t0.
    assert ident.moments.size == 35
    assert ident.nstates == 35 + 7 + 3


def test_non_finite_moments_raise_data_error():
    mom = RunningMoments(1, 2)
    state = np.zeros(mom.size)
    state[mom.i_gram] = np.nan
    with pytest.raises(balsi.DataError, match="not finite"):
        mom.gram(state, 1.0)


def _window(D, t):
    """2(L ∫DᵀD − (∫D)ᵀ(∫D)) by the trapezoidal rule, D of shape (N, m, q)."""
    L = t[-1] - t[0]
    S = np.trapezoid(D, t, axis=0)
    Q = np.trapezoid(np.einsum("kia,kib->kab", D, D), t, axis=0)
    return 2.0 * (L * Q - S.T @ S), S, Q


@pytest.mark.parametrize("offset", [0.0, 50.0])
def test_the_moment_error_bound_covers_any_relative_error_of_the_deviations(offset):
    # Brute force: every admissible perturbation |δD| ≤ rel·|D| of the deviations moves the
    # window matrix by at most the stated bound, entry by entry.
    from balsi.identify import Resolution

    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 7.0, 2001)
    freqs = rng.uniform(0.2, 3.0, size=(2, 3))
    D = np.sin(freqs[None] * t[:, None, None] + rng.uniform(0, 6, size=(2, 3))) + offset * t[:, None, None] / 7.0
    big, S, Q = _window(D, t)
    res = Resolution(rtol=1e-6, safety=1.0)
    bound = res.moment_error(big, S, Q, t[-1] - t[0]).matrix
    worst = np.zeros_like(big)
    for _ in range(50):
        s = np.sign(rng.normal(size=(1, 2, 3))) * np.cos(rng.uniform(0, 5, size=(1, 2, 3)) * t[:, None, None])
        moved, _, _ = _window(D + res.relative * np.abs(D) * s, t)
        worst = np.maximum(worst, np.abs(moved - big))
    assert np.all(worst <= bound)
    assert worst.max() > 1e-3 * bound.max()  # the bound is not vacuous either


def test_the_residual_bound_sees_noise_that_moves_phi_and_p_together():
    # Ψ = [Φ | P] with P = Φ θ exactly, and noise that shifts Φ and P consistently:
    # Z − G θ does not move, and the residual bound is far below |δZ| + |δG||θ|.
    from balsi.identify import Resolution

    t = np.linspace(0.0, 5.0, 1001)
    theta = np.array([2.0, -1.0])
    phi = np.stack([np.sin(t), np.cos(2 * t)], axis=-1)[:, None, :]  # (N, 1, 2)
    D = np.concatenate([phi, phi @ theta[:, None]], axis=2)
    big, S, Q = _window(D, t)
    shift = np.zeros((1, 2, 3))
    shift[0, 0, :2] = [1e-3, 2e-3]
    shift[0, 0, 2] = shift[0, 0, :2] @ theta  # the same noise seen through P
    err = Resolution(noise={"x": 1e-3}, noise_time=0.1).moment_error(big, S, Q, 5.0, shift)
    loose = err.matrix[:2, 2] + err.matrix[:2, :2] @ np.abs(theta)
    assert np.all(err.residual(theta) < 1e-2 * loose)
    assert np.all(err.residual(theta + 0.1) > err.residual(theta))


def test_noise_bounds_along_a_direction_hold_against_brute_force_and_beat_the_entrywise_sum():
    # Ψ = [φ1, φ2, p] with p = φ θ exactly, over 5 s; band-limited noise (≤ 2 Hz, RMS σ) moves
    # Ψ by n(t)·s. The window matrix 2(L∫DᵀD − SᵀS) by the trapezoid rule, with and without
    # the noise: the real error of v_kᵀ(Z − Gθ) against MomentError.residual_along, per draw.
    from balsi.identify import Resolution

    L, sigma, bw = 5.0, 1e-3, 2.0
    t = np.linspace(0.0, L, 5001)
    theta = np.array([0.8, -1.5])
    phi = np.stack([np.sin(1.3 * t), np.cos(0.7 * t) + 0.2 * t])
    psi = np.vstack([phi, theta @ phi]).T  # (time, q)
    s = np.array([0.5, 0.0, 1.0])

    def window(p):
        d = p - p[0]
        S = np.trapezoid(d, t, axis=0)[None, :]
        Q = np.trapezoid(d[:, :, None] * d[:, None, :], t, axis=0)
        return 2.0 * (L * Q - S.T @ S), S, Q

    B0 = window(psi)[0]
    lam, V = np.linalg.eigh(B0[:2, :2])
    w = np.append(-theta, 1.0)
    rng = np.random.default_rng(7)
    res = Resolution(noise={"x": sigma}, noise_time=1.0 / (2.0 * bw))
    inside, ratios = 0, []
    for _ in range(40):
        omega = rng.uniform(0.1, 2.0 * np.pi * bw, 16)
        n = np.cos(np.outer(t, omega) + rng.uniform(0, 2 * np.pi, 16)).sum(axis=1)
        n *= sigma / np.sqrt(np.mean(n * n))
        B, S, Q = window(psi + n[:, None] * s)
        shifts = np.zeros((1, 2, 3))
        shifts[0, 0] = sigma * s
        err = res.moment_error(B, S, Q, L, shifts)
        real = np.abs(V.T @ ((B - B0)[:2] @ w))
        bound = err.residual_along(V, theta)
        entrywise = np.abs(V).T @ err.residual(theta)
        assert np.all(bound <= entrywise * (1 + 1e-12))
        inside += int(np.all(real <= bound))
        ratios.append(real / bound)
    assert inside >= 36  # a two-standard-deviation estimate: it holds in at least 90 % of draws
    assert np.median(ratios) > 1e-3  # and is not vacuous


WEAK_THETA = np.array([0.7, -1.2, 0.4])


def _weak_psi(t):
    """Ψ = [φ1, φ2, φ3, p](t): φ3 = φ1 + φ2 up to 1e-4 (G has a weak direction), p = φθ; shape (…, 4)."""
    t = np.asarray(t, dtype=float)
    phi = np.stack([np.sin(1.1 * t) + 0.3, np.cos(0.6 * t),
                    np.sin(1.1 * t) + np.cos(0.6 * t) + 0.3 + 1e-4 * np.sin(2.3 * t)], axis=-1)
    return np.concatenate([phi, (phi @ WEAK_THETA)[..., None]], axis=-1)


def _weak_window():
    """The weak window over 6 s on a grid: t, θ and Ψ of shape (N, 1, 4)."""
    t = np.linspace(0.0, 6.0, 6001)
    return t, WEAK_THETA, _weak_psi(t)[:, None, :]


def test_the_signals_error_along_weak_directions_holds_against_brute_force_and_beats_the_entrywise_sum():
    # Every admissible error |δD| ≤ ρ|D| of the deviations (random ones and the one aligned
    # against each direction and the residual): the real error of v_kᵀ(Z − Gθ) stays within
    # MomentError.residual_along, which along the weak direction is far below |v_k|ᵀ E |w|.
    from balsi.identify import Resolution

    t, theta, D = _weak_window()
    big, S, Q = _window(D, t)
    res = Resolution(rtol=1e-6, safety=1.0)
    err = res.moment_error(big, S, Q, t[-1] - t[0])
    lam, V = np.linalg.eigh(big[:3, :3])
    assert lam[0] < 1e-6 * lam[-1]  # the weak direction
    w = np.append(-theta, 1.0)
    bound = err.residual_along(V, theta)
    rng = np.random.default_rng(11)
    rel = res.relative
    worst = np.zeros(3)
    patterns = [np.sign(rng.normal(size=(1, 1, 4))) * np.cos(rng.uniform(0, 4, size=(1, 1, 4)) * t[:, None, None])
                for _ in range(30)]
    for k in range(3):  # δD_i = ρ|D_i| sign(w_i) sign(Ψv_k): aligned against ∫(Ψv_k)(δΨw)
        dv = (D[:, 0, :3] @ V[:, k])[:, None, None]
        patterns.append(np.sign(w)[None, None, :] * np.sign(dv))
    for s in patterns:
        moved, _, _ = _window(D + rel * np.abs(D) * s, t)
        worst = np.maximum(worst, np.abs(V.T @ ((moved - big)[:3] @ w)))
    assert np.all(worst <= bound)
    assert worst[0] > 0.1 * bound[0]  # not vacuous along the weak direction
    entrywise = np.abs(V).T @ (err.entrywise_integration[:3] @ np.abs(w))
    assert bound[0] < 1e-2 * entrywise[0]


@pytest.mark.parametrize("method", ["RK23", "RK45", "DOP853"])
def test_the_integrals_error_along_weak_directions_covers_real_solvers_at_the_moments_tolerance(method):
    # The moments of the weak window integrated by SciPy's solvers at rtol 1e-4 … 1e-9 (exact
    # signals) against DOP853 at rtol 1e-13: the real error of v_kᵀ(Z − Gϑ) along each
    # eigenvector of G, at the true θ and at a ϑ off it along the weak direction, lies within
    # MomentError.residual_along, whose quadrature part is taken relative to each combination's
    # own integrand. (Measured: 1e-10 to 1e-3 of the bound, 1e-13 to 1e-6 of the entrywise sum.)
    from balsi.identify import Resolution

    theta, iu = WEAK_THETA, np.triu_indices(4)

    def rhs(time, y):
        d = _weak_psi(time) - _weak_psi(0.0)
        return np.concatenate([d, np.outer(d, d)[iu]])

    def window(name, rtol, atol):
        y = solve_ivp(rhs, (0.0, 6.0), np.zeros(4 + iu[0].size), method=name, rtol=rtol, atol=atol).y[:, -1]
        S, Q = y[:4][None, :], np.zeros((4, 4))
        Q[iu] = y[4:]
        Q = Q + np.triu(Q, 1).T
        return 2.0 * (6.0 * Q - S.T @ S), S, Q

    ref = window("DOP853", 1e-13, 1e-16)[0]
    V = np.linalg.eigh(ref[:3, :3])[1]
    for rtol in (1e-4, 1e-6, 1e-9):
        big, S, Q = window(method, rtol, rtol * 1e-2)
        err = Resolution(rtol=rtol, atol=rtol * 1e-2).moment_error(big, S, Q, 6.0)
        for th in (theta, theta + 0.3 * V[:, 0]):
            real = np.abs(V.T @ ((big - ref)[:3] @ np.append(-th, 1.0)))
            assert np.all(real <= err.residual_along(V, th)), (rtol, th)



def test_the_numpy_integration_error_is_the_stated_equation():
    # IntegrationError (the Python path) against combination_error interpreted (what the
    # controller FMU's C is translated from), on random windows and combinations.
    from balsi.core.equations import interpreted
    from balsi.identify.resolution import IntegrationError
    from balsi.identify.resolution_equations import RESOLUTION_FUNCTIONS

    rng = np.random.default_rng(2)
    for m, k in ((1, 3), (2, 5), (6, 11)):
        f = interpreted(RESOLUTION_FUNCTIONS, {"M": m, "K": k})["combination_error"]
        D = rng.normal(size=(200, m, k))
        S, Q = D.sum(axis=0) * 0.01, np.einsum("tia,tib->ab", D, D) * 0.01
        err = IntegrationError(3e-8, 2e-10, Q, S, 2.0)
        a, b = rng.normal(size=(k, 4)), rng.normal(size=(k, 3))
        tol = [3e-8, 2e-10, 2.0, float(m)]
        stated = [[f(Q, S, a[:, i].tolist(), b[:, j].tolist(), tol, [0.0] * 10) for j in range(3)] for i in range(4)]
        np.testing.assert_allclose(err.couplings(a, b), stated, rtol=1e-12)


def test_the_controller_fmus_c_computes_the_python_paths_integration_error(tmp_path):
    # The C the controller FMU compiles (translated from the same statement) against the numpy
    # IntegrationError, on windows of the two-link controller's size (7 parameters, 5 torque columns).
    from balsi.fmi.controller_c import N_TORQUE_SOURCES
    from balsi.identify.resolution import IntegrationError
    from balsi.models import TwoLinkArm

    from support.controller_c import ControllerC

    arm = TwoLinkArm()
    c = ControllerC(arm, tmp_path)
    k = arm.n_params + N_TORQUE_SOURCES
    rng = np.random.default_rng(4)
    for _ in range(20):
        D = rng.normal(size=(50, 2, k)) * rng.uniform(0.1, 10.0, k)
        S, Q = D.sum(axis=0) * 0.02, np.einsum("tia,tib->ab", D, D) * 0.02
        rho, alpha, L = 10.0 ** rng.uniform(-12, -6), 10.0 ** rng.uniform(-14, -8), rng.uniform(0.01, 5.0)
        a, b = rng.normal(size=k), rng.normal(size=k)
        expected = IntegrationError(rho, alpha, Q, S, L).couplings(a[:, None], b[:, None])[0, 0]
        assert c.combination_error(Q, S, a, b, [rho, alpha, L, 2.0]) == pytest.approx(expected, rel=1e-12)
