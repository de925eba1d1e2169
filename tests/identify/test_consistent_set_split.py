"""PhysicallyConsistentSet.split: Θ apart along the estimated payload, checked against the whole set.

θ ∈ Θ must hold exactly when the split's constraints (on the payload's part) are feasible and its
rest test passes: both sides are compared with the whole set's own SDP on points inside and
outside. The update problem built on the split must give the whole problem's answer to the conic
solver's accuracy, and refuse (as the whole problem does) known entries no physical robot has.
"""

import cvxpy as cp
import numpy as np
import pytest

pytest.importorskip("pinocchio")

from balsi.identify import update as update_module
from balsi.identify.consistent_set import _CLARABEL_OPTS, PhysicallyConsistentSet
from balsi.scenario import load_scenario


@pytest.fixture(scope="module")
def payload():
    case = load_scenario("ur5-payload").build()
    ident = case.estimator_block
    unknown = np.array([ident.parameter_names.index(n) for n in ident.unknown])
    return ident.parameter_set, ident.theta0, unknown


def _whole_contains(Theta, theta):
    """The whole set's SDP, without the certificate."""
    Theta._beta.value = theta
    Theta._membership.solve(solver=cp.CLARABEL, warm_start=False, **_CLARABEL_OPTS)
    return Theta._membership.status == cp.OPTIMAL and float(Theta._slack.value) >= Theta.margin - 1e-9


def test_the_split_is_the_whole_set(payload):
    Theta, theta0, unknown = payload
    split = Theta.split(unknown.tolist())
    assert split is not None
    param = cp.Parameter(theta0.size)
    feasible = cp.Problem(cp.Minimize(0), split.constraints(param))
    rng = np.random.default_rng(8)
    outcomes = []
    for k in range(16):
        theta = theta0.copy()
        theta[unknown] *= 1.0 + rng.normal(0.0, 0.25, unknown.size)  # the payload, often unphysical
        if k % 4 == 3:
            theta[np.setdiff1d(np.arange(theta.size), unknown)] *= -1.0  # the links too
        param.value = theta
        feasible.solve(solver=cp.CLARABEL, warm_start=False)
        by_split = feasible.status == cp.OPTIMAL and split.rest_contains(theta)
        outcomes.append(by_split)
        assert by_split == _whole_contains(Theta, theta), theta
    assert 3 <= sum(outcomes) <= 13  # both sides probed


def test_no_split_where_the_varying_entries_share_bodies_with_the_rest(payload):
    Theta, _, unknown = payload
    assert Theta.split(range(Theta.dimension)) is None  # nothing left apart
    # A link parameter regrouped with its children's reaches columns that other rows reach too.
    shared = [i for i in range(Theta.dimension) if i not in unknown and Theta.split([i]) is None]
    assert shared


def test_the_problem_on_the_split_answers_as_the_whole_one(payload, monkeypatch):
    Theta, theta0, unknown = payload
    rng = np.random.default_rng(9)
    Q = np.linalg.qr(rng.normal(size=(10, 9)))[0].T  # nine of the ten directions seen
    mat, vec = np.zeros((10, 10)), np.zeros(10)
    mat[:9], vec[:9] = Q, Q @ (8.0 * theta0[unknown])  # the true payload, 8 times the guess
    args = (mat, vec, np.zeros((10, 10)), np.zeros(10), theta0[unknown], theta0)
    on_split = update_module._Problem(True, Theta, theta0.size, unknown)
    assert on_split.rest_contains is not None
    monkeypatch.setattr(PhysicallyConsistentSet, "split", lambda self, varying: None)
    whole = update_module._Problem(True, Theta, theta0.size, unknown)
    assert whole.rest_contains is None
    a, b = on_split.solve(*args), whole.solve(*args)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.abs(b).max())  # the conic solver's accuracy
    full, free = theta0.copy(), theta0.copy()
    full[unknown] = a
    free[unknown] += Q.T @ (vec[:9] - Q @ theta0[unknown])  # the law over R^p: outside Θ, so Θ decided
    assert Theta.contains(full) and not Theta.contains(free) and np.abs(full - free).max() > 1e-4
    # Known entries no physical robot has: no point of Θ, on either problem.
    broken = theta0.copy()
    rest = np.setdiff1d(np.arange(theta0.size), unknown)
    broken[rest] *= -1.0
    assert not Theta.contains(broken)
    args = (mat, vec, np.zeros((10, 10)), np.zeros(10), theta0[unknown], broken)
    assert on_split.solve(*args) is None and whole.solve(*args) is None
