"""The update laws skip the conic problem at events whose minimiser over Rᵖ lies in Θ.

A convex objective's minimiser over Rᵖ that lies in a convex Θ is its minimiser over Θ. So with
``method="auto"`` the answer there must be the closed form's bit for bit (the law over the whole
space), the conic solver's (``method="cvxpy"``) to that solver's accuracy, and no cvxpy problem may
be solved; outside Θ the conic problem decides and its answer lies in Θ.
"""

import cvxpy as cp
import numpy as np
import pytest

from balsi.identify import Box, ExactUpdate, PhysicallyConsistentSet, RelaxedUpdate, UpdateSolver, WholeSpace


@pytest.fixture
def solves(monkeypatch):
    """How many cvxpy problems were solved."""
    count = {"n": 0}
    inner = cp.Problem.solve

    def counted(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        count["n"] += 1
        return inner(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", counted)
    return count


def _data(p=3, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(2 * p, p))
    return A.T @ A / p, rng


@pytest.mark.parametrize("law", [ExactUpdate(), RelaxedUpdate(gamma=2.0)], ids=["exact", "relaxed"])
def test_an_interior_minimiser_is_the_answer_without_a_conic_solve(law, solves):
    G, rng = _data()
    theta, start = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.1, 0.1])
    E = np.full((4, 4), 1e-3)  # partly trusted directions for the relaxed law
    box = Box([-1.0] * 3, [1.0] * 3)
    free = UpdateSolver(law, WholeSpace(), 3, range(3)).solve(G, G @ theta, start, E)
    assert box.contains(free.theta, tol=0.0) and free.changed
    auto = UpdateSolver(law, box, 3, range(3))
    solves["n"] = 0
    res = auto.solve(G, G @ theta, start, E)
    assert solves["n"] == 0
    np.testing.assert_array_equal(res.theta, free.theta)
    assert (res.rank, res.changed, res.deferred, res.misfit) == (free.rank, free.changed, free.deferred, free.misfit)
    conic = UpdateSolver(law, box, 3, range(3), method="cvxpy").solve(G, G @ theta, start, E)
    assert solves["n"] >= 1
    np.testing.assert_allclose(res.theta, conic.theta, atol=1e-7)


@pytest.mark.parametrize("law", [ExactUpdate(), RelaxedUpdate(gamma=2.0)], ids=["exact", "relaxed"])
def test_a_minimiser_outside_the_set_is_left_to_the_conic_problem(law, solves):
    G, _ = _data(seed=1)
    theta, start = np.array([0.3, -2.0, 0.5]), np.array([0.1, 0.1, 0.1])  # the data point outside Θ
    box = Box([-1.0] * 3, [1.0] * 3)
    free = UpdateSolver(law, WholeSpace(), 3, range(3)).solve(G, G @ theta, start, np.full((4, 4), 1e-3))
    assert not box.contains(free.theta)
    solves["n"] = 0
    res = UpdateSolver(law, box, 3, range(3)).solve(G, G @ theta, start, np.full((4, 4), 1e-3))
    assert solves["n"] >= 1 and box.contains(res.theta, tol=1e-7)
    assert np.max(np.abs(res.theta - free.theta)) > 0.1


def test_the_payload_of_a_robot_inside_its_consistent_set(solves):
    """The ur5-payload case's update: the payload's ten parameters from a full-rank batch."""
    pytest.importorskip("pinocchio")
    from balsi.scenario import load_scenario

    case = load_scenario("ur5-payload").build()
    ident = case.estimator_block
    Theta, guess, beta = ident.parameter_set, ident.theta0, np.asarray(case.theta_true, dtype=float)
    assert isinstance(Theta, PhysicallyConsistentSet)
    unknown = [ident.parameter_names.index(n) for n in ident.unknown]
    assert len(unknown) == 10 and np.allclose(guess[unknown], beta[unknown] / 8.0)  # the guess: 1/8 of the truth
    G, _ = _data(p=10, seed=2)
    Z = G @ beta[unknown]
    solves["n"] = 0
    res = UpdateSolver(ExactUpdate(), Theta, beta.size, unknown).solve(G, Z, guess)
    assert solves["n"] == 0
    free = UpdateSolver(ExactUpdate(), WholeSpace(), beta.size, unknown).solve(G, Z, guess)
    np.testing.assert_array_equal(res.theta, free.theta)
    np.testing.assert_allclose(res.theta, beta, rtol=1e-9, atol=1e-12)
    conic = UpdateSolver(ExactUpdate(), Theta, beta.size, unknown, method="cvxpy").solve(G, Z, guess)
    np.testing.assert_allclose(res.theta[unknown], conic.theta[unknown], rtol=1e-7, atol=1e-10)
    # A batch that says the payload's mass is negative: the exact law has no solution in Θ and the
    # relaxed fallback's conic problem keeps the estimate physical.
    bad = beta[unknown].copy()
    bad[0] = -1.0
    solves["n"] = 0
    res = UpdateSolver(ExactUpdate(), Theta, beta.size, unknown).solve(G, G @ bad, guess)
    assert solves["n"] >= 1 and res.fallback == "relaxed"
    # To the conic solver's accuracy: at the largest trust (no data error given) Clarabel's point
    # has J's smallest eigenvalue at -2.9e-7 (so it had before the interior shortcut).
    assert Theta.contains(res.theta, tol=1e-6) and res.theta[unknown[0]] > 0.0
