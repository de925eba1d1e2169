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


@numba.njit(cache=True)
def ticks_derivative(t, x, u, p, dx):  # type: ignore[no-untyped-def]
    dx[0] = 2.0 * x[1]  # x = tau² with tau' = 1
    dx[1] = 1.0
    dx[2] = 0.0


@numba.njit(cache=True)
def ticks_guard(t, x, u, p):  # type: ignore[no-untyped-def]
    return -np.sin(np.pi * x[0])


def accelerating_ticks() -> HybridIOSystem:
    """A counter n of the upward crossings of -sin(pi x) with x = t²: at t_k = sqrt(2k - 1), ever
    closer but never accumulating; each reset leaves the guard on its crossing side."""

    def upd(t, x, u, p):  # type: ignore[no-untyped-def]
        return np.array([2.0 * x[1], 1.0, 0.0])

    tick = StateEvent("tick", lambda t, x, u, p: -np.sin(np.pi * x[0]),
                      lambda t, x, u, p: np.array([x[0], x[1], x[2] + 1.0]), direction=1)
    kernel = BlockKernel(derivative="support.kernel_blocks:ticks_derivative",
                         guards=("support.kernel_blocks:ticks_guard",))
    return HybridIOSystem(upd, None, inputs=0, states=["x", "tau", "n"], outputs=["x", "tau", "n"], name="ticks",
                          events=[tick], feedthrough=False, kernel=kernel)


def bouncing_ball(restitution: float = 0.8, drag: float = 0.0, *, with_kernel: bool = True,
                  extra_events: tuple = ()) -> HybridIOSystem:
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
        upd, None, inputs=0, states=["h", "v"], outputs=["h", "v"], name="ball", events=[impact, *extra_events],
        feedthrough=False, kernel=kernel if with_kernel else None,
    )


@numba.njit(cache=True)
def blowup_derivative(t, x, u, p, dx):  # type: ignore[no-untyped-def]
    dx[0] = x[0] * x[0]


def blowup() -> HybridIOSystem:
    """x' = x², which leaves every bound before t = 1/x(0)."""
    return HybridIOSystem(
        lambda t, x, u, p: np.array([x[0] ** 2]), None, inputs=0, states=["x"], outputs=["x"], name="blowup",
        feedthrough=False, kernel=BlockKernel(derivative="support.kernel_blocks:blowup_derivative"),
    )


@numba.njit(cache=True)
def lag_derivative(t, x, u, p, dx):  # type: ignore[no-untyped-def]
    dx[0] = (u[0] - x[0]) / p[0]


@numba.njit(cache=True)
def gain_output(t, x, u, p, y):  # type: ignore[no-untyped-def]
    y[0] = p[0] * (p[1] - u[0])


def lag_loop(tau: float = 0.5, gain: float = 2.0, setpoint: float = 1.0, *, kernel_on_gain: bool = True):  # type: ignore[no-untyped-def]
    """A first-order lag under proportional control: x' = (k (r − x) − x) / τ."""
    import control as ct

    lag = HybridIOSystem(
        lambda t, x, u, p: np.array([(u[0] - x[0]) / tau]), None, inputs=["u"], states=["x"], outputs=["x"],
        name="lag", feedthrough=False, kernel=BlockKernel(derivative="support.kernel_blocks:lag_derivative",
                                                          params=[tau]),
    )
    ctrl = HybridIOSystem(
        None, lambda t, x, u, p: np.array([gain * (setpoint - u[0])]), inputs=["x"], outputs=["u"], name="ctrl",
        feedthrough=True,
        kernel=BlockKernel(output="support.kernel_blocks:gain_output", params=[gain, setpoint])
        if kernel_on_gain else None,
    )
    return ct.interconnect([lag, ctrl], inputs=[], outputs=["x", "u"], name="loop")


@numba.njit(cache=True)
def level_guard(t, x, u, p):  # type: ignore[no-untyped-def]
    return x[0] - p[1]


def watched_filter(signal: str, tau: float, level: float) -> HybridIOSystem:
    """x' = (signal − x) / τ with an event when x rises through ``level`` (it counts them)."""

    def reset(t, x, u, p):  # type: ignore[no-untyped-def]
        return np.array([x[0], x[1] + 1.0])

    crossing = StateEvent("level", lambda t, x, u, p: x[0] - level, reset, direction=1)
    return HybridIOSystem(
        lambda t, x, u, p: np.array([(u[0] - x[0]) / tau, 0.0]), lambda t, x, u, p: x[:1],
        inputs=[signal], states=["x", "count"], outputs=["x_filtered"], name="filter", events=[crossing],
        held_states=["count"], feedthrough=False,
        kernel=BlockKernel(output="support.kernel_blocks:first_state", derivative="support.kernel_blocks:filter_pair",
                           guards=("support.kernel_blocks:level_guard",), params=[tau, level]),
    )


@numba.njit(cache=True)
def first_state(t, x, u, p, y):  # type: ignore[no-untyped-def]
    y[0] = x[0]


@numba.njit(cache=True)
def filter_pair(t, x, u, p, dx):  # type: ignore[no-untyped-def]
    dx[0] = (u[0] - x[0]) / p[0]
    dx[1] = 0.0


@numba.njit(cache=True)
def lag_derivative_and_held(t, x, u, p, dx):  # type: ignore[no-untyped-def]
    dx[0] = (u[0] - x[0]) / p[0]
    dx[1] = 0.0
