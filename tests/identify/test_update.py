"""Property tests of the update laws (21) and (23) and of the parameter sets Θ."""

import math

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import balsi
from balsi.identify import (
    Box,
    ExactUpdate,
    Polytope,
    RelaxedUpdate,
    TwoLinkConsistentSet,
    UpdateSolver,
    WholeSpace,
    numerical_rank,
)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@st.composite
def data(draw, p=None, rank=None):
    """G = AᵀA from a random data matrix A (rank r), a true θ and a current estimate."""
    p = draw(st.integers(1, 6)) if p is None else p
    r = draw(st.integers(1, p)) if rank is None else rank
    basis = draw(arrays(float, (r, p), elements=finite))
    mix = draw(arrays(float, (p + 3, r), elements=finite))
    A = mix @ basis
    G = A.T @ A
    assume(numerical_rank(G, 1e-9)[0] == min(r, p) and np.linalg.norm(G) > 1e-3)
    theta = draw(arrays(float, p, elements=finite))
    theta_hat = draw(arrays(float, p, elements=finite))
    return G, theta, theta_hat


@given(data(rank=None).filter(lambda d: np.linalg.matrix_rank(d[0]) == d[0].shape[0]))
@pytest.mark.slow
def test_exact_update_recovers_theta_when_G_has_full_rank(d):
    G, theta, theta_hat = d
    p = G.shape[0]
    assume(np.linalg.cond(G) < 1e8)
    res = UpdateSolver(ExactUpdate(), WholeSpace(), p, range(p)).solve(G, G @ theta, theta_hat)
    assert res.rank == p
    np.testing.assert_allclose(res.theta, theta, atol=1e-6 * (1 + np.abs(theta).max()))


@given(data())
@pytest.mark.slow
def test_exact_update_does_not_move_a_consistent_estimate(d):
    G, _, theta_hat = d
    p = G.shape[0]
    res = UpdateSolver(ExactUpdate(), WholeSpace(), p, range(p)).solve(G, G @ theta_hat, theta_hat)
    assert not res.changed
    np.testing.assert_array_equal(res.theta, theta_hat)


@pytest.mark.parametrize("G", [
    [[4.0, 1.0], [1.0, 2.0]],  # positive definite
    [[1.0, 0.5], [0.5, -3.0]],  # symmetric, largest |eigenvalue| negative
], ids=["spd", "indefinite"])
@pytest.mark.parametrize("factor, moves", [(0.9, False), (1.1, True)])
def test_exact_update_data_tolerance_scales_with_the_spectral_norm(G, factor, moves):
    # |Z − G θ̂| ≤ data_tol (|G|₂ |θ̂| + |Z|) keeps θ̂; |G|₂ from an SVD, independently of the solver.
    G, theta, v = np.array(G), np.array([0.7, -1.3]), np.array([0.6, 0.8])
    tol = 1e-3
    norm_g = np.linalg.svd(G, compute_uv=False)[0]
    delta = factor * tol * (norm_g * np.linalg.norm(theta) + np.linalg.norm(G @ theta))
    for _ in range(50):  # |Z| depends on the misfit δ: iterate δ to the fixed point
        delta = factor * tol * (norm_g * np.linalg.norm(theta) + np.linalg.norm(G @ theta + delta * v))
    res = UpdateSolver(ExactUpdate(data_tol=tol), WholeSpace(), 2, [0, 1]).solve(G, G @ theta + delta * v, theta)
    assert res.changed is moves


@given(data(p=5, rank=2))
def test_rank_deficient_update_moves_only_within_the_range_of_G(d):
    G, theta, theta_hat = d
    res = UpdateSolver(ExactUpdate(), WholeSpace(), 5, range(5)).solve(G, G @ theta, theta_hat)
    assert res.rank == 2
    step = res.theta - theta_hat
    _, vecs = np.linalg.eigh(G)
    null = vecs[:, :3]  # eigenvalues ascending: the first three span the null space
    np.testing.assert_allclose(null.T @ step, 0.0, atol=1e-7 * (1 + np.linalg.norm(step)))
    # ... and the updated estimate explains the data.
    np.testing.assert_allclose(G @ res.theta, G @ theta, atol=1e-6 * (1 + np.linalg.norm(G @ theta)))


