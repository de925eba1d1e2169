"""Fuse the kernels of a diagram's blocks into one compiled module.

The flat evaluation order of :class:`~balsi.hybrid.routing.CompiledDiagram` is written
out as straight-line numba code: every block's output kernel in dependency order, the
gathers between them, the state derivatives and the event guards. The CVODE callbacks
and the segment driver are generated in the same module, so they call the fused code
without Python. Everything that varies between runs of the same diagram (parameter
values, the external input, guard masks) lives in one float64 array, the *user data*;
the source depends only on the diagram's shape, so its compiled form is cached on disk
(by numba) and shared by every run of a sweep.

User-data layout (offsets are literals in the source)::

    [ params of every block | V = leaf outputs + external inputs | block input buffers |
      zeros | guard masks ]

A guard mask that is not zero replaces the guard's value (used to keep a guard that a
reset left at zero from firing at the start of the next segment).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...core.blocks import HybridIOSystem
from ...core.events import StateEvent
from ...core.kernels import BlockKernel, kernel_module, kernel_of
from ..routing import CompiledDiagram, Leaf

__all__ = ["FusedDiagram", "fuse", "NotCompilable"]


class NotCompilable(Exception):
    """The diagram cannot run compiled; the message says why (the Python path runs)."""


@dataclasses.dataclass
class FusedDiagram:
    """A diagram's generated module and the data its functions read."""

    module: Any
    user_data: np.ndarray
    v_slice: slice
    mask_slice: slice
    n_guards: int
    ny: int


def _row_expr(row: np.ndarray) -> str:
    terms = []
    for c in np.flatnonzero(row):
        w = float(row[c])
        terms.append(f"V[{c}]" if w == 1.0 else f"{w!r} * V[{c}]")
    return " + ".join(terms) if terms else "0.0"


def _kernels(diagram: CompiledDiagram, params: Mapping[str, Any]) -> list[BlockKernel]:
    kernels = []
    for lf in diagram.leaves:
        if not isinstance(lf.sys, HybridIOSystem):
            raise NotCompilable(f"block {lf.path!r} is not a balsi block (it has no compiled kernel)")
        kernel = kernel_of(lf.sys, {**lf.params, **params})
        if kernel is None:
            raise NotCompilable(f"block {lf.path!r} ({type(lf.sys).__name__}) has no compiled kernel")
        n_state_events = sum(isinstance(ev, StateEvent) for ev in lf.sys.events)
        if len(kernel.guards) != n_state_events:
            raise NotCompilable(
                f"block {lf.path!r}: its kernel has {len(kernel.guards)} guards for {n_state_events} state events"
            )
        if lf.sys.nstates and kernel.derivative is None:
            raise NotCompilable(f"block {lf.path!r} has states but its kernel no derivative")
        kernels.append(kernel)
    return kernels


