"""The compiled backend of balsi.simulate (CVODE on the blocks' numba kernels)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import balsi
from balsi.core import DivergenceError, InvalidArgumentError, TimedEvent

from support.kernel_blocks import blowup, bouncing_ball, lag_loop

G = 9.81


def impact_times(restitution: float, n: int, h0: float = 1.0) -> np.ndarray:
    """Analytic impact times of a ball dropped from h0 without drag."""
    t = [math.sqrt(2 * h0 / G)]
    v = G * t[0]
    for _ in range(n - 1):
        v *= restitution
        t.append(t[-1] + 2 * v / G)
    return np.array(t)


def test_bouncing_ball_events_match_the_analytic_impacts_and_the_python_path():
    ball = bouncing_ball(0.8)
    grid = np.linspace(0.0, 3.0, 301)
    comp = balsi.simulate(ball, [1.0, 0.0], 3.0, t_eval=grid, backend="compiled")
    ref = balsi.simulate(ball, [1.0, 0.0], 3.0, t_eval=grid, backend="python")
    assert comp.stats["backend"] == "compiled" and ref.stats["backend"] == "python"
    t_comp = np.array([e.t for e in comp.events])
    assert t_comp.size == 6
    np.testing.assert_allclose(t_comp, impact_times(0.8, 6), rtol=0, atol=1e-9)
    np.testing.assert_allclose(t_comp, [e.t for e in ref.events], rtol=0, atol=1e-9)
    # x- and x+ at every impact, the grid elsewhere: the same samples on both paths.
    np.testing.assert_allclose(comp.t, ref.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(comp.x, ref.x, rtol=0, atol=1e-7)
    np.testing.assert_allclose(comp.events[0].x_after[1], -0.8 * comp.events[0].x_before[1], rtol=1e-15)


def test_drag_ball_agrees_with_a_tight_python_reference():
    ball = bouncing_ball(0.7, drag=0.7)
    tight = balsi.simulate(ball, [1.0, 0.0], 1.5, rtol=1e-13, atol=1e-15)
    comp = balsi.simulate(ball, [1.0, 0.0], 1.5, backend="compiled")
    assert len(comp.events) == len(tight.events) > 2
    np.testing.assert_allclose([e.t for e in comp.events], [e.t for e in tight.events], rtol=0, atol=1e-8)


def test_every_step_is_recorded_without_t_eval():
    comp = balsi.simulate(bouncing_ball(0.8), [1.0, 0.0], 1.0, backend="compiled")
    assert comp.t[0] == 0.0 and comp.t[-1] == 1.0
    assert np.all(np.diff(comp.t) >= 0) and comp.t.size > 10
    assert np.count_nonzero(np.diff(comp.t) == 0) == len(comp.events)  # x- and x+ share a time stamp
    # Along the free flight h = 1 - g t²/2 holds exactly (a polynomial CVODE integrates exactly).
    first = comp.t <= comp.events[0].t
    np.testing.assert_allclose(comp.x[0, first], 1 - 0.5 * G * comp.t[first] ** 2, atol=1e-9)


def test_a_feedthrough_diagram_compiles_and_matches_the_closed_form():
    loop = lag_loop(tau=0.5, gain=2.0, setpoint=1.0)
    grid = np.linspace(0, 2, 21)
    res = balsi.simulate(loop, None, 2.0, t_eval=grid, backend="compiled")
    # x' = (2 (1 - x) - x) / 0.5  ->  x = 2/3 (1 - exp(-6 t))
    np.testing.assert_allclose(res.outputs[0], 2 / 3 * (1 - np.exp(-6 * grid)), atol=1e-8)
    np.testing.assert_allclose(res.outputs[1], 2 * (1 - res.outputs[0]), atol=1e-14)


def test_block_timed_events_run_compiled_and_diagram_events_fall_back():
    def next_kick(t, x, u, p):  # every 0.25 s
        return (math.floor(t / 0.25 + 1e-9) + 1) * 0.25

    kick = TimedEvent("kick", next_kick, lambda t, x, u, p: [x[0], x[1] + 1.0])
    ball = bouncing_ball(0.8, extra_events=[kick])
    comp = balsi.simulate(ball, [1.0, 0.0], 1.2, backend="compiled")
    ref = balsi.simulate(ball, [1.0, 0.0], 1.2, backend="python")
    assert [e.name for e in comp.events] == [e.name for e in ref.events]
    assert [e.t for e in comp.events if e.name == "kick"] == [0.25, 0.5, 0.75, 1.0]
    np.testing.assert_allclose([e.t for e in comp.events], [e.t for e in ref.events], rtol=0, atol=1e-9)
    np.testing.assert_allclose(comp.x[:, -1], ref.x[:, -1], rtol=0, atol=1e-7)  # 100 x rtol
    # Diagram-level events have Python callbacks on the whole state: auto falls back.
    res = balsi.simulate(bouncing_ball(0.8), [1.0, 0.0], 1.2, events=[kick], backend="auto")
    assert res.stats["backend"] == "python" and "diagram-level" in res.stats["backend_reason"]


def test_a_block_without_kernel_falls_back_with_the_same_result():
    loop = lag_loop(kernel_on_gain=False)
    auto = balsi.simulate(loop, None, 1.0, backend="auto")
    ref = balsi.simulate(loop, None, 1.0, backend="python")
    assert auto.stats["backend"] == "python"
    assert "'ctrl'" in auto.stats["backend_reason"] and "no compiled kernel" in auto.stats["backend_reason"]
    np.testing.assert_array_equal(auto.x, ref.x)
    with pytest.raises(InvalidArgumentError, match="'ctrl'"):
        balsi.simulate(loop, None, 1.0, backend="compiled")


def test_bad_backend_is_refused():
    with pytest.raises(InvalidArgumentError, match="backend must be one of"):
        balsi.simulate(bouncing_ball(), [1.0, 0.0], 1.0, backend="fast")


def test_divergence_stops_the_compiled_run_with_the_partial_result():
    with pytest.raises(DivergenceError) as info:
        balsi.simulate(blowup(), [1.0], 2.0, max_state=1e6, backend="compiled")
    part = info.value.partial
    assert part.status == "stopped" and part.t[-1] < 1.0
    assert np.all(np.abs(part.x[0, :-1]) <= 1e6)


def test_stiff_methods_use_bdf():
    res = balsi.simulate(lag_loop(tau=1e-4), None, 1.0, method="BDF", backend="compiled")
    assert "BDF" in res.stats["backend_reason"]
    np.testing.assert_allclose(res.x[0, -1], 2 / 3, atol=1e-9)


@pytest.mark.slow
def test_a_second_process_loads_the_compiled_code_from_the_disk_cache(tmp_path):
    script = (
        "import balsi, json; from support.kernel_blocks import bouncing_ball\n"
        "balsi.simulate(bouncing_ball(0.8), [1.0, 0.0], 1.0, backend='compiled')\n"
        "import sys; mod = [m for n, m in sys.modules.items() if n.startswith('balsi_kernel_diagram')][0]\n"
        "print(json.dumps([f.cache_hits for f in (mod.cv_rhs, mod.cv_root, mod.cv_outputs)]))\n"
    )
    tests_dir = Path(__file__).resolve().parents[1]
    env = {"BALSI_CACHE_DIR": str(tmp_path), "PYTHONPATH": f"{tests_dir}:{Path(balsi.__file__).parents[1]}",
           "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
            for _ in range(2)]
    first, second = (eval(r.stdout.strip().splitlines()[-1]) for r in runs)  # noqa: S307 - our own JSON list
    assert first == [0, 0, 0]   # the shape's callbacks compiled in the first process
    assert second == [1, 1, 1]  # loaded from the cache in the second


def _lag(held: bool):  # type: ignore[no-untyped-def]
    """x' = (u - x) / 0.5 and a held counter k that the timed event 'tick' increments."""
    from balsi.core import BlockKernel, HybridIOSystem

    tick = TimedEvent("tick", lambda t, x, u, p: math.floor(t / 0.3 + 1e-9) * 0.3 + 0.3,
                      lambda t, x, u, p: [x[0], x[1] + 1.0])
    return HybridIOSystem(
        lambda t, x, u, p: np.array([(u[0] - x[0]) / 0.5, 0.0]), None, inputs=["u"], states=["x", "k"],
        outputs=["x", "k"], name="lag", events=[tick], held_states=["x"] if held else ["k"], feedthrough=False,
        kernel=BlockKernel(derivative="support.kernel_blocks:lag_derivative_and_held", params=[0.5]),
    )


