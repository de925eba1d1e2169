"""equations_kernel parses and generates an equations module's code once per process."""

from __future__ import annotations

import importlib

import pytest

from balsi.models import kernels

from support.parse_counter import counted_parses


@pytest.fixture
def counted(monkeypatch):  # type: ignore[no-untyped-def]
    yield from counted_parses(monkeypatch)


def test_equations_kernel_generates_once(counted):  # type: ignore[no-untyped-def]
    first = kernels.equations_kernel("balsi.models.pendulum_equations", [1.0])
    second = kernels.equations_kernel("balsi.models.pendulum_equations", [2.0])
    assert len(counted) == 1
    assert first.mass_and_bias == second.mass_and_bias
    assert second.constants.tolist() == [2.0]  # the constants are not part of the cached code


def test_equations_kernel_follows_new_functions(counted, monkeypatch):  # type: ignore[no-untyped-def]
    module = importlib.import_module("balsi.models.pendulum_equations")
    kernels.equations_kernel("balsi.models.pendulum_equations")
    # A module whose functions changed (a reload, an edit in a notebook) is generated again.
    monkeypatch.setattr(module, "FUNCTIONS", tuple(reversed(module.FUNCTIONS)))
    kernels.equations_kernel("balsi.models.pendulum_equations")
    assert len(counted) == 2
