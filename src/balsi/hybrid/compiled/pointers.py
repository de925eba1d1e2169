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

__all__ = ["nvector_data", "as_pointer", "bare", "check_layout", "DATA_OFFSET"]

#: Byte offset of ``data`` in SUNDIALS' ``_N_VectorContent_Serial``
#: (an int64 length and an int flag padded to 8 bytes before it).
DATA_OFFSET = 16


@intrinsic
def _load_pointer(typingctx, address, offset):
    """*(void**)((char*)address + offset)."""
    sig = types.voidptr(types.voidptr, types.intp)

    def codegen(context, builder, signature, args):
        base, off = args
        byte_ptr = builder.bitcast(base, ir.IntType(8).as_pointer())
        moved = builder.gep(byte_ptr, [off])
        return builder.load(builder.bitcast(moved, ir.IntType(8).as_pointer().as_pointer()))

    return sig, codegen


@intrinsic
def as_pointer(typingctx, address):
    """An integer address as a ``voidptr``."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())

    return sig, codegen


@numba.njit(cache=True)
def nvector_data(vector):
    """The data pointer of a serial N_Vector (a ``voidptr``)."""
    return _load_pointer(_load_pointer(vector, 0), DATA_OFFSET)  # type: ignore[call-arg]


@numba.njit(cache=True, inline="always")
def bare(a):
    """The C-contiguous float64 array ``a`` as a view without an owner (its data must outlive it).

    A view of an array from Python counts references to it atomically: every slice of it
    and every call it is passed to takes one. A compiled callback sees its arrays as such
    views already (carrays of CVODE's pointers).
    """
    if not a.flags.c_contiguous:
        raise ValueError("bare: the array must be C-contiguous")
    return numba.carray(as_pointer(a.ctypes.data), a.shape, np.float64)  # type: ignore[call-arg]


@numba.njit(cache=True)
def _probe(address):
    return numba.carray(nvector_data(as_pointer(address)), (1,), np.float64)[0]  # type: ignore[call-arg]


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


# -- calling C functions by address ------------------------------------------------------
#
# numba can call ctypes functions, but passing them to a compiled function costs a slow
# dispatch (about 1.5 ms a call: numba re-derives their types), and holding them as
# globals makes the code uncachable. These intrinsics call a function given by its
# address (an int) with a fixed C signature instead: the arguments are plain numbers, so
# the dispatch is fast and the code caches.

_C_TYPES = {
    "ptr": ir.IntType(8).as_pointer(),
    "i32": ir.IntType(32),
    "i64": ir.IntType(64),
    "f64": ir.DoubleType(),
    "bool": ir.IntType(8),
}


def _convert(builder, value, from_type, to):
    target = _C_TYPES[to]
    if to == "ptr":
        if isinstance(from_type, (types.RawPointer, types.CPointer)):
            return builder.bitcast(value, target)
        return builder.inttoptr(value, target)
    if to == "f64":
        return value if isinstance(from_type, types.Float) else builder.sitofp(value, target)
    if isinstance(from_type, types.Boolean):
        return builder.zext(value, target)
    width = from_type.bitwidth
    if width > target.width:
        return builder.trunc(value, target)
    return builder.sext(value, target) if width < target.width else value


def c_caller(name: str, *argtypes: str):
    """An intrinsic ``name(address, *args) -> int32`` calling ``int f(argtypes...)`` at address."""
    params = ", ".join(f"a{i}" for i in range(len(argtypes)))
    src = f"def {name}(typingctx, address, {params}):\n    return _typer(address, {params})\n"
    fn_type = ir.FunctionType(ir.IntType(32), [_C_TYPES[a] for a in argtypes])

    def _typer(address, *args):
        sig = types.int32(address, *args)

        def codegen(context, builder, signature, llargs):
            target = builder.inttoptr(llargs[0], fn_type.as_pointer())
            converted = [_convert(builder, v, t, a) for v, t, a in zip(llargs[1:], signature.args[1:], argtypes)]
            return builder.call(target, converted)

        return sig, codegen

    env = {"_typer": _typer}
    exec(src, env)  # noqa: S102 - a fixed-arity wrapper: numba's intrinsics need named parameters
    return intrinsic(env[name])


#: CVode(mem, tout, yout, tret*, task)
call_cvode = c_caller("call_cvode", "ptr", "f64", "ptr", "ptr", "i32")
#: CVodeGetDky(mem, t, k, dky)
call_getdky = c_caller("call_getdky", "ptr", "f64", "i32", "ptr")
#: CVodeReInit(mem, t0, y0)
call_reinit = c_caller("call_reinit", "ptr", "f64", "ptr")
#: CVodeSetStopTime(mem, tstop)
call_setstop = c_caller("call_setstop", "ptr", "f64")
#: CVodeGetNumSteps / CVodeGetNumRhsEvals(mem, long*)
call_counter = c_caller("call_counter", "ptr", "ptr")


def address(fn) -> int:
    """The address of a ctypes function."""
    return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)