def test_held_states_are_kept_out_of_cvode_and_still_reset():
    from balsi.hybrid.compiled.fuse import fuse
    from balsi.hybrid.routing import FlatDiagram

    lag = _lag(held=False)
    assert fuse(FlatDiagram(lag, {}, 0.0), {}, ()).continuous.tolist() == [0]  # k is not integrated
    grid = np.linspace(0.0, 1.0, 11)
    comp = balsi.simulate(lag, [0.0, 0.0], 1.0, inputs=[1.0], t_eval=grid, backend="compiled")
    np.testing.assert_allclose(comp.x[0], 1.0 - np.exp(-2.0 * comp.t), atol=1e-8)  # x = 1 - exp(-t/0.5)
    np.testing.assert_array_equal(comp.x[1, comp.t == 1.0][-1:], [3.0])  # ticks at 0.3, 0.6, 0.9
    np.testing.assert_array_equal(comp.x[1, comp.t < 0.3], 0.0)


def test_a_held_state_that_moves_is_refused_by_name():
    lag = _lag(held=True)  # x is declared held but its derivative is (u - x) / 0.5
    for backend in ("compiled", "python"):  # neither integrates held states, so neither would move it
        with pytest.raises(InvalidArgumentError, match=r"block 'lag': held state 'x' has derivative 2 at t=0"):
            balsi.simulate(lag, [0.0, 0.0], 1.0, inputs=[1.0], backend=backend)
