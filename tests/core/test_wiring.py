"""connect_by_name against python-control's own ``interconnect`` (the reference): the same closed
loop, map for map and name for name, on the built-in scenarios and on hand-made loops, including
the names it hands back to python-control."""

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core import connect_by_name
from balsi.scenario import load_scenario

ATTRIBUTES = ("input_index", "output_index", "state_index", "params", "name", "connection_type", "dt",
              "nstates", "ninputs", "noutputs", "state_offset", "input_offset", "output_offset", "syslist_index")


def reference(systems, outputs, name):
    return ct.interconnect(systems, inputs=[], outputs=outputs, name=name, check_unused=False)


def assert_same_loop(a, b):
    assert type(a) is type(b)
    for key in ("connect_map", "input_map", "output_map"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    for key in ATTRIBUTES:
        assert getattr(a, key) == getattr(b, key), key
    assert [id(s) for s in a.syslist] == [id(s) for s in b.syslist]
    assert sorted(vars(a)) == sorted(vars(b))
    assert str(a) == str(b)


@pytest.mark.parametrize("scenario", ["paper", "pendulum", "three-link", "ur5-payload"])
def test_builtin_loops_match_interconnect(scenario):
    case = load_scenario(scenario).build()
    blocks, outputs = case.system.syslist, case.system.output_labels
    loop = connect_by_name(blocks, outputs, name=case.system.name)
    assert_same_loop(loop, reference(blocks, outputs, case.system.name))
    assert_same_loop(case.system, loop)  # build_case uses it
    x, t = np.linspace(0.1, 0.9, case.system.nstates), 0.3
    np.testing.assert_array_equal(loop.dynamics(t, x, []), reference(blocks, outputs, "r").dynamics(t, x, []))


def lag(name, inputs, outputs):
    return ct.nlsys(lambda t, x, u, p: -x + u[0], lambda t, x, u, p: x, inputs=inputs, outputs=outputs,
                    states=1, name=name)


def test_an_output_given_by_two_blocks_is_their_sum_and_inputs_take_every_source():
    a, b = lag("a", ["y"], ["y"]), lag("b", ["y"], ["y"])
    c = ct.nlsys(None, lambda t, x, u, p: 2 * u, inputs=["y"], outputs=["z"], name="c")
    loop = connect_by_name([a, b, c], ["y", "z"], name="sum")
    assert_same_loop(loop, reference([a, b, c], ["y", "z"], "sum"))
    assert loop.output_map[0].tolist() == [1, 1, 0, 0, 0, 0]
    assert loop.connect_map.sum() == 6  # three inputs named y, each from both y outputs


def assert_same_outcome(systems, outputs, name):
    """The same loop as control.interconnect, or the same exception when it raises."""
    try:
        expected = reference(systems, outputs, name)
    except Exception as exc:  # python-control's own limits must stay its own
        with pytest.raises(type(exc)):
            connect_by_name(systems, outputs, name=name)
        return None
    loop = connect_by_name(systems, outputs, name=name)
    assert_same_loop(loop, expected)
    return loop


def test_linear_blocks_give_what_interconnect_gives():
    g = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs=["u"], outputs=["y"], name="g")
    k = ct.ss(-2.0, 1.0, 1.0, -3.0, inputs=["y"], outputs=["u"], name="k")
    # A linear loop with no inputs: python-control 0.10.2 fails to linearise it; the same must happen here.
    assert_same_outcome([g, k], ["y"], "lin")


@pytest.mark.parametrize("outputs", [["y"], ["y[0]", "z"], ["a"], ["z", "y[1]"]])
def test_names_python_control_reads_otherwise_go_through_interconnect(outputs):
    # A vector base name (y matches y[0], y[1]), an indexed name, a system's name: python-control's path.
    a = ct.nlsys(lambda t, x, u, p: -x, lambda t, x, u, p: x, states=2, inputs=0, outputs=["y[0]", "y[1]"], name="a")
    b = ct.nlsys(None, lambda t, x, u, p: u, inputs=["y[0]"], outputs=["z"], name="b")
    assert_same_outcome([a, b], outputs, "vec")


def test_duplicate_block_names_go_through_interconnect():
    a1, a2 = lag("a", ["u"], ["y"]), lag("a", ["u"], ["y"])
    with pytest.warns(UserWarning, match="duplicate name"):
        loop = connect_by_name([a1, a2], ["y"], name="dup")
    with pytest.warns(UserWarning, match="duplicate name"):
        assert_same_loop(loop, reference([a1, a2], ["y"], "dup"))


def test_an_output_no_block_gives_raises_python_controls_error():
    a = lag("a", ["u"], ["y"])
    with pytest.raises(ValueError, match="could not find signal w"):
        connect_by_name([a], ["y", "w"], name="missing")


def test_public():
    assert balsi.core.connect_by_name is connect_by_name
