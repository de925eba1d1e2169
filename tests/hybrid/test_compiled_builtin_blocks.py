"""Every built-in block has a compiled kernel: the loops the scenarios build run compiled.

The compiled runs are held to the Python path (the independent reference: numpy callbacks
integrated by SciPy, against numba kernels integrated by CVODE).
"""

import numpy as np
import pytest

import balsi
from balsi.identify import FixedEstimate
from balsi.scenario import load_scenario


def test_fixed_estimate_kernel_outputs_the_estimate():
    from balsi.control.kernels import constant_output

    block = FixedEstimate([3.0, -1.0, 0.5], ["a", "b", "c"])
    kernel = block.compiled_kernel({})
    y = np.full(3, np.nan)
    constant_output(0.0, np.zeros(0), np.zeros(0), kernel.params, y)
    np.testing.assert_array_equal(y, block.output(0.0, [], []))


def test_a_subclass_with_its_own_output_runs_in_python():
    class Drifting(FixedEstimate):
        def __init__(self) -> None:
            super().__init__([1.0], ["a"])

    assert Drifting().compiled_kernel({}) is None


@pytest.mark.parametrize("name", ["paper", "pendulum"])
def test_the_loop_without_identifier_runs_compiled_and_matches_python(name):
    scenario = load_scenario(name).replace("simulation.horizon", 5.0)
    runs = {}
    for backend in ("python", "compiled"):
        case = scenario.replace("simulation.backend", backend).build(identify=False)
        runs[backend] = balsi.simulate(case)
    assert runs["compiled"].stats["backend"] == "compiled", runs["compiled"].stats["backend_reason"]
    py, cp = runs["python"], runs["compiled"]
    np.testing.assert_allclose(cp.time, py.time)
    # DOP853 and CVODE at the scenarios' rtol 1e-9 agree to ~1e-8 on these O(1) states.
    np.testing.assert_allclose(cp.states, py.states, rtol=0, atol=1e-6)
