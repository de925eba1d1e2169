"""Block kernels as called library functions: compiled once each, shared by every diagram shape.

A kernel marked ``inline="always"`` is inlined by numba into every function that calls it:
numba types and lowers its body again in each caller, so a fused module that inlined the
blocks' kernels into its entry points (the CVODE callbacks, the outputs, the guards)
compiled the whole diagram several times over, and again for every new shape. The fused
module calls :func:`called` copies instead: ordinary (not inlined) dispatchers of the same
Python functions, which numba compiles once per signature and caches on disk beside the
kernel's own source.

numba links a callee's LLVM bitcode into each caller and optimises them together, but
LLVM's inliner leaves a large callee as a call, and a right-hand side made of calls lost
what inlining gave (one sin q for every block that needs it, no argument marshalling):
1.7 → 2.45 times one hand-written function. So each copy's function is marked
``alwaysinline`` in the bitcode that callers link: LLVM inlines it into the fused code,
and numba's own (much slower) typing and lowering of the kernel happens once per machine.
"""

from __future__ import annotations

from typing import Any

from ...core.kernels import require_numba, resolve

__all__ = ["called"]

_COPIES: dict[str, Any] = {}
_DISPATCHER: list[Any] = []


def _dispatcher_class() -> Any:
    """numba's CPU dispatcher, marking each overload ``alwaysinline`` for the callers that link it."""
    if not _DISPATCHER:
        from numba.core.registry import CPUDispatcher

        class Inlined(CPUDispatcher):
            # add_overload sees every overload, compiled here or loaded from numba's cache
            # (whose entry may have been written by the kernel's own dispatcher, without the mark)
            def add_overload(self, cres: Any) -> None:
                try:  # numba internals (checked on 0.68): without them the copy is only slower, not wrong
                    shared = cres.library._get_module_for_linking()  # the bitcode callers link in
                    shared.get_function(cres.fndesc.llvm_func_name).add_function_attribute("alwaysinline")
                except (AttributeError, NameError, KeyError):
                    pass
                super().add_overload(cres)

        _DISPATCHER.append(Inlined)
    return _DISPATCHER[0]


def called(reference: str) -> Any:
    """The not-inlined, disk-cached dispatcher of the kernel ``"module:function"``.

    Numba compiles it once per signature; LLVM inlines it into every compiled caller.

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
        require_numba()
        fn = resolve(reference)
        py_func = getattr(fn, "py_func", fn)
        copy = _dispatcher_class()(py_func=py_func, locals={}, targetoptions={"nopython": True})
        copy.enable_caching()
        _COPIES[reference] = copy
    return copy
