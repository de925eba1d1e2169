"""The package's shape: its import graph, its layers, private names, function length, ``__all__``.

Every module of ``src/balsi`` is parsed with :mod:`ast` (nothing is imported, so an import that
only runs inside a function counts like one at the top: that is where circles hide). From the
parsed imports the test builds the graph of balsi modules and checks:

- (a) no circle: no two modules reach each other through imports;
- (b) no import runs back up the layers ``core → models → control → identify → hybrid → fmi →
  scenario → cases → plotting → analysis → cli`` (the package root and ``__main__`` on top): a
  module imports from its own layer or lower ones;
- (c) no module imports another module's private name (``from x import _y``, or ``x._y`` on an
  imported module);
- (d) no function body over 100 lines, its docstring aside;
- (e) every module has ``__all__``.

Imports under ``if TYPE_CHECKING:`` count too: a circle of types is still a circle to read.
Failures list the offenders by ``file:line``. What other branches are removing right now is
named in the allow-lists below, which must shrink to nothing.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

# The checkout's src/, found upwards from here (the file may move into a subfolder of tests/).
SRC = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file()) / "src"
PACKAGE = "balsi"

# Lowest first. The package root and ``__main__`` sit above all of them.
LAYERS = (
    "core",
    "models",
    "control",
    "identify",
    "hybrid",
    "fmi",
    "scenario",
    "cases",
    "plotting",
    "analysis",
    "cli",
)
TOP = len(LAYERS)
MAX_BODY_LINES = 100

# Circles allowed by name while a branch removes them: none is left. An entry that no longer
# occurs makes test_allow_list_is_not_stale fail, so none can outlive its reason.
ALLOWED_CIRCLES: frozenset[frozenset[str]] = frozenset()


@dataclass(frozen=True)
class Module:
    """One parsed source file."""

    name: str  # dotted, e.g. "balsi.fmi.export"; a package is named by its __init__
    path: Path
    tree: ast.Module
    is_package: bool

    @property
    def where(self) -> str:
        return str(self.path.relative_to(SRC))

    @property
    def package(self) -> str:
        """The package that relative imports start from."""
        return self.name if self.is_package else self.name.rpartition(".")[0]


@dataclass(frozen=True)
class Edge:
    """An import of balsi module ``target`` by ``source`` at ``line``."""

    source: str
    target: str
    line: int
    names: tuple[str, ...]  # what a ``from … import`` takes (empty for ``import x``)


def _parse_all() -> dict[str, Module]:
    modules = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        name = ".".join(parts)
        modules[name] = Module(name, path, ast.parse(path.read_text(), str(path)), is_package)
    return modules


MODULES = _parse_all()


def _resolve_from(module: Module, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.package.split(".")
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _known(name: str) -> str | None:
    """The balsi module that ``name`` names, or the closest enclosing one (``None`` if outside)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _edges_of(module: Module) -> list[Edge]:
    edges = []
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _known(alias.name)
                if target is not None:
                    edges.append(Edge(module.name, target, node.lineno, ()))
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, node)
            if _known(base) is None:
                continue
            plain = []
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in MODULES:  # ``from pkg import submodule``
                    edges.append(Edge(module.name, sub, node.lineno, ()))
                else:
                    plain.append(alias.name)
            if plain:
                edges.append(Edge(module.name, _known(base) or base, node.lineno, tuple(plain)))
    return edges


EDGES = [edge for module in MODULES.values() for edge in _edges_of(module)]


def _layer(name: str) -> int:
    parts = name.split(".")
    if len(parts) == 1 or parts[1] == "__main__":
        return TOP
    return LAYERS.index(parts[1])


def _where(edge: Edge) -> str:
    return f"{MODULES[edge.source].where}:{edge.line}"


