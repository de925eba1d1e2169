"""PhysicallyConsistentSet: the pseudo-inertia LMIs, membership, M ≻ 0, bounds, and the
two-link arm's cone as a special case."""

import math

import cvxpy as cp
import numpy as np
import pytest

pytest.importorskip("pinocchio")

import balsi
from balsi.identify import (
    BaLSIIdentifier,
    ExactUpdate,
    MomentumRegression,
    ParameterSet,
    PhysicallyConsistentSet,
    RelaxedUpdate,
    TwoLinkConsistentSet,
)
from balsi.identify.consistent_set import pseudo_inertia
from balsi.identify.update import UpdateSolver
from balsi.models import TwoLinkArm, robots


def random_body(rng):
    """Standard parameters of a random physical body: a cloud of point masses."""
    points = rng.normal(0.0, 0.3, (8, 3)) + rng.normal(0.0, 0.5, 3)
    masses = rng.uniform(0.1, 2.0, 8)
    m = masses.sum()
    h = masses @ points
    inertia = sum(mk * (p @ p * np.eye(3) - np.outer(p, p)) for mk, p in zip(masses, points))
    upper = [inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2]]
    return np.concatenate(([m], h, upper))


def test_pseudo_inertia_is_the_second_moment_of_the_mass():
    rng = np.random.default_rng(0)
    points, masses = rng.normal(size=(5, 3)), rng.uniform(0.5, 1.5, 5)
    pi = np.zeros(10)
    for mk, p in zip(masses, points):
        I = mk * (p @ p * np.eye(3) - np.outer(p, p))
        pi += np.concatenate(([mk], mk * p, [I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]]))
    expected = sum(mk * np.outer(np.r_[p, 1.0], np.r_[p, 1.0]) for mk, p in zip(masses, points))
    np.testing.assert_allclose(pseudo_inertia(pi), expected, atol=1e-12)
    # A body violating the triangle inequality (Izz > Ixx + Iyy) is not PSD.
    assert np.linalg.eigvalsh(pseudo_inertia([1, 0, 0, 0, 0.1, 0, 0.1, 0, 0, 0.3]))[0] < 0


@pytest.fixture(scope="module")
def ur_loaded():
    return robots.load_robot("ur5_like").with_payload("tool0", 2.0, [0.01, 0.0, 0.05], [4e-3, 5e-3, 2e-3])


