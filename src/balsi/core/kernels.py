"""Compiled kernels of blocks: the protocol the compiled simulation backend reads.

A block opts in to the compiled backend of :func:`balsi.simulate` by giving a
:class:`BlockKernel`: the names of numba-compiled functions that compute exactly what
the block's Python callbacks compute, and the parameter vector they read. The backend
fuses the kernels of every block of a diagram into one compiled right-hand side, so the
integrator runs between events without calling Python. Kernel signatures (all arrays
1-D float64; ``p`` is :attr:`BlockKernel.params`)::

    output(t, x, u, p, y)        # write the block's outputs into y
    derivative(t, x, u, p, dx)   # write the block's state derivative into dx
    guard(t, x, u, p) -> float   # one per StateEvent of the block, in declaration order

The functions are named ``"package.module:function"`` and must be module-level
``numba.njit(cache=True)`` functions, so the fused code can import them and numba can
cache the compiled result on disk. A kernel that composes other kernels (a controller
that evaluates its model's mass matrix, say) can write its own small module with
:func:`kernel_module`. Resets, initializers and timed events stay in Python: they run a
handful of times per simulation. For speed, mark small kernels ``inline="always"`` (numba
then compiles them into the fused code instead of calling them) and take scratch arrays
from :mod:`balsi.core.scratch_kernels` rather than ``np.empty``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.abc
import importlib.util
import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidArgumentError, MissingDependencyError

__all__ = [
    "BlockKernel",
    "kernel_module",
    "stamped_module",
    "kernel_cache_dir",
    "require_numba",
    "numba_available",
    "dependency_stamp",
    "check_function_name",
]

#: The prefix of the module names written by :func:`kernel_module`.
GENERATED_PREFIX = "balsi_kernel_"


@dataclasses.dataclass(frozen=True)
class BlockKernel:
    """The compiled form of one block.

    Parameters
    ----------
    output : str or None
        ``"module:function"`` computing the outputs; None: the outputs are the state.
    derivative : str or None
        ``"module:function"`` computing the state derivative; None for a static block.
    guards : tuple of str
        One ``"module:function"`` per :class:`~balsi.core.StateEvent` of the block.
    params : ndarray
        The float64 vector passed to every function as ``p``.

    Examples
    --------
    >>> k = BlockKernel(output="balsi.core.kernels:_identity_output", params=[1.0, 2.0])
    >>> k.params
    array([1., 2.])
    """

    output: str | None = None
    derivative: str | None = None
    guards: tuple[str, ...] = ()
    params: Any = dataclasses.field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        for role in ("output", "derivative"):
            check_function_name(getattr(self, role), f"BlockKernel {role}", optional=True)
        object.__setattr__(self, "guards", tuple(self.guards))
        for k, g in enumerate(self.guards):
            check_function_name(g, f"BlockKernel guards[{k}]", optional=False)
        p = np.array(self.params, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(p)):
            raise InvalidArgumentError(f"BlockKernel params must be finite, got {p.tolist()}")
        p.setflags(write=False)
        object.__setattr__(self, "params", p)


def check_function_name(name: Any, role: str, *, optional: bool) -> None:
    """Check that ``name`` is a ``'module:function'`` reference (or None, if ``optional``).

    Parameters
    ----------
    name : Any
        The reference to check.
    role : str
        What it is, for the error message.
    optional : bool
        Whether None is allowed.

    Raises
    ------
    InvalidArgumentError
        If ``name`` is not of the form ``'module:function'``.

    Examples
    --------
    >>> check_function_name("mypackage.kernels:mass", "mass", optional=False)
    >>> check_function_name("no_colon", "mass", optional=False)
    Traceback (most recent call last):
    ...
    balsi.core.errors.InvalidArgumentError: mass must be 'module:function', got 'no_colon'
    """
    if name is None and optional:
        return
    if not isinstance(name, str) or name.count(":") != 1 or not all(name.split(":")):
        raise InvalidArgumentError(f"{role} must be 'module:function', got {name!r}")


def numba_available() -> bool:
    """Whether numba can be imported (the compiled backend needs it).

    Examples
    --------
    >>> isinstance(numba_available(), bool)
    True
    """
    return importlib.util.find_spec("numba") is not None


def require_numba() -> Any:
    """Import and return numba, or raise :class:`~balsi.core.MissingDependencyError`.

    Examples
    --------
    >>> require_numba().__name__
    'numba'
    """
    try:
        import numba
    except ImportError as exc:  # pragma: no cover - numba is a dependency
        raise MissingDependencyError(
            "the compiled backend needs numba: pip install numba (or use backend='python')"
        ) from exc
    return numba


def kernel_cache_dir() -> Path:
    """Where generated kernel modules (and numba's cache of them) live.

    ``$BALSI_CACHE_DIR/kernels``, else ``$XDG_CACHE_HOME/balsi/kernels`` or
    ``~/.cache/balsi/kernels``.

    Examples
    --------
    >>> kernel_cache_dir().name
    'kernels'
    """
    env = os.environ.get("BALSI_CACHE_DIR")
    if env:
        root = Path(env)
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "balsi"
    return root / "kernels"


def kernel_module(source: str, stem: str, load: bool = True) -> str:
    """Write ``source`` as an importable module (named by its hash) and, by default, import it.

    The same source gives the same module in every process, so numba's on-disk cache
    (``cache=True``) of its functions is reused. numba keys that cache on the module's own
    file only, so the source is first stamped with :func:`dependency_stamp`: when a kernel
    it imports changes (a new balsi, say), the module gets a new name and is compiled
    afresh instead of running stale machine code. Returns the module name, for
    ``"name:function"`` references in a :class:`BlockKernel`; a written module is found by
    that name in any process (:func:`resolve`, ``import``), so a caller can name a kernel
    without importing numba and leave the import to whoever runs it.

    Parameters
    ----------
    source : str
        Python source of the module.
    stem : str
        A readable part of the name (letters, digits and underscores).
    load : bool, optional
        Import the module now (default), or only write it.

    Returns
    -------
    str
        The module's name.

    Examples
    --------
    >>> name = kernel_module("VALUE = 3\\n", "doc_example")
    >>> sys.modules[name].VALUE
    3
    """
    name, source = stamped_module(source, stem)
    if name in sys.modules:
        return name
    path = kernel_cache_dir() / f"{name}.py"
    if not path.is_file() or path.read_text() != source:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)  # atomic: a concurrent process sees the old file or the new one
    if load:
        importlib.import_module(name)
    return name


class _GeneratedModules(importlib.abc.MetaPathFinder):
    """Finds balsi's generated kernel modules by name in :func:`kernel_cache_dir`."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if not fullname.startswith(GENERATED_PREFIX) or "." in fullname:
            return None
        file = kernel_cache_dir() / f"{fullname}.py"
        return importlib.util.spec_from_file_location(fullname, file) if file.is_file() else None


if not any(isinstance(finder, _GeneratedModules) for finder in sys.meta_path):
    sys.meta_path.append(_GeneratedModules())


def stamped_module(source: str, stem: str) -> tuple[str, str]:
    """The name :func:`kernel_module` gives ``source``, and the stamped text it writes, without
    writing or importing anything (so a caller can ask whether that module is compiled yet).

    Parameters
    ----------
    source : str
        Python source of the module.
    stem : str
        A readable part of the name (letters, digits and underscores).

    Returns
    -------
    tuple of str
        The module's name and its stamped source.

    Examples
    --------
    >>> stamped_module("VALUE = 3\\n", "doc_example")[0] == kernel_module("VALUE = 3\\n", "doc_example")
    True
    """
    if not stem.isidentifier():
        raise InvalidArgumentError(f"stem must be an identifier, got {stem!r}")
    source = dependency_stamp(source) + source
    digest = hashlib.sha256(source.encode()).hexdigest()[:20]
    return f"{GENERATED_PREFIX}{stem}_{digest}", source


_IMPORTED = re.compile(r"^\s*from\s+([A-Za-z_][\w.]*)\s+import\b", re.MULTILINE)
_NOT_KERNELS = ("numba", "numpy", "__future__", "math", "llvmlite")


def dependency_stamp(source: str) -> str:
    """Comment lines with a hash of every module the source imports from.

    For a module of balsi itself, the hash covers all of balsi's kernel modules too
    (the ``*kernels*.py`` files and the compiled backend's), since they import each other.

    Parameters
    ----------
    source : str
        Python source of a generated kernel module.

    Returns
    -------
    str
        One ``# module: hash`` line per imported module, sorted.

    Examples
    --------
    >>> dependency_stamp("from balsi.core.kernels import resolve").startswith("# balsi.core.kernels: ")
    True
    """
    lines = []
    digests: dict[str, bytes] = {}  # balsi's modules share most of their files: stat each once
    for module in sorted(set(_IMPORTED.findall(source))):
        if module.split(".")[0] in _NOT_KERNELS:
            continue
        h = hashlib.sha256()
        for path in _module_files(module):
            if path not in digests:
                digests[path] = _file_digest(path)
            h.update(digests[path])
        lines.append(f"# {module}: {h.hexdigest()[:20]}\n")
    return "".join(lines)


# Digests by (path, mtime, size, inode): numba's own cache follows a file's mtime and size,
# and re-reading and hashing two dozen files on every run cost milliseconds.
_DIGESTS: dict[tuple[str, int, int, int], bytes] = {}
_FILES: dict[str, tuple[str, ...]] = {}


def _file_digest(path: str) -> bytes:
    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size, st.st_ino)
    digest = _DIGESTS.get(key)
    if digest is None:
        with open(path, "rb") as f:
            digest = _DIGESTS[key] = hashlib.sha256(f.read()).digest()
    return digest