@given(data(p=3, rank=3), st.sampled_from(["exact", "relaxed"]))
@pytest.mark.slow
def test_closed_form_and_cvxpy_agree_on_the_whole_space(d, law_name):
    G, theta, theta_hat = d
    assume(np.linalg.cond(G) < 1e6)
    G = G / np.linalg.norm(G)  # keep the conic solver's problem well scaled
    Z = G @ theta
    law = ExactUpdate() if law_name == "exact" else RelaxedUpdate(gamma=3.0)
    closed = UpdateSolver(law, WholeSpace(), 3, range(3), method="closed-form").solve(G, Z, theta_hat)
    conic = UpdateSolver(law, WholeSpace(), 3, range(3), method="cvxpy").solve(G, Z, theta_hat)
    np.testing.assert_allclose(conic.theta, closed.theta, atol=1e-5 * (1 + np.abs(closed.theta).max()))


@given(data(p=4, rank=4), st.sampled_from(["box", "polytope", "arm"]))
# Large trusts far from Θ, on which Clarabel alone declared the (feasible) box infeasible.
@example((np.eye(4), np.full(4, -9.0), np.zeros(4)), "box")
@pytest.mark.slow
def test_relaxed_results_lie_in_the_parameter_set(d, set_name):
    G, theta, _ = d
    sets = {
        "box": Box([-1.0, 0.0, -2.0, 0.5], [1.0, 3.0, 2.0, 0.6]),
        "polytope": Polytope([[1.0, 1.0, 1.0, 1.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0]], [2.0, 1.0, 1.0]),
        "arm": TwoLinkConsistentSet(margin=0.01),
    }
    theta_set = sets[set_name]
    start = {"box": [0.0, 1.0, 0.0, 0.55], "polytope": [0.0, 0.0, 0.0, 0.0], "arm": [3.0, 1.0, 0.5, 0.0]}[set_name]
    G = G / np.linalg.norm(G)
    res = UpdateSolver(RelaxedUpdate(gamma=10.0), theta_set, 4, range(4)).solve(G, G @ theta, start)
    assert theta_set.contains(res.theta, tol=1e-6)


def _conic(theta_set):
    """The method that solves the conic problem over a constrained set at every event ("auto" would
    take the closed form wherever it lies inside the set, as it does in these tests)."""
    return "auto" if theta_set.is_whole_space else "cvxpy"


def _relaxed_reference(G, Z, theta_hat, E, gamma):
    """The relaxed law from its definition (docs/method.md), by a dense solve of its normal equations.

    Along each eigenvector v_k of G: trust t_k = γ (λ_k w / r_k)², w = max(|θ̂|, |Z|/‖G‖),
    r_k = |v_k|ᵀ E|[−θ̂; 1]| (E an entrywise bound of [[G, Z], [Zᵀ, H]]) plus its round-off;
    minimiser of |ϑ − θ̂|² + Σ t_k (v_kᵀϑ − v_kᵀZ/λ_k)²: (I + V T Vᵀ) ϑ = θ̂ + V T Λ⁻¹ VᵀZ.
    """
    lam, V = np.linalg.eigh(G)
    p = Z.size
    w = max(np.linalg.norm(theta_hat), np.linalg.norm(Z) / np.linalg.svd(G, compute_uv=False)[0])
    u = np.finfo(float).eps / 2.0
    rnd = p * u * (np.abs(Z) + np.abs(G) @ np.abs(theta_hat))
    r = np.abs(V).T @ (E[:p] @ np.abs(np.append(-theta_hat, 1.0)) + rnd)
    t = np.minimum(gamma * (lam * w / r) ** 2, 1e6)
    A = np.eye(p) + V @ np.diag(t) @ V.T
    return np.linalg.solve(A, theta_hat + V @ (t * (V.T @ Z) / lam)), t


@pytest.mark.parametrize("theta_set", [WholeSpace(), Box([-50.0] * 4, [50.0] * 4)], ids=["closed-form", "cvxpy"])
def test_relaxed_update_matches_its_definition(theta_set):
    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 4))
    G, th0 = A.T @ A, rng.normal(size=4)
    Z = G @ (th0 + rng.normal(size=4))
    E = np.full((5, 5), 0.2)  # a resolution that leaves the weak directions only partly trusted
    expected, t = _relaxed_reference(G, Z, th0, E, 2.5)
    assert t.min() < 1.0 < t.max()  # both regimes are exercised
    res = UpdateSolver(RelaxedUpdate(2.5), theta_set, 4, range(4), method=_conic(theta_set)).solve(G, Z, th0, E)
    np.testing.assert_allclose(res.theta, expected, atol=1e-6)
    assert res.changed and res.deferred == int(np.count_nonzero(t < 1.0))