def test_membership(ur_loaded):
    Theta = PhysicallyConsistentSet(ur_loaded)
    beta = ur_loaded.base_parameters()
    assert Theta.contains(beta)
    pi = ur_loaded.standard_parameters().reshape(-1, 10).copy()
    pi *= np.linspace(0.5, 1.5, pi.shape[0])[:, None]  # each body denser or lighter: still physical
    assert Theta.contains(ur_loaded.standard_to_base(pi.ravel()))
    light = ur_loaded.standard_parameters().reshape(-1, 10).copy()
    light[:, 0] *= 0.5  # halve the masses, keep the first moments: centres of mass move out of reach
    assert not Theta.contains(ur_loaded.standard_to_base(light.ravel()))
    assert not Theta.contains(-beta)
    assert not Theta.contains(beta[:-1]) and not Theta.contains(np.full(beta.size, np.nan))
    rep = Theta.representative(beta)
    np.testing.assert_allclose(ur_loaded.base_matrix() @ rep, beta, atol=1e-8)
    for k in range(rep.size // 10):
        assert np.linalg.eigvalsh(pseudo_inertia(rep[10 * k : 10 * k + 10]))[0] >= Theta.margin - 1e-9


def test_projection_onto_the_set_gives_positive_definite_mass_matrices(ur_loaded):
    """Points of Θ found by the solver — on its boundary — still give M(q) ≻ 0 at 1000 q."""
    Theta = PhysicallyConsistentSet(ur_loaded, margin=1e-6)
    rng = np.random.default_rng(1)
    beta = ur_loaded.base_parameters()
    target = beta * (1.0 + rng.normal(0.0, 0.5, beta.size))  # estimates 50 % off, some far outside
    var = cp.Variable(beta.size)
    cp.Problem(cp.Minimize(cp.sum_squares(var - target)), Theta.constraints(var)).solve(solver=cp.CLARABEL)
    projected = np.asarray(var.value)
    assert not PhysicallyConsistentSet(ur_loaded, margin=0.0).contains(target)
    assert Theta.contains(projected, tol=1e-6)  # on the boundary, to the solver's accuracy
    smallest = min(
        np.linalg.eigvalsh(ur_loaded.mass_matrix(rng.uniform(-math.pi, math.pi, 6), projected))[0] for _ in range(1000)
    )
    assert smallest > 0.0


def test_bounds_on_standard_parameters(ur_loaded):
    beta = ur_loaded.base_parameters()
    assert PhysicallyConsistentSet(ur_loaded, bounds={"payload.m": (1.0, 3.0)}).contains(beta)
    # The payload's mass alone is not identifiable, but bounding it below the truth with the
    # links' masses fixed excludes the true β.
    fixed = {f"{b}.m": (m, m) for b, m in zip(ur_loaded.link_names, ur_loaded.standard_parameters()[0:60:10])}
    assert not PhysicallyConsistentSet(ur_loaded, bounds={**fixed, "payload.m": (0.0, 1.0)}).contains(beta)
    with pytest.raises(balsi.ParameterSetError, match="empty interval"):
        PhysicallyConsistentSet(ur_loaded, bounds={"payload.m": (2.0, 1.0)})
    with pytest.raises(balsi.ParameterSetError, match="is empty"):
        PhysicallyConsistentSet(ur_loaded, bounds={"payload.m": (-2.0, -1.0)})
    with pytest.raises(balsi.InvalidArgumentError, match="bounds: unknown standard parameter 'payload.M'"):
        PhysicallyConsistentSet(ur_loaded, bounds={"payload.M": (0.0, 1.0)})
    with pytest.raises(balsi.InvalidArgumentError, match="margin must be finite and >= 0"):
        PhysicallyConsistentSet(ur_loaded, margin=-1.0)
    with pytest.raises(balsi.InvalidArgumentError, match="model must be a RigidBodyModel"):
        PhysicallyConsistentSet(TwoLinkArm())


def test_identifier_rejects_initial_estimates_of_wrong_length_or_outside_the_set(ur_loaded):
    Theta = PhysicallyConsistentSet(ur_loaded)
    beta = ur_loaded.base_parameters()
    reg = MomentumRegression(ur_loaded)
    with pytest.raises(balsi.InvalidArgumentError, match=f"theta0 must have length {beta.size}"):
        BaLSIIdentifier(reg, beta[:-1], parameter_set=Theta)
    with pytest.raises(balsi.ParameterSetError, match="lies outside the parameter set PhysicallyConsistentSet"):
        BaLSIIdentifier(reg, -beta, parameter_set=Theta)
    ident = BaLSIIdentifier(reg, beta, parameter_set=Theta)
    assert ident.output_labels[0] == f"{ur_loaded.parameter_names[0]}_hat"


class LinearImage(ParameterSet):
    """{β : L β ∈ inner}: a set stated in another model's coordinates."""

    def __init__(self, inner, L):
        self.inner, self.L, self.dimension = inner, L, L.shape[1]

    def constraints(self, theta):
        return self.inner.constraints(self.L @ theta)

    def contains(self, theta, tol=1e-9):
        return self.inner.contains(self.L @ np.asarray(theta, dtype=float), tol)


def two_link_sets():
    """The two-link URDF, its LMI set, and TwoLinkArm's cone pulled back to the URDF's β."""
    tl = TwoLinkArm()
    urdf = robots.load_robot("two_link_planar", gravity=(0.0, 9.81, 0.0))
    rng = np.random.default_rng(2)
    A, B = [], []
    for _ in range(40):
        q, v = rng.uniform(-math.pi, math.pi, 2), rng.standard_normal(2)
        A.append(np.vstack((tl.momentum_regressor(q, v), tl.momentum_rate_regressor(q, v))))
        B.append(np.vstack((urdf.momentum_regressor(q, v), urdf.momentum_rate_regressor(q, v))))
    L, *_ = np.linalg.lstsq(np.vstack(A), np.vstack(B), rcond=None)
    L[:, urdf.parameter_names.index("link1_my")] = 0.0  # no TwoLinkArm parameter (see test_rigid_body)
    return urdf, PhysicallyConsistentSet(urdf, margin=0.0), LinearImage(TwoLinkConsistentSet(margin=0.0), L)


def test_two_link_cone_and_lmi_set_agree_on_membership():
    urdf, lmi, cone = two_link_sets()
    rng = np.random.default_rng(3)
    beta = urdf.base_parameters()
    outcomes = []
    for _ in range(150):
        x = beta + rng.normal(0.0, 1.0, beta.size)
        outcomes.append(cone.contains(x))
        assert lmi.contains(x) == outcomes[-1]
    assert 20 < sum(outcomes) < 130  # both sides of the boundary were probed


@pytest.mark.parametrize("law", [ExactUpdate(), RelaxedUpdate(gamma=10.0)], ids=["exact", "relaxed"])
def test_two_link_cone_and_lmi_set_give_the_same_update(law):
    urdf, lmi, cone = two_link_sets()
    beta = urdf.base_parameters()
    rng = np.random.default_rng(4)
    Phi = urdf.momentum_regressor(rng.uniform(-3, 3, 2), rng.standard_normal(2))  # two rows: rank 2
    G = Phi.T @ Phi
    assert np.linalg.matrix_rank(G) < beta.size  # the set decides the unseen directions
    Z = G @ beta
    moved = 0
    # Starts whose unseen directions are far from physical, so the set decides them.
    for start in (beta * np.array([1.0, 1.0, 0.2, 3.0, 1.0, 0.1]), beta + rng.normal(0.0, 1.0, beta.size)):
        a = UpdateSolver(law, cone, beta.size, range(beta.size)).solve(G, Z, start).theta
        b = UpdateSolver(law, lmi, beta.size, range(beta.size)).solve(G, Z, start).theta
        np.testing.assert_allclose(a, b, atol=1e-5)  # interior-point accuracy on a degenerate boundary
        whole = UpdateSolver(law, balsi.identify.WholeSpace(), beta.size, range(beta.size))
        unconstrained = whole.solve(G, Z, start).theta
        moved += not cone.contains(unconstrained)
    assert moved >= 1  # at least one case where Θ changed the answer
