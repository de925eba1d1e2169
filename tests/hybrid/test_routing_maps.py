"""The flattened diagram's linear maps where a nested diagram passes its inputs straight through.

The maps solve u = C (P Y + Q u) + I_map u_sys once per level; the solve is done on the coupled
part only (the inputs a nested diagram passes to its outputs). Checked against the dense inverse
of 1 − C Q computed here with numpy, against python-control's own evaluation of the same
diagram, and against the hand-solved loop u_e = th + ½ u_e.
"""

import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.hybrid import FlatDiagram, routing


def _inner():
    """gain → sat, passing its inputs e and w straight to the outputs e_out and w_out."""
    gain = ct.nlsys(None, lambda t, x, u, p: [-4.0 * u[0] - 1.5 * u[1]], inputs=["e", "w"], outputs=["v"], name="gain")
    sat = ct.nlsys(None, lambda t, x, u, p: [math.tanh(u[0])], inputs=["v"], outputs=["usat"], name="sat")
    return ct.interconnect([gain, sat], inputs=["e", "w"], outlist=["sat.usat", "gain.e", "gain.w"],
                           outputs=["usat", "e_out", "w_out"], name="inner")


def _plant():
    return ct.nlsys(lambda t, x, u, p: [x[1], -math.sin(x[0]) + u[0]], lambda t, x, u, p: [x[0], x[1]],
                    inputs=["u"], states=["th", "w"], outputs=["th", "w"], name="plant")


def coupled_diagram(loop_gain: float | None = 0.5):
    """inner.e = plant.th + loop_gain · inner.e_out (a static loop through the nested diagram's
    pass-through), inner.w = plant.w; the block "obs" reads e_out and w_out, which the nested
    diagram passes through. Without a loop gain, inner.e = plant.th."""
    obs = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0] * u[1]], None, inputs=["a", "b"], states=["z"], outputs=["z"],
                   name="obs")
    e_in = ["inner.e", "plant.th"] + ([("inner", "e_out", loop_gain)] if loop_gain is not None else [])
    return ct.interconnect(
        [_plant(), _inner(), obs],
        connections=[e_in, ["inner.w", "plant.w"], ["plant.u", "inner.usat"], ["obs.a", "inner.e_out"],
                     ["obs.b", "inner.w_out"]],
        inputs=[], outlist=["plant.th", "inner.e_out", "inner.usat"], outputs=["th", "e", "u"], check_unused=False)


def _sub_maps(system):
    """(C, Q_all, rhs) of the top level, from the sub-diagrams' own maps."""
    leaves: list = []
    subs = [routing._leaves_and_maps(sub, "", leaves, name) for name, sub in routing._children(system)]
    ny = sum(lf.sys.noutputs for lf in leaves)
    P_all = np.vstack([np.hstack([s[1], np.zeros((s[1].shape[0], ny - s[1].shape[1]))]) for s in subs])
    rows, cols = sum(s[2].shape[0] for s in subs), sum(s[2].shape[1] for s in subs)
    Q_all = np.zeros((rows, cols))
    r = c = 0
    for s in subs:
        Q_all[r : r + s[2].shape[0], c : c + s[2].shape[1]] = s[2]
        r, c = r + s[2].shape[0], c + s[2].shape[1]
    C = system.connect_map
    return C, Q_all, np.hstack([C @ P_all, system.input_map])


def test_the_coupled_solve_equals_the_dense_inverse():
    system = coupled_diagram()
    C, Q_all, rhs = _sub_maps(system)
    dense = np.linalg.inv(np.eye(C.shape[0]) - C @ Q_all) @ rhs
    B = C @ Q_all
    assert np.any(B) and np.any(B[:, np.any(B, axis=0)][np.any(B, axis=0)])  # coupled, and looping
    np.testing.assert_allclose(routing._inverse_times(C, Q_all, rhs, "top"), dense, rtol=0, atol=1e-15)


def test_without_nested_feedthrough_the_maps_are_the_right_hand_side_unchanged():
    system = balsi.cases.paper().system
    C, Q_all, rhs = _sub_maps(system)
    assert not np.any(C @ Q_all)
    assert routing._inverse_times(C, Q_all, rhs, "top") is rhs
    np.testing.assert_array_equal(np.linalg.inv(np.eye(C.shape[0]) - C @ Q_all) @ rhs, rhs)


@pytest.mark.parametrize("x", [[0.3, -0.7, 0.2], [-1.2, 0.4, -0.5]])
@pytest.mark.parametrize("loop_gain", [0.5, None])
def test_the_flat_diagram_evaluates_by_hand(x, loop_gain):
    d = FlatDiagram(coupled_diagram(loop_gain))
    X = np.array(x)
    th, w, z = X
    e = th / (1.0 - (loop_gain or 0.0))  # e = th + g e
    u = math.tanh(-4.0 * e - 1.5 * w)
    np.testing.assert_allclose(d.outputs(0.0, X, np.zeros(0)), [th, e, u], rtol=1e-14)
    np.testing.assert_allclose(d.derivative(0.0, X, np.zeros(0)), [w, -math.sin(th) + u, -z + e * w], rtol=1e-14)


def test_without_the_loop_the_flat_diagram_evaluates_as_python_control():
    system = coupled_diagram(None)  # python-control's fixed-point evaluation cannot settle the loop
    d = FlatDiagram(system)
    for X in np.random.default_rng(3).standard_normal((5, 3)):
        np.testing.assert_allclose(d.outputs(0.0, X, np.zeros(0)), system.output(0.0, X, np.zeros(0)), rtol=1e-14)
        np.testing.assert_allclose(d.derivative(0.0, X, np.zeros(0)), system.dynamics(0.0, X, np.zeros(0)),
                                   rtol=1e-14)


def test_a_static_loop_of_unit_gain_has_no_solution():
    with pytest.raises(balsi.AlgebraicLoopError, match="static loop of gains has no solution"):
        FlatDiagram(coupled_diagram(loop_gain=1.0))


def test_the_maps_of_large_products_equal_the_dense_ones():
    rng = np.random.default_rng(7)
    A = np.where(rng.random((120, 100)) < 0.05, rng.standard_normal((120, 100)), 0.0)
    B = rng.standard_normal((100, 90))
    assert A.shape[0] * A.shape[1] * B.shape[1] > routing._DENSE_WORK  # the sparse branch
    np.testing.assert_allclose(routing._mul(A, B), A @ B, rtol=1e-13, atol=1e-13)
