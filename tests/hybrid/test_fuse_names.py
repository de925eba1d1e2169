"""The fused module's name is made once per source in a process, and is kernel_module's name."""

from __future__ import annotations

import pytest

import balsi
from balsi.core import kernels as core_kernels
from balsi.hybrid.compiled import fuse as fuse_mod
from balsi.hybrid.routing import FlatDiagram

from support.kernel_blocks import bouncing_ball


def test_a_shape_is_stamped_once_and_a_new_source_again(monkeypatch: pytest.MonkeyPatch) -> None:
    ball = bouncing_ball(0.8)
    balsi.simulate(ball, [1.0, 0.0], 0.5, backend="compiled")  # compiled (or loaded) and imported
    plan = fuse_mod.plan_fuse(FlatDiagram(ball), {}, ())
    # the name is the one the core's own stamping gives that source
    assert plan.name == core_kernels.stamped_module(plan.source, plan.stem)[0]
    fused_before = fuse_mod.fuse(FlatDiagram(ball), {}, (), plan)

    calls: list[str] = []
    real = core_kernels.stamped_module

    def counting(source: str, stem: str) -> tuple[str, str]:
        calls.append(stem)
        return real(source, stem)

    def no_import(*args: object, **kwargs: object) -> str:
        raise AssertionError("an imported module was written and imported again")

    monkeypatch.setattr(fuse_mod, "stamped_module", counting)
    monkeypatch.setattr(fuse_mod, "kernel_module", no_import)
    again = fuse_mod.plan_fuse(FlatDiagram(ball), {}, ())
    fused = fuse_mod.fuse(FlatDiagram(ball), {}, (), again)
    assert calls == [] and again.name == plan.name and fused.module is fused_before.module
    # a run on the same shape goes through the same path and agrees with the analytic first impact
    res = balsi.simulate(ball, [1.0, 0.0], 0.5, backend="compiled")
    assert calls == [] and res.stats["backend"] == "compiled"
    assert abs(res.events[0].t - (2 / 9.81) ** 0.5) < 1e-9

    # another source is stamped (never taken for a known one)
    other = fuse_mod._module_name(plan.source + "\n# another shape\n", plan.stem)
    assert calls == [plan.stem] and other != plan.name
    assert other == real(plan.source + "\n# another shape\n", plan.stem)[0]