def fuse(diagram: CompiledDiagram, params: Mapping[str, Any], diagram_events: Sequence[Any]) -> FusedDiagram:
    """Generate (or load from the cache) the fused module of a diagram.

    Raises :class:`NotCompilable` when a block has no kernel, the diagram has a
    feedthrough loop or diagram-level events (their callbacks see the whole state in
    Python), or no continuous state.
    """
    if diagram.loop:
        raise NotCompilable(f"the diagram has a feedthrough loop through {[lf.path for lf in diagram.loop]}")
    if diagram_events:
        raise NotCompilable("diagram-level events run in Python")
    if diagram.nx == 0:
        raise NotCompilable("the diagram has no continuous state")
    kernels = _kernels(diagram, params)

    imports: dict[str, str] = {}

    def alias(ref: str) -> str:
        if ref not in imports:
            imports[ref] = f"_k{len(imports)}"
        return imports[ref]

    # -- user-data layout ----------------------------------------------------------
    offset = 0
    p_sl: dict[int, tuple[int, int]] = {}
    for k, kern in enumerate(kernels):
        p_sl[k] = (offset, offset + kern.params.size)
        offset += kern.params.size
    nv = diagram.ny + diagram.nu
    v0 = offset
    offset += nv
    u_sl: dict[int, tuple[int, int]] = {}
    for k, lf in enumerate(diagram.leaves):
        u_sl[k] = (offset, offset + lf.nu)
        offset += lf.nu
    z0 = offset
    offset += max([lf.nu for lf in diagram.leaves] + [1])
    n_guards = sum(len(kern.guards) for kern in kernels)
    m0 = offset
    offset += max(n_guards, 1)
    n_ud = offset
    index = {id(lf): k for k, lf in enumerate(diagram.leaves)}

    def xs(lf: Leaf) -> str:
        return f"X[{lf.x0}:{lf.x1}]"

    def ps(k: int) -> str:
        a, b = p_sl[k]
        return f"ud[{a}:{b}]"

    def us(k: int) -> str:
        a, b = u_sl[k]
        return f"ud[{a}:{b}]"

    def gather(lf: Leaf) -> list[str]:
        k = index[id(lf)]
        a, _ = u_sl[k]
        if lf.W is None:
            assert lf.idx is not None
            return [f"ud[{a + i}] = V[{int(j)}]" for i, j in enumerate(lf.idx)]
        return [f"ud[{a + i}] = {_row_expr(row)}" for i, row in enumerate(lf.W)]

    def output(lf: Leaf, u: str) -> list[str]:
        k = index[id(lf)]
        kern = kernels[k]
        if lf.y1 == lf.y0:
            return []
        if kern.output is None:
            return [f"V[{lf.y0}:{lf.y1}] = {xs(lf)}"]
        return [f"{alias(kern.output)}(t, {xs(lf)}, {u}, {ps(k)}, V[{lf.y0}:{lf.y1}])"]

    ev = [f"V = ud[{v0}:{v0 + nv}]"]
    for lf in diagram.static_first:
        ev += output(lf, f"ud[{z0}:{z0 + lf.nu}]")
    for lf in diagram.ordered:
        ev += gather(lf)
        ev += output(lf, us(index[id(lf)]))
    for lf in diagram.static_first:
        ev += gather(lf)

    der = ["_evaluate(t, X, ud)"]
    for lf in diagram.stateful:
        k = index[id(lf)]
        der.append(f"{alias(kernels[k].derivative)}(t, {xs(lf)}, {us(k)}, {ps(k)}, dX[{lf.x0}:{lf.x1}])")
    out = ["_evaluate(t, X, ud)", f"V = ud[{v0}:{v0 + nv}]"]
    for r, row in enumerate(diagram.out_map):
        out.append(f"Y[{r}] = {_row_expr(row)}")
    grd = ["_evaluate(t, X, ud)"]
    j = 0
    for k, lf in enumerate(diagram.leaves):
        for ref in kernels[k].guards:
            grd.append(f"G[{j}] = {alias(ref)}(t, {xs(lf)}, {us(k)}, {ps(k)})")
            grd.append(f"if ud[{m0 + j}] != 0.0:\n        G[{j}] = ud[{m0 + j}]")
            j += 1

    def body(lines: list[str]) -> str:
        return "\n".join("    " + line for line in lines) or "    pass"

    nx = diagram.nx
    head = [
        '"""Generated by balsi.hybrid.compiled.fuse: the fused kernels of one diagram shape."""',
        "import numpy as np",
        "from numba import carray, cfunc, njit, types",
        "from balsi.hybrid.compiled.pointers import as_pointer, nvector_data",
    ]
    for ref, name in imports.items():
        mod, fn = ref.split(":")
        head.append(f"from {mod} import {fn} as {name}")
    src = "\n".join(head) + f"""

NX, NUD, NG, NY = {nx}, {n_ud}, {max(n_guards, 1)}, {len(diagram.output_labels)}


@njit(cache=True)
def _evaluate(t, X, ud):
{body(ev)}


@njit(cache=True)
def derivative(t, X, ud, dX):
{body(der)}


@njit(cache=True)
def outputs(t, X, ud, Y):
{body(out)}


@njit(cache=True)
def guards(t, X, ud, G):
{body(grd)}


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cv_rhs(t, y, ydot, user):
    X = carray(nvector_data(y), (NX,), np.float64)
    dX = carray(nvector_data(ydot), (NX,), np.float64)
    derivative(t, X, carray(user, (NUD,), np.float64), dX)
    for i in range(NX):
        if not np.isfinite(dX[i]):
            return 1  # recoverable: CVODE retries with a smaller step
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.CPointer(types.float64), types.voidptr), cache=True)
def cv_root(t, y, gout, user):
    X = carray(nvector_data(y), (NX,), np.float64)
    guards(t, X, carray(user, (NUD,), np.float64), carray(gout, (NG,), np.float64))
    return 0


@njit(cache=True)
def drive(cvode, mem, yv, tret, t_stop, t_eval, k, one_step, ud, rec_t, rec_x, rec_y, max_state):
    \"\"\"Integrate until a root, t_stop, a full record buffer, divergence or a failure.

    Returns (flag, k, n): flag 0 buffer full, 1 t_stop reached, 2 root, 3 diverged,
    < 0 CVODE's failure flag; k the next t_eval index; n the samples written.
    \"\"\"
    X = carray(nvector_data(as_pointer(yv)), (NX,), np.float64)
    n = 0
    cap = rec_t.size
    while n < cap:
        if one_step:
            tout = t_stop
            task = 2
        else:
            tout = t_eval[k] if k < t_eval.size and t_eval[k] <= t_stop else t_stop
            task = 1
        flag = cvode(mem, tout, yv, tret.ctypes.data, task)
        if flag < 0:
            return flag, k, n
        t = tret[0]
        for i in range(NX):
            if not abs(X[i]) <= max_state:
                return 3, k, n
        if flag == 2:
            return 2, k, n
        if one_step or (k < t_eval.size and t_eval[k] == t):
            rec_t[n] = t
            rec_x[n, :] = X
            outputs(t, X, ud, rec_y[n])
            n += 1
            if not one_step:
                k += 1
        if t >= t_stop:
            return 1, k, n
    return 0, k, n
"""
    name = kernel_module(src, f"diagram_{nx}x{len(diagram.leaves)}")
    import sys

    module = sys.modules[name]
    ud = np.zeros(n_ud)
    for k, kern in enumerate(kernels):
        a, b = p_sl[k]
        ud[a:b] = kern.params
    return FusedDiagram(
        module=module, user_data=ud, v_slice=slice(v0, v0 + nv), mask_slice=slice(m0, m0 + n_guards),
        n_guards=n_guards, ny=diagram.ny,
    )
