"""``balsi run`` says, once and under its own label, that it compiles a new loop shape (not with --quiet)."""

from __future__ import annotations

import dataclasses

import pytest

from balsi.cli.main import main
from balsi.hybrid import backends


@pytest.fixture
def shape_looks_new(monkeypatch):  # type: ignore[no-untyped-def]
    """The readiness check reports the (cached) shape as new, so the notice fires without a real compile."""
    real = backends.readiness

    def new(*args, **kwargs):  # type: ignore[no-untyped-def]
        ready = real(*args, **kwargs)
        return dataclasses.replace(ready, compiled=False, estimate=7.0) if ready.compilable else ready

    monkeypatch.setattr(backends, "readiness", new)


@pytest.mark.parametrize("quiet", [False, True])
def test_balsi_run_says_it_compiles_a_new_shape_once(tmp_path, capsys, shape_looks_new, quiet):
    args = ["run", "pendulum", "--out", str(tmp_path / "out"), "--set", "simulation.backend=compiled",
            "--set", "simulation.horizon=0.5"] + (["--quiet"] if quiet else [])
    assert main(args) == 0
    err = capsys.readouterr().err
    said = "balsi run pendulum: compiling the loop for this shape once (~7 s, cached in "
    assert err.count(said) == (0 if quiet else 1), err
    assert err.count("compiling the loop") == (0 if quiet else 1)
