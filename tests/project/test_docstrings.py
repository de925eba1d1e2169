"""Every public name is documented with its parameters and an example, and the examples run.

Public names are those in ``__all__`` of :mod:`balsi` and of every subpackage. A callable
with parameters needs a numpydoc ``Parameters`` section (classes: in the class docstring)
and every callable an ``Examples`` section. The examples of every module run as doctests.
"""

import doctest
import importlib
import inspect
import pkgutil

import pytest

import balsi

SUBPACKAGES = ["balsi"] + [f"balsi.{m.name}" for m in pkgutil.iter_modules(balsi.__path__) if m.ispkg]
MODULES = sorted(
    {name for _, name, _ in pkgutil.walk_packages(balsi.__path__, "balsi.")} - {"balsi.__main__"}
)


def public_callables():
    seen = {}
    for pkg_name in SUBPACKAGES:
        pkg = importlib.import_module(pkg_name)
        for name in getattr(pkg, "__all__", []):
            obj = getattr(pkg, name)
            if callable(obj) and id(obj) not in seen:
                seen[id(obj)] = (f"{pkg_name}.{name}", obj)
    return sorted(seen.values())


def _takes_parameters(obj):
    target = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and target is object.__init__:
        return False
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return False
    names = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        return False  # exceptions take the message
    return bool(names) and not all(p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in names)


@pytest.mark.parametrize("qualname, obj", public_callables(), ids=lambda v: v if isinstance(v, str) else "")
def test_public_name_is_documented(qualname, obj):
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{qualname} has no docstring"
    assert "Examples\n--------" in doc, f"{qualname}: no Examples section"
    if _takes_parameters(obj):
        assert "Parameters\n----------" in doc, f"{qualname}: no Parameters section"


# The command modules' examples run whole commands (over 10 s each on 2 cores).
_SLOW_EXAMPLES = {"balsi.cli.tune", "balsi.cli.compare"}


@pytest.mark.parametrize(
    "name", [pytest.param(m, marks=pytest.mark.slow) if m in _SLOW_EXAMPLES else m for m in MODULES]
)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0
