"""Block kernels as called library functions: compiled once each, shared by every diagram shape.

A kernel marked ``inline="always"`` is inlined by numba into every function that calls it:
numba types and lowers its body again in each caller, so a fused module that calls the
blocks' kernels from its entry points (the CVODE callbacks, the outputs, the guards)
compiled the whole diagram several times over, and again for every new shape. The fused
module calls :func:`called` copies instead: ordinary (not inlined) dispatchers of the same
Python functions, which numba compiles once per signature and caches on disk beside the
kernel's own source. Their LLVM bitcode is linked into each caller and optimised with it,
so LLVM still inlines them there and the fused code runs as fast as before.
"""

from __future__ import annotations

from typing import Any

from ...core.kernels import require_numba, resolve

__all__ = ["called"]

_COPIES: dict[str, Any] = {}


def called(reference: str) -> Any:
    """The not-inlined, disk-cached dispatcher of the kernel ``"module:function"``.

    Parameters
    ----------
    reference : str
        A kernel function's ``"module:function"`` name.

    Returns
    -------
    numba dispatcher
        One per reference and process.

    Examples
    --------
    >>> called("balsi.hybrid.compiled.generic:never") is called("balsi.hybrid.compiled.generic:never")
    True
    """
    copy = _COPIES.get(reference)
    if copy is None:
        numba = require_numba()
        fn = resolve(reference)
        py_func = getattr(fn, "py_func", fn)
        copy = _COPIES[reference] = numba.njit(cache=True)(py_func)
    return copy