@pytest.mark.parametrize("theta_set", [WholeSpace(), Box([-5.0, -5.0], [5.0, 0.0])], ids=["closed-form", "box"])
def test_relaxed_update_is_free_of_the_units_of_the_data_and_of_theta(theta_set):
    G, Z, _, _ = _ill_conditioned()
    start = np.array([-0.5, -0.2])
    E = np.full((3, 3), 1e-6)
    law, method = RelaxedUpdate(), _conic(theta_set)
    base = UpdateSolver(law, theta_set, 2, [0, 1], method=method).solve(G, Z, start, E)
    assert base.changed
    for k in (1e-4, 1e5):  # other units of the data (or a window k times as long, noise scaled alike)
        scaled = UpdateSolver(law, theta_set, 2, [0, 1], method=method).solve(k * G, k * Z, start, k * E)
        np.testing.assert_allclose(scaled.theta, base.theta, rtol=1e-6, atol=1e-8)
    # θ in units c times smaller: θ → cθ, G → G/c², Z → Z/c, the error of [[G, Z], [Zᵀ, H]] alike.
    c = 10.0
    units = np.array([[c ** -2, c ** -2, 1 / c], [c ** -2, c ** -2, 1 / c], [1 / c, 1 / c, 1.0]])
    box = theta_set if theta_set.is_whole_space else Box([-5.0 * c, -5.0 * c], [5.0 * c, 0.0])
    scaled = UpdateSolver(law, box, 2, [0, 1], method=method).solve(G / c ** 2, Z / c, c * start, units * E)
    np.testing.assert_allclose(scaled.theta, c * base.theta, rtol=1e-6, atol=1e-7)


def test_relaxed_trust_grows_with_the_information_in_the_batch():
    # The same θ̂, θ and data error; a batch with 4, 16, 64 times the information along each
    # direction (G and Z scaled, the error not) is fitted ever closer: the fraction of the misfit
    # removed along v_k is t_k/(1 + t_k), t_k ∝ λ_k².
    a = 0.3
    V = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    G, theta = V @ np.diag([1.0, 1e-2]) @ V.T, np.array([1.5, -0.7])
    start = theta + 0.3 * V[:, 0] + 0.3 * V[:, 1]
    E = np.full((3, 3), 1e-2)
    left = []
    for c in (1.0, 4.0, 16.0, 64.0):
        res = UpdateSolver(RelaxedUpdate(), WholeSpace(), 2, [0, 1]).solve(c * G, c * G @ theta, start, E)
        left.append(np.abs(V.T @ (res.theta - theta)))
    left = np.array(left)
    assert np.all(np.diff(left, axis=0) < 0.0)  # both directions, every step
    assert left[-1, 1] < 0.05 * left[0, 1]


def test_the_relaxed_law_on_exact_data_fits_all_but_1e_minus_6():
    # Round-off as the only error: every direction has the largest trust MAX_TRUST, so the law
    # leaves 1/(1 + 1e6) of the misfit (over a box with Clarabel and in closed form).
    from balsi.identify.update import MAX_TRUST

    assert MAX_TRUST == 1e6
    a = 0.3
    V = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    G = V @ np.diag([1.0, 1e-2]) @ V.T
    theta = np.array([1.5, -0.7])
    for theta_set in (WholeSpace(), Box([-5.0, -5.0], [5.0, 5.0])):
        res = UpdateSolver(RelaxedUpdate(), theta_set, 2, [0, 1], method=_conic(theta_set)).solve(
            G, G @ theta, np.zeros(2))
        np.testing.assert_allclose(res.theta, theta / (1.0 + 1e-6), atol=1e-7)


def test_constrained_exact_update_projects_onto_the_feasible_affine_set():
    # Θ = box; G = diag(1, 0): the data fix θ1 = 2; θ2 is free within Θ and closest to θ̂.
    G = np.diag([1.0, 0.0])
    res = UpdateSolver(ExactUpdate(), Box([-5, 0.0], [5, 1.0]), 2, [0, 1]).solve(G, [2.0, 0.0], [0.0, 3.0])
    np.testing.assert_allclose(res.theta, [2.0, 1.0], atol=1e-6)
    assert res.rank == 1


