"""compiled_name parses and generates a module once per process, functions, arguments and cache folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from balsi.core.equations import compiled_name, equation
from balsi.core.kernels import kernel_cache_dir

from support.parse_counter import counted_parses


@equation(y=("N",))
def scaled(x, y):  # type: ignore[no-untyped-def]
    for i in range(N):  # noqa: F821 - a dimension, inlined by the generator
        y[i] = 2.0 * x[i]


@equation(y=("N",))
def shifted(x, y):  # type: ignore[no-untyped-def]
    for i in range(N):  # noqa: F821
        y[i] = x[i] + 1.0


@pytest.fixture
def parses(monkeypatch, tmp_path):  # type: ignore[no-untyped-def]
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path / "first"))  # the modules land in a scratch folder
    yield from counted_parses(monkeypatch)


def _file(name: str) -> Path:
    return kernel_cache_dir() / f"{name}.py"


def test_the_same_module_is_named_once(parses):  # type: ignore[no-untyped-def]
    first = compiled_name([scaled], "cache_test", {"N": 2})
    assert compiled_name([scaled], "cache_test", {"N": 2}) == first and len(parses) == 1
    assert "2.0 * x[i]" in _file(first).read_text()
    # other dimensions, other functions: other modules, each generated
    other = compiled_name([scaled], "cache_test", {"N": 3})
    third = compiled_name([shifted], "cache_test", {"N": 2})
    assert len({first, other, third}) == 3 and len(parses) == 3
    assert "range(3)" in _file(other).read_text() and "x[i] + 1.0" in _file(third).read_text()


def test_another_cache_folder_gets_the_module_written_there(parses, tmp_path, monkeypatch):  # type: ignore[no-untyped-def]
    name = compiled_name([scaled], "cache_test", {"N": 2})
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    assert compiled_name([scaled], "cache_test", {"N": 2}) == name and len(parses) == 2
    assert (tmp_path / "kernels" / f"{name}.py").is_file()


def test_unhashable_constants_are_generated_every_time(parses):  # type: ignore[no-untyped-def]
    a = compiled_name([scaled], "cache_test", {"N": 2, "unused": [1, 2]})
    b = compiled_name([scaled], "cache_test", {"N": 2, "unused": [1, 2]})
    assert a == b and len(parses) == 2
