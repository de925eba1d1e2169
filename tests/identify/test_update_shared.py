"""Update problems compiled once and shared by equal parameter sets, with answers free of history.

The runs of a sweep build a new case, so a new parameter set, each: sets of equal constraints share
one compiled cvxpy problem. That is safe only because an update is a function of its own data: a
re-solved problem must give, bit for bit, what a problem that never solved anything gives (cvxpy's
default re-uses Clarabel's solver, whose scaling then comes from the first data it saw).
"""

import numpy as np
import pytest

from balsi.identify import Box, ExactUpdate, RelaxedUpdate, UpdateSolver
from balsi.identify import update as update_module


class ShiftedBox(Box):
    """A subclass with other constraints than its parent's: it must not share the parent's problems."""

    def constraints(self, theta):
        return super().constraints(theta - 1.0)


def test_equal_sets_share_their_compiled_problem_and_others_do_not():
    law = ExactUpdate()
    a = UpdateSolver(law, Box([0.0, 0.0], [1.0, 1.0]), 2, [0, 1])
    b = UpdateSolver(law, Box([0.0, 0.0], [1.0, 1.0]), 2, [0, 1])
    assert a._problem(True) is b._problem(True)
    assert a._problem(True) is not UpdateSolver(law, Box([0.0, 0.0], [1.0, 2.0]), 2, [0, 1])._problem(True)
    assert a._problem(True) is not UpdateSolver(law, Box([0.0, 0.0], [1.0, 1.0]), 2, [1])._problem(True)
    assert a._problem(True) is not UpdateSolver(RelaxedUpdate(), Box([0.0, 0.0], [1.0, 1.0]), 2, [0, 1])._problem(
        False)
    assert ShiftedBox([0.0, 0.0], [1.0, 1.0]).cache_key() is None
    shifted = UpdateSolver(law, ShiftedBox([0.0, 0.0], [1.0, 1.0]), 2, [0, 1])
    assert shifted._problem(True) is not a._problem(True)
    # ... and each answers over its own set: G = I, Z = (5, 5) is outside both (the relaxed fallback).
    np.testing.assert_allclose(a.solve(np.eye(2), [5.0, 5.0], [0.5, 0.5]).theta, [1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(shifted.solve(np.eye(2), [5.0, 5.0], [1.5, 1.5]).theta, [2.0, 2.0], atol=1e-6)


def test_the_shared_problems_are_few():
    for k in range(3 * update_module._SHARED_PROBLEMS):
        UpdateSolver(ExactUpdate(), Box([0.0], [1.0 + k]), 1, [0])
    assert len(update_module._shared) <= update_module._SHARED_PROBLEMS


def test_an_update_does_not_depend_on_the_updates_before_it(monkeypatch):
    """The ur5-payload case's set, a batch whose relaxed fallback Clarabel answers to ~1e-7: after
    another solve, warm-started Clarabel gave 3.2e-7 away from a new solver's answer."""
    pytest.importorskip("pinocchio")
    from balsi.scenario import load_scenario

    case = load_scenario("ur5-payload").build()
    ident = case.estimator_block
    Theta, guess, beta = ident.parameter_set, ident.theta0, np.asarray(case.theta_true, dtype=float)
    unknown = [ident.parameter_names.index(n) for n in ident.unknown]
    rng = np.random.default_rng(2)
    A = rng.normal(size=(20, 10))
    G = A.T @ A / 10

    def data(mass):
        b = beta[unknown].copy()
        b[0] = mass  # a negative mass: outside Θ, so the conic problem decides
        return G @ b

    used = UpdateSolver(ExactUpdate(), Theta, beta.size, unknown)
    used.solve(G, data(-1.0), guess)
    after = used.solve(G, data(-2.0), guess)
    monkeypatch.setattr(update_module, "_shared", type(update_module._shared)())  # nothing compiled yet
    fresh = UpdateSolver(ExactUpdate(), Theta, beta.size, unknown)
    assert fresh._problem(True) is not used._problem(True)
    alone = fresh.solve(G, data(-2.0), guess)
    assert after.fallback == alone.fallback == "relaxed"
    np.testing.assert_array_equal(after.theta, alone.theta)