def test_exact_update_outside_the_set_names_the_scenario_key_when_asked_to_stop():
    G = np.eye(2)
    solver = UpdateSolver(ExactUpdate(fallback="error"), Box([0, 0], [1, 1]), 2, [0, 1])
    with pytest.raises(balsi.InfeasibleUpdateError, match='identifier.update = "relaxed"'):
        solver.solve(G, [5.0, 5.0], [0.5, 0.5])


def test_exact_update_outside_the_set_falls_back_to_the_relaxed_law_by_default():
    # The relaxed law's answer over the box, for G = I and Z = (5, 5): the corner (1, 1),
    # since |ϑ − θ̂|² + g|Z − ϑ|² decreases towards Z in each coordinate.
    G = np.eye(2)
    res = UpdateSolver(ExactUpdate(), Box([0, 0], [1, 1]), 2, [0, 1]).solve(G, [5.0, 5.0], [0.5, 0.5])
    assert res.fallback == "relaxed" and res.record()["fallback"] == "relaxed" and res.changed
    np.testing.assert_allclose(res.theta, [1.0, 1.0], atol=1e-6)


def test_known_parameters_stay_fixed():
    G = np.array([[2.0]])
    res = UpdateSolver(ExactUpdate(), WholeSpace(), 3, [1]).solve(G, [6.0], [7.0, 0.0, -1.0])
    np.testing.assert_allclose(res.theta, [7.0, 3.0, -1.0])


def test_update_error_paths():
    solver = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1])
    with pytest.raises(balsi.DataError, match="G is not finite"):
        solver.solve(np.array([[np.nan, 0], [0, 1]]), [0, 0], [0, 0])
    with pytest.raises(balsi.DataError, match="Z is not finite"):
        solver.solve(np.eye(2), [np.inf, 0], [0, 0])
    with pytest.raises(balsi.InvalidArgumentError, match=r"expected G \(2, 2\)"):
        solver.solve(np.eye(3), [0, 0, 0], [0, 0])
    with pytest.raises(balsi.InvalidArgumentError, match="closed form applies only"):
        UpdateSolver(ExactUpdate(), Box([0], [1]), 1, [0], method="closed-form")
    with pytest.raises(balsi.InvalidArgumentError, match="method must be"):
        UpdateSolver(ExactUpdate(), WholeSpace(), 1, [0], method="newton")
    with pytest.raises(balsi.InvalidArgumentError, match="update must be ExactUpdate or RelaxedUpdate"):
        UpdateSolver("exact", WholeSpace(), 1, [0])
    with pytest.raises(balsi.InvalidArgumentError, match="gamma must be a positive"):
        RelaxedUpdate(gamma=0.0)
    with pytest.raises(balsi.InvalidArgumentError, match="rank_tol must be a positive"):
        ExactUpdate(rank_tol=-1.0)
    with pytest.raises(balsi.ParameterSetError, match="R\\^4, but theta has length 2"):
        UpdateSolver(ExactUpdate(), Box([0] * 4, [1] * 4), 2, [0, 1])


# -- parameter sets -----------------------------------------------------------------


@pytest.mark.slow
def test_arm_consistent_set_is_exactly_positive_definite_mass_matrices():
    arm = balsi.models.TwoLinkArm()
    theta_set = TwoLinkConsistentSet()
    rng = np.random.default_rng(11)
    q2 = np.linspace(-np.pi, np.pi, 721)
    for _ in range(400):
        th = np.r_[rng.uniform(0, 5), rng.uniform(0, 2), rng.uniform(-2, 2, 2), arm.base_parameters()[4:]]
        smallest = min(np.linalg.eigvalsh(arm.mass_matrix([0.0, a], th))[0] for a in q2)
        if abs(smallest) < 1e-3:
            continue  # too close to the boundary for the sampled q2 grid to decide
        assert theta_set.contains(th) == (smallest > 0)


def test_parameter_set_errors():
    with pytest.raises(balsi.ParameterSetError, match="Box is empty: lower > upper at indices \\[1\\]"):
        Box([0, 2], [1, 1])
    with pytest.raises(balsi.ParameterSetError, match="Polytope is empty"):
        Polytope([[1.0], [-1.0]], [0.0, -1.0])  # θ ≤ 0 and θ ≥ 1
    with pytest.raises(balsi.InvalidArgumentError, match="b must have length 2"):
        Polytope([[1.0], [-1.0]], [0.0])
    with pytest.raises(balsi.InvalidArgumentError, match="margin must be finite and >= 0"):
        TwoLinkConsistentSet(margin=-1.0)
    with pytest.raises(balsi.InvalidArgumentError, match="unknown parameter 'a9'"):
        Box.from_bounds({"a9": (0, 1)}, ["a1"])