def _module_files(module: str) -> tuple[str, ...]:
    files = _FILES.get(module)
    if files is None:
        files = _FILES[module] = tuple(str(p) for p in _find_module_files(module))
    return files


def _find_module_files(module: str) -> list[Path]:
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError) as exc:
        raise InvalidArgumentError(f"kernel module {module!r} cannot be found: {exc}") from exc
    if spec is None or spec.origin is None or not Path(spec.origin).is_file():
        raise InvalidArgumentError(f"kernel module {module!r} has no source file")
    files = [Path(spec.origin)]
    if module.split(".")[0] == "balsi":
        package = Path(__file__).resolve().parents[1]
        files += sorted(package.rglob("*kernels*.py")) + sorted((package / "hybrid" / "compiled").glob("*.py"))
    return files


def resolve(reference: str) -> Any:
    """The object a ``"module:function"`` reference names.

    Examples
    --------
    >>> resolve("balsi.core.kernels:resolve") is resolve
    True
    """
    module, _, attr = reference.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise InvalidArgumentError(f"kernel function {reference!r} cannot be imported: {exc}") from exc


def kernel_of(block: Any, params: Mapping[str, Any]) -> BlockKernel | None:
    """The block's :class:`BlockKernel` for the given parameters, or None.

    A block provides one through a ``compiled_kernel(params)`` method (or attribute
    callable) returning a :class:`BlockKernel` or None. The answer is kept on the block
    for the same parameters: a block's kernel must not change after it is built.

    Examples
    --------
    >>> kernel_of(object(), {}) is None
    True
    """
    make = getattr(block, "compiled_kernel", None)
    if make is None:
        return None
    try:
        key: Any = tuple(sorted(params.items()))
        hash(key)
    except TypeError:  # unhashable parameter values: ask the block every time
        key = None
    cached = getattr(block, "_kernel_cache", None)
    if key is not None and cached is not None and cached[0] == key:
        return cached[1]
    kernel = make(params)
    if kernel is not None and not isinstance(kernel, BlockKernel):
        raise InvalidArgumentError(
            f"{getattr(block, 'name', block)!r}: compiled_kernel must return a BlockKernel or None, "
            f"got {type(kernel).__name__}"
        )
    if key is not None:
        try:
            block._kernel_cache = (key, kernel)
        except AttributeError:  # a block that takes no attributes: no cache
            pass
    return kernel
