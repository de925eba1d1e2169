"""Counting how often the equations are parsed (the per-process name cache of balsi.core.equations)."""

from collections.abc import Iterator

from balsi.core import equations


def counted_parses(monkeypatch) -> Iterator[list[tuple]]:  # type: ignore[no-untyped-def]
    """For a fixture: the functions of every ``parse_all`` call, on an empty name cache (emptied again after)."""
    calls: list[tuple] = []
    real = equations.parse_all

    def counting(functions, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(tuple(functions))
        return real(functions, *args, **kwargs)

    monkeypatch.setattr(equations, "parse_all", counting)
    equations._cached_name.cache_clear()
    yield calls
    equations._cached_name.cache_clear()
