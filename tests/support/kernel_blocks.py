"""Blocks with compiled kernels written the way a user would (see balsi.core.kernels)."""

from __future__ import annotations

import numba
import numpy as np

from balsi.core import HybridIOSystem, StateEvent
from balsi.core.kernels import BlockKernel

G = 9.81


@numba.njit(cache=True)
def ball_derivative(t, x, u, p, dx):  # type: ignore[no-untyped-def]
    dx[0] = x[1]
    dx[1] = -p[0] - p[1] * x[1]


@numba.njit(cache=True)
def ball_impact(t, x, u, p):  # type: ignore[no-untyped-def]
    return -x[0]


def bouncing_ball(restitution: float = 0.8, drag: float = 0.0, *, with_kernel: bool = True) -> HybridIOSystem:
    """A ball with gravity and linear drag that bounces on the floor h = 0."""

    def upd(t, x, u, p):  # type: ignore[no-untyped-def]
        return np.array([x[1], -G - drag * x[1]])

    def reset(t, x, u, p):  # type: ignore[no-untyped-def]
        return np.array([0.0, -restitution * x[1]])

    impact = StateEvent("impact", lambda t, x, u, p: -x[0], reset, direction=1)
    kernel = BlockKernel(
        derivative="support.kernel_blocks:ball_derivative", guards=("support.kernel_blocks:ball_impact",),
        params=[G, drag],
    )
    return HybridIOSystem(
        upd, None, inputs=0, states=["h", "v"], outputs=["h", "v"], name="ball", events=[impact],
        feedthrough=False, kernel=kernel if with_kernel else None,
    )
