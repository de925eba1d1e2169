"""PhysicallyConsistentSet.certainly_contains: a membership test without an optimisation.

It must never say "inside" for a point outside Θ: each point it accepts is given to an independent
SDP (``representative``: the physical π closest to the model's with K π = β, which raises outside
Θ). It must accept the points the update meets on a robot with an unknown payload, and it must
solve nothing.
"""

import cvxpy as cp
import numpy as np
import pytest

pytest.importorskip("pinocchio")

import balsi
from balsi.identify import Box, PhysicallyConsistentSet
from balsi.identify.consistent_set import _CLARABEL_OPTS, pseudo_inertia
from balsi.scenario import load_scenario


@pytest.fixture(scope="module")
def payload_case():
    case = load_scenario("ur5-payload").build()
    ident = case.estimator_block
    unknown = [ident.parameter_names.index(n) for n in ident.unknown]
    return ident.parameter_set, np.asarray(case.theta_true, dtype=float), unknown


def _no_solves(monkeypatch):
    def refuse(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("a cvxpy problem was solved")

    monkeypatch.setattr(cp.Problem, "solve", refuse)


def _physical_payload(rng):
    """A random physical payload (a cloud of point masses), its ten parameters about the flange."""
    points = rng.normal(0.0, 0.05, (6, 3)) + [0.0, 0.0, 0.05]
    masses = rng.uniform(0.05, 1.0, 6)
    inertia = sum(m * (p @ p * np.eye(3) - np.outer(p, p)) for m, p in zip(masses, points))
    return np.r_[masses.sum(), masses @ points, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2],
                 inertia[1, 2], inertia[2, 2]]


def test_payloads_are_certified_without_an_optimisation(payload_case, monkeypatch):
    Theta, beta, unknown = payload_case
    rng = np.random.default_rng(5)
    points = []
    for _ in range(20):
        b = beta.copy()
        b[unknown] = _physical_payload(rng)
        points.append(b)
    _no_solves(monkeypatch)
    assert all(Theta.certainly_contains(b) for b in points)
    monkeypatch.undo()
    for b in points[:3]:  # the independent SDP finds each inside, with J ⪰ ε
        pi = Theta.representative(b)
        smallest = min(np.linalg.eigvalsh(pseudo_inertia(pi[k : k + 10]))[0] for k in range(0, 70, 10))
        assert smallest >= Theta.margin - 1e-9


def _sdp_contains(Theta, b, tol=1e-9):
    """The set's SDP alone: the largest t ≤ ε with J_k(π_k) ⪰ t·1 for some π with K π = β."""
    Theta._beta.value = b
    Theta._membership.solve(solver=cp.CLARABEL, **_CLARABEL_OPTS)
    return Theta._membership.status == cp.OPTIMAL and float(Theta._slack.value) >= Theta.margin - tol


def test_a_certified_point_is_inside_and_a_point_outside_is_never_certified(payload_case):
    Theta, beta, unknown = payload_case
    rng = np.random.default_rng(6)
    outcomes = []
    for _ in range(40):
        b = beta.copy()
        b[unknown] = beta[unknown] * (1.0 + rng.normal(0.0, 0.3, len(unknown)))  # some far from physical
        outcomes.append((Theta.certainly_contains(b), _sdp_contains(Theta, b)))
        assert outcomes[-1][1] or not outcomes[-1][0], b  # certified ⇒ inside
    assert sum(c for c, _ in outcomes) >= 5 and sum(not i for _, i in outcomes) >= 5  # both sides probed


def test_the_margin_and_the_tolerance_are_those_of_contains(payload_case):
    Theta, beta, unknown = payload_case
    b = beta.copy()
    # A payload whose pseudo-inertia's smallest eigenvalue is exactly 1e-9 below ε: a point mass
    # (J of rank one) plus (ε - 1e-9)·1, written back into the ten parameters.
    m, c = 1.0, np.array([0.0, 0.0, 0.05])
    J = m * np.outer(np.r_[c, 1.0], np.r_[c, 1.0]) + (Theta.margin - 1e-9) * np.eye(4)
    inertia = np.trace(J[:3, :3]) * np.eye(3) - J[:3, :3]
    b[unknown] = [J[3, 3], *J[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2], inertia[1, 2],
                  inertia[2, 2]]
    np.testing.assert_allclose(pseudo_inertia(b[unknown]), J, atol=1e-15)
    assert not Theta.certainly_contains(b, tol=0.0) and not Theta.certainly_contains(b, tol=1e-10)
    assert Theta.certainly_contains(b, tol=2e-9) and Theta.contains(b, tol=2e-9)


def test_the_default_is_contains():
    box = Box([0.0, 0.0], [1.0, 1.0])
    assert box.certainly_contains([0.5, 1.0 + 1e-10]) and not box.certainly_contains([0.5, 1.0 + 1e-10], tol=0.0)


def test_a_set_whose_bounds_exclude_the_model_is_still_checked_for_emptiness(payload_case):
    Theta, _, _ = payload_case
    model = Theta.model
    # The model's own payload is 2 kg: bounds around 3 kg exclude it, so the SDP decides (non-empty).
    assert PhysicallyConsistentSet(model, bounds={"payload.m": (2.9, 3.1)}).margin == Theta.margin
    with pytest.raises(balsi.ParameterSetError, match="is empty"):
        PhysicallyConsistentSet(model, bounds={"payload.m": (-2.0, -1.0)})
