"""``balsi.simulate`` tells every hybrid block of a diagram the run's tolerances, once per run."""

from __future__ import annotations

import control as ct
import numpy as np

import balsi
from balsi.core import HybridIOSystem


class _Listener(HybridIOSystem):
    """A first-order lag that records what the simulator tells it, and when."""

    def __init__(self, name: str, log: list) -> None:
        self.log = log

        def init(t0: float, x: np.ndarray, u: np.ndarray, params: object) -> np.ndarray:
            log.append((name, "initializer"))
            return x

        super().__init__(lambda t, x, u, p: -x + u, lambda t, x, u, p: x, inputs=["u"], outputs=[f"{name}_y"],
                         states=["x"], name=name, initializer=init, default_state=[1.0])
        self.tag = name

    def set_run_tolerances(self, rtol: object, atol: object) -> None:
        self.log.append((self.tag, rtol, atol))


def _nested(log: list) -> ct.InterconnectedSystem:
    inner = ct.interconnect([_Listener("a", log)], inputs=["u"], outputs=["a_y"], name="inner")
    return ct.interconnect([inner, _Listener("b", log)], connections=[["b.u", "inner.a_y"]],
                           inplist=["inner.u"], outlist=["b.b_y"], name="outer")


def test_every_block_hears_each_runs_tolerances_before_its_initializer() -> None:
    log: list = []
    system = _nested(log)
    balsi.simulate(system, None, 0.5, rtol=1e-6, atol=1e-8)
    assert log == [("a", 1e-6, 1e-8), ("b", 1e-6, 1e-8), ("a", "initializer"), ("b", "initializer")]
    log.clear()
    balsi.simulate(system, None, 0.5, rtol=1e-10, atol=(1e-12, 1e-9))  # a per-state atol, as given
    assert log[:2] == [("a", 1e-10, (1e-12, 1e-9)), ("b", 1e-10, (1e-12, 1e-9))]


def test_a_plain_block_ignores_them() -> None:
    lag = ct.nlsys(lambda t, x, u, p: -x, None, inputs=0, states=["x"], outputs=["x"], name="lag")
    res = balsi.simulate(lag, [1.0], 1.0, rtol=1e-10, atol=1e-12, t_eval=[0.0, 1.0])
    assert abs(res.states[0, -1] - np.exp(-1.0)) < 1e-8  # the analytic solution