def test_paper_initial_guess_is_not_physically_consistent():
    # Why the paper case uses Θ = R^p: θ̂0 violates a2 (a1 − a2) ≥ a3² + a4².
    theta0 = balsi.cases.paper_theta_hat0()
    assert not TwoLinkConsistentSet().contains(theta0)
    assert TwoLinkConsistentSet().contains(balsi.models.TwoLinkArm().base_parameters())


# -- the numerical floor: relative acceptance, conditioning, deferral, scale-free γ ----------

def _ill_conditioned(c=1.0):
    """G = c·V diag(1, 1e-6) Vᵀ with a known θ and Z = G θ exactly (a rotation V)."""
    a = 0.3
    V = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    G = c * V @ np.diag([1.0, 1e-6]) @ V.T
    theta = np.array([1.5, -0.7])
    return G, G @ theta, theta, V


@pytest.mark.parametrize("c", [1.0, 1e-6, 1e8])
def test_acceptance_is_relative_to_the_data_error_on_an_ill_conditioned_G(c):
    G, Z, theta, V = _ill_conditioned(c)
    error = np.full((3, 3), 1e-10 * c)  # entrywise error of [[G, Z], [Zᵀ, H]]
    solver = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1])
    # An offset along the weak direction that the data cannot see (1e-6·1e-4 < error): not a
    # change, but the exact law still takes the batch's fit (here the exact answer θ), and the
    # reported sensitivity covers the distance to it.
    near = theta + 1e-4 * V[:, 1]
    kept = solver.solve(G, Z, near, error)
    assert not kept.changed and kept.rank == 2 and kept.deferred == 0
    np.testing.assert_allclose(kept.theta, theta, atol=1e-9)
    assert np.linalg.norm(near - theta) <= kept.sensitivity
    # The relaxed law keeps θ̂ where the data do not contradict it.
    relaxed = UpdateSolver(RelaxedUpdate(), WholeSpace(), 2, [0, 1]).solve(G, Z, near, error)
    assert not relaxed.changed
    np.testing.assert_array_equal(relaxed.theta, near)
    assert kept.cond == pytest.approx(1e6, rel=1e-6) and kept.lambda_min == pytest.approx(1e-6 * c, rel=1e-6)
    # An offset the data do see (1e-6·1 ≫ error): moved to the exact answer, within the bound.
    far = theta + 1.0 * V[:, 1]
    moved = solver.solve(G, Z, far, error)
    assert moved.changed and moved.misfit > 1.0
    np.testing.assert_allclose(moved.theta, theta, atol=1e-9)
    assert np.linalg.norm(moved.theta - theta) <= moved.sensitivity


def test_a_direction_below_the_data_error_is_deferred_not_fitted():
    G, Z, theta, V = _ill_conditioned()
    error = np.full((3, 3), 1e-6)  # |δG v_weak| ~ 2e-6 > λ_weak / 2
    start = theta + 0.5 * V[:, 0] + 0.5 * V[:, 1]
    res = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1]).solve(G, Z + 1e-7, start, error)
    assert res.rank == 1 and res.deferred == 1 and res.changed
    # Along the weak direction θ̂ is not fitted but pulled by the relaxed law's trust in it,
    # t = γ (λ w / r)² with γ = 1 (docs/method.md): here about a fifth of the way.
    Zs = Z + 1e-7
    w = max(np.linalg.norm(start), np.linalg.norm(Zs) / np.linalg.svd(G, compute_uv=False)[0])
    roundoff = 2 * np.finfo(float).eps / 2 * (np.abs(Zs) + np.abs(G) @ np.abs(start))
    r = np.abs(V[:, 1]) @ (error[:2] @ np.abs(np.append(-start, 1.0)) + roundoff)
    t = (1e-6 * w / r) ** 2
    fitted = (V[:, 1] @ (Zs - G @ start)) / 1e-6  # the exact law's step along the weak direction
    step = res.theta - start
    assert 0.1 < t / (1 + t) < 0.3
    assert step @ V[:, 1] == pytest.approx(t / (1 + t) * fitted, rel=1e-6)
    assert abs((res.theta - theta) @ V[:, 0]) <= res.sensitivity


