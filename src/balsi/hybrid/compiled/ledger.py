"""Which fused diagram shapes are compiled on this machine, and what compiling one cost.

numba compiles a fused module (:mod:`balsi.hybrid.compiled.fuse`) once per diagram shape and
caches the machine code on disk beside the module's source, in
:func:`~balsi.core.kernels.kernel_cache_dir`. After the first run of a shape on the compiled
backend, a small record ``<module>.compiled.json`` next to the source notes that the shape is
compiled and how long its compilation took (CPU and wall-clock seconds, and the number of
states). The backend choice reads it: ``backend="auto"`` runs a shape compiled only when it
is compiled already (one run never repays a compilation), and a study compiles a new shape
ahead of its runs only when its expected work repays the estimated compile time. The estimate
of a shape never compiled here follows the shapes compiled on this machine: a fixed cost plus
a cost per state, fitted to them (a new shape compiles its glue and the kernels of blocks new to
the machine, a few seconds, growing slowly with its size), or the median cost per state where
they do not span two sizes; :data:`DEFAULT_COMPILE_SECONDS_PER_STATE` per state before any.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import nnls

from ...core.errors import OutputError
from ...core.files import atomic_write_text
from ...core.kernels import kernel_cache_dir

__all__ = ["is_compiled", "record_compile", "compile_estimate", "record_of", "DEFAULT_COMPILE_SECONDS_PER_STATE",
           "RECORD_SUFFIX"]

#: Suffix of the record written beside a compiled module's source.
RECORD_SUFFIX = ".compiled.json"
#: Compile time per state [CPU s] assumed before any shape was compiled on this machine: on the
#: high side, so that a first study does not compile where it does not pay. On an empty cache a
#: first shape also compiles the library kernels it uses (measured with
#: ``benchmarks/bench_cold.py``: about 0.35 s per state for the pendulum's 19 states, 0.18 for the
#: paper's 49, 0.1 for three-link's 190, whose rigid-body kernels are most of it); a later shape
#: of compiled blocks costs a few seconds, whatever its number of states.
DEFAULT_COMPILE_SECONDS_PER_STATE = 1.0


_KNOWN: set[tuple[str, str]] = set()  # (cache folder, module) found compiled in this process


def _numba_cache(source: Path) -> Path:
    """The folder numba caches the functions of the module file ``source`` in: under
    ``NUMBA_CACHE_DIR`` when that is set, else the ``__pycache__`` beside it."""
    from numba.core import caching, config

    folder = getattr(config, "CACHE_DIR", "")  # set by numba from NUMBA_CACHE_DIR
    if folder:
        return Path(folder) / caching.UserProvidedCacheLocator.get_suitable_cache_subpath(str(source))
    return source.parent / "__pycache__"


def _record_path(module: str) -> Path:
    return kernel_cache_dir() / f"{module}{RECORD_SUFFIX}"


def record_of(module: str) -> dict[str, Any] | None:
    """The compile record of a fused module, or None (never compiled here, or unreadable).

    Parameters
    ----------
    module : str
        The fused module's name.

    Examples
    --------
    >>> record_of("balsi_kernel_diagram_never_made") is None
    True
    """
    try:
        record = json.loads(_record_path(module).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def is_compiled(module: str) -> bool:
    """Whether the fused module is compiled on this machine: its record and numba's cache index
    of its functions are both there (a cleared numba cache makes the shape new again).

    Examples
    --------
    >>> is_compiled("balsi_kernel_diagram_never_made")
    False
    """
    key = (str(kernel_cache_dir()), module)
    if key in _KNOWN:
        return True
    if record_of(module) is None:
        return False
    if any(_numba_cache(kernel_cache_dir() / f"{module}.py").glob(f"{module}.*.nbi")):
        _KNOWN.add(key)  # compiled stays compiled for this process: no more file system calls per run
        return True
    return False


def record_compile(module: str, nx: int, cpu: float, wall: float) -> None:
    """Note that ``module`` (a diagram of ``nx`` states) is compiled, and what it cost.

    Parameters
    ----------
    module : str
        The fused module's name.
    nx : int
        Its diagram's number of states.
    cpu, wall : float
        Seconds of CPU and wall-clock time the compilation took.
    """
    text = json.dumps({"module": module, "nx": int(nx), "cpu": round(float(cpu), 3), "wall": round(float(wall), 3)})
    try:
        kernel_cache_dir().mkdir(parents=True, exist_ok=True)
        atomic_write_text(_record_path(module), text + "\n")
    except (OSError, OutputError):  # a read-only cache: the shape is then estimated again next time, nothing worse
        pass


def compile_estimate(nx: int) -> tuple[float, str]:
    """The expected CPU seconds of compiling a new shape of ``nx`` states, and where it comes from.

    With records of shapes of at least two sizes, the line a + b·nx (a, b ≥ 0) fitted to them by
    least squares; with one size, their median cost per state times ``nx``; before any,
    :data:`DEFAULT_COMPILE_SECONDS_PER_STATE` times ``nx``.

    Examples
    --------
    >>> seconds, basis = compile_estimate(10)
    >>> seconds > 0
    True
    """
    sizes, costs = [], []
    folder = kernel_cache_dir()
    for path in sorted(folder.glob(f"*{RECORD_SUFFIX}"))[:200] if folder.is_dir() else []:
        record = record_of(path.name[: -len(RECORD_SUFFIX)])
        try:
            if record is not None and record["nx"] > 0 and record["cpu"] > 0:
                sizes.append(int(record["nx"]))
                costs.append(float(record["cpu"]))
        except (KeyError, TypeError, ValueError):
            continue
    if not sizes:
        return DEFAULT_COMPILE_SECONDS_PER_STATE * nx, "no shape compiled on this machine yet: a default per state"
    basis = f"the shapes compiled on this machine ({len(sizes)})"
    if len(set(sizes)) < 2:
        return statistics.median(c / n for c, n in zip(costs, sizes)) * nx, basis
    (fixed, per_state), _ = nnls(np.column_stack([np.ones(len(sizes)), sizes]).astype(float), np.array(costs))
    return float(fixed + per_state * nx), basis
