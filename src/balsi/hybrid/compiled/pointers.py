"""Reading a SUNDIALS serial N_Vector's data pointer from numba-compiled callbacks.

Calling ``N_VGetArrayPointer`` from a callback would make it uncachable (numba does not
cache code that holds ctypes functions), so the callbacks read the pointer from the
vector's structs: ``N_Vector -> content -> data``. The layout (``content`` first in the
generic vector; ``length``, ``own_data``, then ``data`` in the serial content) is
checked against ``N_VGetArrayPointer`` once per process by :func:`check_layout`.
"""

from __future__ import annotations

import ctypes
import functools

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["nvector_data", "as_pointer", "check_layout", "DATA_OFFSET"]

#: Byte offset of ``data`` in SUNDIALS' ``_N_VectorContent_Serial``
#: (an int64 length and an int flag padded to 8 bytes before it).
DATA_OFFSET = 16


@intrinsic
def _load_pointer(typingctx, address, offset):  # type: ignore[no-untyped-def]
    """*(void**)((char*)address + offset)."""
    sig = types.voidptr(types.voidptr, types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        base, off = args
        byte_ptr = builder.bitcast(base, ir.IntType(8).as_pointer())
        moved = builder.gep(byte_ptr, [off])
        return builder.load(builder.bitcast(moved, ir.IntType(8).as_pointer().as_pointer()))

    return sig, codegen


@intrinsic
def as_pointer(typingctx, address):  # type: ignore[no-untyped-def]
    """An integer address as a ``voidptr``."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())

    return sig, codegen


@numba.njit(cache=True)
def nvector_data(vector):  # type: ignore[no-untyped-def]
    """The data pointer of a serial N_Vector (a ``voidptr``)."""
    return _load_pointer(_load_pointer(vector, 0), DATA_OFFSET)


@numba.njit(cache=True)
def _probe(address):  # type: ignore[no-untyped-def]
    return numba.carray(nvector_data(as_pointer(address)), (1,), np.float64)[0]


@functools.cache
def check_layout() -> None:
    """Check the struct layout against SUNDIALS' own accessor (raises RuntimeError).

    Examples
    --------
    >>> check_layout()
    """
    from .sundials import library

    lib = library()
    ctx = ctypes.c_void_p()
    lib.SUNContext_Create(0, ctypes.byref(ctx))
    try:
        vec = lib.N_VNew_Serial(1, ctx)
        try:
            np.ctypeslib.as_array(lib.N_VGetArrayPointer(vec), (1,))[0] = 1234.5
            if _probe(vec) != 1234.5:
                raise RuntimeError("the SUNDIALS N_Vector layout is not the expected one: use backend='python'")
        finally:
            lib.N_VDestroy(vec)
    finally:
        lib.SUNContext_Free(ctypes.byref(ctx))
