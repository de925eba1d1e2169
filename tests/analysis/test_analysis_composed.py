"""Linearisation composed from the blocks' Jacobians: the algebra against differences of the
whole diagram, and an FMU plant's directional derivatives used where it provides them."""

import numpy as np
import pytest

from balsi.analysis.composed import composed_jacobians, has_own_jacobian
from balsi.analysis.linearise import (
    backstepping_error_matrix,
    eigenvalue_distance,
    linearise_at_set_point,
)
from balsi.fmi.jacobian import fmu_jacobian
from balsi.hybrid.routing import FlatDiagram
from balsi.scenario import load_scenario


def _whole_diagram_differences(diagram, X, rel=6e-6):
    cols = []
    for i in range(X.size):
        h = rel * max(1.0, abs(X[i]))
        xp, xm = X.copy(), X.copy()
        xp[i] += h
        xm[i] -= h
        cols.append((diagram.derivative(0.0, xp, np.zeros(0)) - diagram.derivative(0.0, xm, np.zeros(0))) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("name", ["paper", "pendulum"])
def test_composition_equals_differences_of_the_whole_diagram(name):
    """The controller feeds through from the plant's and reference's outputs: K, D and N all matter."""
    case = load_scenario(name).build()
    diagram = FlatDiagram(case.system)
    X = case.x0 + 0.1  # away from any symmetry of the initial state
    A, B, C, D = composed_jacobians(diagram, 0.0, X, np.zeros(0), 6e-6)
    reference = _whole_diagram_differences(diagram, X)
    scale = max(1.0, np.abs(reference).max())
    assert np.abs(A - reference).max() < 1e-6 * scale
    assert B.shape == (diagram.nx, 0) and C.shape == (len(diagram.output_labels), diagram.nx)


def test_fmu_plant_contributes_its_directional_derivatives():
    case = load_scenario("paper-fmu").build()
    diagram = FlatDiagram(case.system)
    fmu_leaves = [lf for lf in diagram.leaves if has_own_jacobian(lf)]
    assert [lf.path for lf in fmu_leaves] == ["plant"]
    leaf = fmu_leaves[0]
    x = case.x0[leaf.x0:leaf.x1]
    assert fmu_jacobian(leaf.sys, 0.0, x, np.zeros(leaf.nu)).method == "directional"
    # With θ̂ = θ the loop is the backstepping error dynamics; differences through the FMU
    # gave this to about 1e-5, its own derivatives to round-off.
    lin = linearise_at_set_point(case, "theta")
    analytic = np.linalg.eigvals(backstepping_error_matrix(np.eye(2), np.eye(2)))
    assert eigenvalue_distance(lin.eigenvalues, analytic) < 1e-8