def test_sensitivity_bounds_the_effect_of_any_admissible_data_error():
    # Brute force: perturb G and Z entrywise within the stated error and solve exactly.
    rng = np.random.default_rng(3)
    A = rng.normal(size=(8, 4)) @ np.diag([1.0, 0.3, 0.05, 0.01])
    G, theta = A.T @ A, rng.normal(size=4)
    big = np.block([[G, (G @ theta)[:, None]], [(G @ theta)[None, :], np.zeros((1, 1))]])
    error = 1e-9 * np.abs(big) + 1e-12
    solver = UpdateSolver(ExactUpdate(), WholeSpace(), 4, range(4))
    exact = solver.solve(G, G @ theta, np.zeros(4), error)
    for _ in range(200):
        d = error * rng.uniform(-1.0, 1.0, size=error.shape)
        d = 0.5 * (d + d.T)
        res = UpdateSolver(ExactUpdate(), WholeSpace(), 4, range(4)).solve(G + d[:4, :4], G @ theta + d[:4, 4],
                                                                            np.zeros(4))
        assert np.linalg.norm(res.theta - exact.theta) <= exact.sensitivity


def test_without_an_error_only_round_off_is_resolved_away():
    # The exact-arithmetic limit: a misfit at the level of round-off is no change, 1e-10 is.
    G, Z, theta, _ = _ill_conditioned()
    solver = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1])
    assert not solver.solve(G, Z, theta * (1.0 + 1e-16)).changed
    res = solver.solve(G, Z + 1e-10, theta)
    assert res.changed and res.rank == 2


@pytest.mark.parametrize("kwargs, match", [
    (dict(fallback="maybe"), "fallback: expected one of"),
    (dict(data_tol=-1.0), "data_tol: expected a number in"),
])
def test_bad_exact_update_settings_are_refused(kwargs, match):
    with pytest.raises(balsi.InvalidArgumentError, match=match):
        ExactUpdate(**kwargs)


def test_bad_error_bounds_are_refused():
    solver = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1])
    with pytest.raises(balsi.InvalidArgumentError, match=r"error: expected a MomentError or shape \(3, 3\)"):
        solver.solve(np.eye(2), [1.0, 1.0], np.zeros(2), np.zeros((2, 2)))
    with pytest.raises(balsi.DataError, match="error is not finite"):
        solver.solve(np.eye(2), [1.0, 1.0], np.zeros(2), np.full((3, 3), np.nan))


def test_a_contradiction_within_the_decision_margin_is_not_a_change():
    # The misfit (in units of its resolution) grows linearly with an offset along the weak
    # direction: at 1.5 resolutions θ̂ is kept, at 4 it moves (the margin is 2).
    from balsi.identify.update import DECISION_MARGIN

    G, Z, theta, V = _ill_conditioned()
    error = np.full((3, 3), 1e-10)
    solver = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1])
    unit = solver.solve(G, Z, theta + 1e-4 * V[:, 1], error).misfit / 1e-4  # misfit per unit offset
    assert DECISION_MARGIN == 2.0
    inside = solver.solve(G, Z, theta + 1.5 / unit * V[:, 1], error)
    outside = solver.solve(G, Z, theta + 4.0 / unit * V[:, 1], error)
    # (the resolution itself depends a little on θ̂, hence the 1 % tolerance)
    assert inside.misfit == pytest.approx(1.5, rel=1e-2) and not inside.changed
    assert outside.misfit == pytest.approx(4.0, rel=1e-2) and outside.changed
    np.testing.assert_allclose(outside.theta, theta, atol=1e-9)


@pytest.mark.parametrize("scale, resolved", [(1e-3, True), (1e-9, False)])
def test_the_excitation_is_the_best_eigenvalue_over_twice_its_error(scale, resolved):
    # G = diag(λ1, λ2) with an entrywise error c on every entry: E_G = c + 2u|G| (the round-off of
    # its entries), |δG e_1| ≤ |E_G e_1| + 2u‖G‖ (the eigensolver's), and the excitation is λ1 over twice that.
    lam, c = np.array([scale, 0.1 * scale]), 1e-8
    G, u = np.diag(lam), np.finfo(float).eps / 2
    error = np.full((3, 3), c)
    res = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1]).solve(G, np.zeros(2), np.zeros(2), error)
    e_1 = math.hypot(c + 2 * u * lam[0], c) + 2 * u * lam[0]
    assert res.excitation == pytest.approx(lam[0] / (2 * e_1), rel=1e-12)
    assert (res.excitation > 1.0) == resolved and (res.rank > 0) == resolved
    assert res.record()["excitation"] == res.excitation
