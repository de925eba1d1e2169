"""The reference generators: Python, numba and C from one statement.

``balsi.control.reference_equations`` runs three ways: interpreted (the blocks' Python
output), under numba (their compiled kernels, called directly) and as the C a controller FMU
compiles (``balsi_control_equations.h``, called as ``reference.c`` calls it). They must agree
to 1e-12 on random parameters and times, before, during and after a minimum-jerk move, for
one to six joints. The statement itself is checked against closed forms in
``test_reference_equations.py``; the FMU's generator against the blocks in
``tests/fmi/test_fmi_controller_reference.py``.
"""

import subprocess
import sys

import numpy as np
import pytest

from balsi.control import ConstantReference, MinimumJerkReference, SinusoidalReference
from balsi.core.kernels import resolve
from balsi.models import Pendulum, TwoLinkArm, robots

from support.controller_c import ControllerC
from support.model_cases import close

RTOL = 1e-12
N_BLOCKS = 20
N_TIMES = 50
EMPTY = np.zeros(0)
# the C is written out per number of joints: one model of each size
MODELS = {1: Pendulum, 2: TwoLinkArm, 3: lambda: robots.load_robot("three_link_spatial"),
          6: lambda: robots.load_robot("ur5")}


def _random_block(rng, n):
    kind = ("constant", "sinusoid", "minimum_jerk")[int(rng.integers(3))]
    if kind == "constant":
        q = rng.uniform(-3.0, 3.0, n)
        return kind, ConstantReference(q), (q,)
    if kind == "sinusoid":
        args = (rng.uniform(-2.0, 2.0, n), rng.uniform(-6.0, 6.0, n), rng.uniform(-4.0, 4.0, n), rng.normal(size=n))
        return kind, SinusoidalReference(*args), args
    q0, q1 = rng.uniform(-3.0, 3.0, (2, n))
    T, t0 = float(rng.uniform(0.1, 4.0)), float(rng.uniform(-1.0, 3.0))
    return kind, MinimumJerkReference(q0, q1, T, t0), (q0, q1, [T], [t0])


@pytest.mark.parametrize("n", sorted(MODELS))
def test_python_numba_and_c_references_agree(n, tmp_path):
    c = ControllerC(MODELS[n](), tmp_path)
    rng = np.random.default_rng(50 + n)
    seen = set()
    for _ in range(N_BLOCKS):
        kind, block, args = _random_block(rng, n)
        seen.add(kind)
        kernel = block.compiled_kernel({})
        compiled = resolve(kernel.output)
        for t in rng.uniform(-2.0, 8.0, N_TIMES):
            python = block.outfcn(t, None, None, {})
            assert python.shape == (3 * n,)
            y = np.full(3 * n, np.nan)  # the kernel must write every entry
            compiled(t, EMPTY, EMPTY, kernel.params, y)
            close(y, python, RTOL)
            close(c.reference(kind, t, *args), python, RTOL)
    assert seen == {"constant", "sinusoid", "minimum_jerk"}


def test_naming_the_kernels_imports_no_numba():
    """A block names its generated kernel module (written to the cache) and leaves numba to the compiled backend."""
    code = (
        "import sys\n"
        "from balsi.control import ConstantReference, MinimumJerkReference, SinusoidalReference\n"
        "for r in (ConstantReference([0.1]), SinusoidalReference(0.1, 1.0), MinimumJerkReference([0.0], [1.0], 2.0)):\n"
        "    assert r.compiled_kernel({}).output.startswith('balsi_kernel_reference_kernels_')\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_a_loop_with_a_moving_reference_runs_compiled_and_matches_python():
    """The generated kernel inside a fused loop (CVODE) against the Python path (SciPy)."""
    import balsi
    from balsi.scenario import load_scenario

    ref = {"kind": "minimum_jerk", "q_start": [-1.57, 0.0], "q_end": [-1.0, 0.5], "duration": 1.5, "t_start": 0.5}
    scenario = load_scenario("paper").replace("reference", ref).replace("simulation.horizon", 3.0)
    runs = {b: balsi.simulate(scenario.replace("simulation.backend", b).build()) for b in ("python", "compiled")}
    py, cp = runs["python"], runs["compiled"]
    assert cp.stats["backend"] == "compiled", cp.stats["backend_reason"]
    assert [e.name for e in cp.events] == [e.name for e in py.events]
    np.testing.assert_allclose([e.t for e in cp.events], [e.t for e in py.events], atol=1e-8)
    np.testing.assert_allclose(cp.time, py.time)
    # DOP853 and CVODE at the scenario's rtol 1e-9 agree to ~1e-9 on these O(1) states
    np.testing.assert_allclose(cp.states, py.states, rtol=0, atol=1e-6)
