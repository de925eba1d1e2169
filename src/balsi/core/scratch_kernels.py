"""Scratch arrays on the stack of a compiled kernel.

A kernel runs a million times per simulation; ``np.empty`` in it costs about 100 ns a
call (a heap allocation and a reference count), more than the arithmetic of a small
model, and ``reshape`` about 80 ns more. :func:`stack_vector` and :func:`stack_matrix`
give float64 arrays in the calling function's own stack frame instead: no allocation, no
reference count. Their sizes must be integer literals in the source (generated kernels
write the numbers out), and the arrays are valid only until the function that made them
returns: never return them or keep them.

For example:

>>> import numba
>>> @numba.njit
... def trace_of_outer(v):
...     m = stack_matrix(2, 2)
...     for i in range(2):
...         for j in range(2):
...             m[i, j] = v[i] * v[j]
...     return m[0, 0] + m[1, 1]
>>> trace_of_outer(np.array([3.0, 4.0]))
25.0
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["stack_vector", "stack_matrix"]


def _literal_dims(dims: tuple[Any, ...]) -> tuple[int, ...] | None:
    if not all(isinstance(d, types.IntegerLiteral) for d in dims):
        return None  # numba reports that no signature matches: the sizes must be literals
    shape = tuple(int(d.literal_value) for d in dims)
    return shape if all(s >= 1 for s in shape) else None


def _stack_array(shape: tuple[int, ...], dims: tuple[Any, ...]) -> Any:
    aryty = types.Array(types.float64, len(shape), "C")
    strides = [8 * int(np.prod(shape[k + 1 :])) for k in range(len(shape))]

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        intp = context.get_value_type(types.intp)
        # alloca_once places the buffer in the entry block: one per frame, even in a loop
        data = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=int(np.prod(shape)))
        ary = make_array(aryty)(context, builder)
        populate_array(
            ary, data=data, shape=[intp(s) for s in shape], strides=[intp(s) for s in strides],
            itemsize=intp(8), meminfo=None,
        )
        return ary._getvalue()

    return aryty(*dims), codegen


@intrinsic
def stack_vector(typingctx: Any, n: Any) -> Any:
    """A float64 vector of ``n`` (an integer literal) uninitialised entries on the stack.

    Parameters
    ----------
    n : int literal
        The length.

    Examples
    --------
    >>> import numba
    >>> @numba.njit
    ... def squares_sum(a, b):
    ...     v = stack_vector(2)
    ...     v[0], v[1] = a * a, b * b
    ...     return v[0] + v[1]
    >>> squares_sum(3.0, 4.0)
    25.0
    """
    shape = _literal_dims((n,))
    return None if shape is None else _stack_array(shape, (n,))


@intrinsic
def stack_matrix(typingctx: Any, rows: Any, cols: Any) -> Any:
    """A C-ordered float64 matrix of ``rows`` × ``cols`` (integer literals) on the stack.

    Parameters
    ----------
    rows, cols : int literal
        The shape.

    Examples
    --------
    >>> import numba
    >>> @numba.njit
    ... def det_of(a, b, c, d):
    ...     m = stack_matrix(2, 2)
    ...     m[0, 0], m[0, 1], m[1, 0], m[1, 1] = a, b, c, d
    ...     return m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    >>> det_of(1.0, 2.0, 3.0, 4.0)
    -2.0
    """
    shape = _literal_dims((rows, cols))
    return None if shape is None else _stack_array(shape, (rows, cols))
