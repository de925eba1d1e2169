"""Stored closed-loop trajectories for tests: a dense solution and a block that replays it."""

from __future__ import annotations

import math

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from balsi.control import CertaintyEquivalenceController, ConstantReference, SinusoidalReference
from balsi.core import HybridIOSystem
from balsi.hybrid import FlatDiagram
from balsi.identify import FixedEstimate
from balsi.models import TwoLinkArm


class StoredTrajectory:
    """The arm under the CE controller with θ̂ = θ, solved once with a dense output."""

    def __init__(self, horizon: float, reference: str = "setpoint", arm: TwoLinkArm | None = None) -> None:
        self.arm = arm = TwoLinkArm() if arm is None else arm
        if reference == "setpoint":
            ref = ConstantReference([-math.pi / 2, 0.0])
        else:
            ref = SinusoidalReference([0.6, 0.9], [0.9, 1.7], [0.0, 1.0], [-1.2, 0.2])
        blocks = [arm.plant(name="arm"), ref, CertaintyEquivalenceController(arm),
                  FixedEstimate(arm.base_parameters(), arm.parameter_names)]
        sig = arm.signals
        outputs = sig["q"] + sig["qd"] + sig["tau"] + sig["e_q"] + sig["e_qd"]
        loop = ct.interconnect(blocks, inputs=[], outputs=outputs, check_unused=False)
        self.diagram = FlatDiagram(loop)
        u0 = np.zeros(0)
        self.solution = solve_ivp(
            lambda t, x: self.diagram.derivative(t, x, u0), (0.0, horizon), [0.0, math.pi / 6, -0.4, -0.1],
            method="DOP853", rtol=1e-13, atol=1e-14, dense_output=True,
        )
        self.horizon = horizon

    def signals(self, t: float) -> np.ndarray:
        """[q1, q2, qd1, qd2, tau1, tau2, e_q1, e_q2, e_qd1, e_qd2] at time t."""
        return self.diagram.outputs(t, self.solution.sol(t), np.zeros(0))

    def replay_block(self, name: str = "replay") -> HybridIOSystem:
        sig = self.arm.signals
        names = sig["q"] + sig["qd"] + sig["tau"] + sig["e_q"] + sig["e_qd"]
        return HybridIOSystem(
            None, lambda t, x, u, p: self.signals(t), inputs=[], outputs=names, name=name, feedthrough=False
        )
