"""Held states on the Python path: carried beside the solver, not integrated by it."""

import math

import numpy as np

import balsi
from balsi.core import HybridIOSystem, TimedEvent


def _decay(n_held: int) -> HybridIOSystem:
    """x' = -x, and n_held constants that a timed event at t = 0.5 doubles."""
    double = TimedEvent("double", lambda t, x, u, p: 0.5 if t < 0.5 else math.inf,
                        lambda t, x, u, p: np.concatenate([x[:1], 2.0 * x[1:]]))
    return HybridIOSystem(
        lambda t, x, u, p: np.concatenate([-x[:1], np.zeros(n_held)]), None, inputs=0,
        states=["x"] + [f"k{i}" for i in range(n_held)], outputs=0, name="decay",
        events=[double], held_states=[f"k{i}" for i in range(n_held)],
    )


def test_held_states_do_not_loosen_the_step_control_of_the_others():
    # A solver's error norm averages over its components: 40 held states (whose error is zero)
    # would let the steps of x grow as if its tolerance were √41 times looser. The steps must be
    # those of x alone (to round-off in the step-size control, which the start's step guess,
    # made from the whole state, also moves).
    alone = balsi.simulate(_decay(0), [1.0], 3.0, rtol=1e-6, atol=1e-9)
    held = balsi.simulate(_decay(40), [1.0] + [1.0] * 40, 3.0, rtol=1e-6, atol=1e-9)
    assert held.stats["n_steps"] == alone.stats["n_steps"]
    np.testing.assert_allclose(held.t, alone.t, rtol=1e-5)
    for res in (alone, held):
        np.testing.assert_allclose(res.x[0], np.exp(-res.t), rtol=1e-6)


def test_held_states_keep_their_values_and_take_their_resets():
    res = balsi.simulate(_decay(3), [1.0, 1.0, 2.0, 3.0], 1.0, t_eval=np.linspace(0.0, 1.0, 11))
    before, after = res.t < 0.5, res.t > 0.5
    np.testing.assert_array_equal(res.x[1:, before], np.array([[1.0], [2.0], [3.0]]) * np.ones(before.sum()))
    np.testing.assert_array_equal(res.x[1:, after], np.array([[2.0], [4.0], [6.0]]) * np.ones(after.sum()))
    np.testing.assert_allclose(res.x[0], np.exp(-res.t), rtol=1e-8)