def _strongly_connected(nodes: list[str], succ: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative (the graph is small, but recursion depth is not ours to spend)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(sorted(succ[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    components.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(succ[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return components


def cycles() -> dict[frozenset[str], str]:
    """Every circle (its modules) with a description: its modules and the imports that close it."""
    succ: dict[str, set[str]] = {name: set() for name in MODULES}
    for edge in EDGES:
        if edge.target != edge.source:
            succ[edge.source].add(edge.target)
    found = {}
    for component in _strongly_connected(sorted(MODULES), succ):
        if len(component) < 2:
            continue
        members = set(component)
        inside = sorted(
            (_where(e), e.target) for e in EDGES if e.source in members and e.target in members
        )
        lines = "\n".join(f"    {where} imports {target}" for where, target in inside)
        found[frozenset(component)] = f"circle of {len(component)} modules: {', '.join(component)}\n{lines}"
    return found


def backward_imports() -> list[str]:
    return sorted(
        f"{_where(e)}: {e.source} ({_layer_name(e.source)}) imports {e.target} ({_layer_name(e.target)})"
        for e in EDGES
        if _layer(e.target) > _layer(e.source)
    )


def _layer_name(name: str) -> str:
    layer = _layer(name)
    return "top" if layer == TOP else LAYERS[layer]


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_aliases(module: Module) -> dict[str, str]:
    """Local names bound to balsi modules (``import balsi.x as m``, ``from balsi import x``)."""
    aliases = {}
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and alias.name in MODULES:
                    aliases[alias.asname] = alias.name
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, node)
            for alias in node.names:
                if f"{base}.{alias.name}" in MODULES:
                    aliases[alias.asname or alias.name] = f"{base}.{alias.name}"
    return aliases


def private_imports() -> dict[tuple[str, str], list[str]]:
    """``(importer, module.name)`` -> where, for every private name taken from another module."""
    found: dict[tuple[str, str], list[str]] = {}
    for edge in EDGES:
        for name in edge.names:
            if _is_private(name) and edge.target != edge.source:
                found.setdefault((edge.source, f"{edge.target}.{name}"), []).append(
                    f"{_where(edge)}: {edge.source} imports {edge.target}.{name}"
                )
    for module in MODULES.values():
        aliases = _module_aliases(module)
        for node in ast.walk(module.tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and _is_private(node.attr)
            ):
                target = f"{aliases[node.value.id]}.{node.attr}"
                found.setdefault((module.name, target), []).append(
                    f"{module.where}:{node.lineno}: {module.name} reads {target}"
                )
    return found


def _body_lines(func: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = func.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        if isinstance(body[0].value.value, str):
            body = body[1:]
    if not body:
        return 0
    return (body[-1].end_lineno or body[-1].lineno) - body[0].lineno + 1


def _functions(tree: ast.AST, prefix: str = ""):
    """(qualified name, node) of every function, methods and nested functions included."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield f"{prefix}{node.name}", node
            yield from _functions(node, f"{prefix}{node.name}.")
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, f"{prefix}{node.name}.")
        else:
            yield from _functions(node, prefix)


def long_functions() -> dict[str, str]:
    """``path:qualname`` → the offender's description, for every body over the limit."""
    found = {}
    for module in MODULES.values():
        for qualname, func in _functions(module.tree):
            lines = _body_lines(func)
            if lines > MAX_BODY_LINES:
                key = f"{module.where}:{qualname}"
                found[key] = f"{module.where}:{func.lineno}: {qualname} has {lines} lines"
    return found


def _has_all(tree: ast.Module) -> bool:
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        else:
            continue
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return True
    return False


def modules_without_all() -> list[str]:
    return sorted(f"{m.where}:1" for m in MODULES.values() if not _has_all(m.tree))


def _report(what: str, offenders: list[str]) -> str:
    return f"{len(offenders)} {what}:\n" + "\n".join(offenders)


# --- the rules ---------------------------------------------------------------------------------


def test_no_import_circles():
    found = cycles()
    offenders = sorted(text for members, text in found.items() if members not in ALLOWED_CIRCLES)
    assert not offenders, _report("import circles", offenders)


def test_no_import_runs_back_up_a_layer():
    found = backward_imports()
    assert not found, _report("imports that run up the layers", found)


def test_no_import_of_a_private_name():
    offenders = sorted(w for where in private_imports().values() for w in where)
    assert not offenders, _report("imports of another module's private names", offenders)


def test_no_function_over_100_lines():
    found = long_functions()
    offenders = [found[k] for k in sorted(found)]
    assert not offenders, _report(f"functions over {MAX_BODY_LINES} lines", offenders)


def test_allow_list_is_not_stale():
    """An allowed offender that is gone (fixed, renamed) must leave the allow-list."""
    stale = sorted(", ".join(sorted(c)) for c in ALLOWED_CIRCLES - set(cycles()))
    assert not stale, _report("allow-listed offenders that no longer occur (remove them from the allow-list)", stale)


def test_every_module_has_all():
    found = modules_without_all()
    assert not found, _report("modules without __all__", found)


def test_the_version_has_one_home():
    """One module assigns ``__version__``, and the build reads the version from it."""
    import tomllib

    homes = sorted(
        f"{m.where}:{node.lineno}"
        for m in MODULES.values()
        for node in m.tree.body
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__version__" for t in node.targets)
    )
    assert homes == ["balsi/core/version.py:5"], homes
    project = tomllib.loads((SRC.parent / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "balsi.core.version.__version__"}


#: Test folders beside the layers: the worked example's tests and the project's own (docs,
#: layout, install); ``support`` holds the shared helpers, ``golden`` the stored runs.
TEST_FOLDERS = (*LAYERS, "project")


def test_tests_mirror_the_package():
    """Every test module sits in the folder of the layer it tests, and basenames are unique."""
    tests = SRC.parent / "tests"
    misplaced = sorted(str(p.relative_to(tests)) for p in tests.rglob("test_*.py")
                       if p.parent.name not in TEST_FOLDERS or p.parent.parent != tests)
    assert not misplaced, _report("test modules outside tests/<layer>/", misplaced)
    names = [p.name for p in tests.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted({n for n in names if names.count(n) > 1})


# --- the checker itself, on small sources whose answer is known --------------------------------


def test_the_cycle_finder_finds_a_known_circle():
    succ = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    components = _strongly_connected(sorted(succ), succ)
    assert sorted(components) == [["a", "b", "c"], ["d"], ["e"]]


@pytest.mark.parametrize(
    "source, expected",
    [
        ('def f():\n    """Doc\n\n    more."""\n' + "    x = 1\n" * 100, 100),
        ('def f():\n    """Doc."""\n' + "    x = 1\n" * 101, 101),
        ("def f():\n" + "    x = 1\n" * 3, 3),
    ],
)
def test_body_length_leaves_the_docstring_out(source, expected):
    func = ast.parse(source).body[0]
    assert isinstance(func, ast.FunctionDef)
    assert _body_lines(func) == expected


def test_relative_imports_resolve_against_the_package():
    module = Module("balsi.fmi.export", SRC / "balsi/fmi/export.py", ast.parse(""), False)
    node = ast.parse("from ..cases.paper import x").body[0]
    assert isinstance(node, ast.ImportFrom)
    assert _resolve_from(module, node) == "balsi.cases.paper"
    package = Module("balsi.fmi", SRC / "balsi/fmi/__init__.py", ast.parse(""), True)
    node = ast.parse("from .export import x").body[0]
    assert isinstance(node, ast.ImportFrom)
    assert _resolve_from(package, node) == "balsi.fmi.export"


def test_imports_inside_functions_and_of_submodules_are_edges():
    source = (
        "import numpy\n"
        "from . import errors\n"
        "def f():\n"
        "    from ..fmi import export\n"
        "    from ..hybrid.simulator import _METHODS, simulate\n"
    )
    module = Module("balsi.core.fake", SRC / "balsi/core/fake.py", ast.parse(source), False)
    edges = sorted((e.target, e.line, e.names) for e in _edges_of(module))
    assert edges == [
        ("balsi.core.errors", 2, ()),
        ("balsi.fmi.export", 4, ()),
        ("balsi.hybrid.simulator", 5, ("_METHODS", "simulate")),
    ]
    assert [_layer_name(t) for t, _, _ in edges] == ["core", "fmi", "hybrid"]
    assert _is_private("_METHODS") and not _is_private("__version__") and not _is_private("simulate")


def test_has_all_sees_plain_and_annotated_assignments():
    assert _has_all(ast.parse("__all__ = ['a']"))
    assert _has_all(ast.parse("__all__: list[str] = []"))
    assert not _has_all(ast.parse("def f():\n    __all__ = []"))
