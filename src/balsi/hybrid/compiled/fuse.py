"""Fuse the kernels of a diagram's blocks into one compiled module.

The flat evaluation order of :class:`~balsi.hybrid.routing.FlatDiagram` is written
out as straight-line numba code: every block's output kernel in dependency order, the
gathers between them, the state derivatives and the event guards. The CVODE callbacks
(and a co-simulation block's driver callbacks, when there is one) are generated in the same
module, so they call the fused code without Python. Everything that varies between runs of
the same diagram (parameter values, the external input, guard masks) lives in one float64
array, the *user data*; the source depends only on the diagram's shape, so its compiled form
is cached on disk (by numba) and shared by every run of a sweep.

No function here inlines a kernel at numba's level, which types and lowers the kernel again
in every caller and for every shape: they call the kernels'
:func:`~balsi.hybrid.compiled.library.called` copies, compiled once per machine, and LLVM
inlines those into each callback (so the right-hand side is one function to LLVM, as fast as
when numba inlined the kernels). What a new shape compiles is glue (the gathers and copies) and the three
C callbacks ``cv_rhs``, ``cv_root`` and ``cv_outputs``. CVODE's segment loop is not here:
:func:`balsi.hybrid.compiled.segment_drive.drive`, compiled once for every shape, calls
``cv_outputs`` by its address.

User-data layout (offsets are literals in the source)::

    [ params of every block | V = leaf outputs + external inputs | block input buffers |
      zeros | guard masks | X at CVODE's time | X seen by the callbacks | X interpolated |
      callback addresses ]

The callback addresses are those of a co-simulation block's driver callbacks (its
``callbacks``, by name), written as floats (exact: an address is below 2⁵³) when the
module is loaded, so that code compiled before they were known (the driver, compiled once
for every shape) can call them. They come last, so it finds them from the end.

A guard mask that is not zero replaces the guard's value (used to keep a guard that a
reset left at zero from firing at the start of the next segment).

CVODE integrates only the *continuous* states. A block's held states (its
``held_states``: values that change only at events, such as a co-simulation FMU's
outputs, a counter or the identifier's estimate) have a zero derivative, so integrating
them would only add vector work and error-test terms to every step. They live in the three
full-state copies of the user data, which the drivers bring up to date at each reset.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...core.blocks import HybridIOSystem
from ...core.events import StateEvent
from ...core.kernels import BlockKernel, kernel_module, kernel_of, stamped_module
from ..routing import FlatDiagram, Leaf
from .segment_drive import LAYOUT_FIELDS

__all__ = ["FusedDiagram", "FusePlan", "fuse", "plan_fuse", "NotCompilable"]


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
    continuous: np.ndarray     # indices of the states CVODE integrates (the others are held)
    x_slices: tuple[slice, slice, slice]  # full-state copies in the user data (see the module doc)
    layout: np.ndarray         # the sizes and offsets segment_drive.drive reads (LAYOUT_FIELDS)
    sampled: Any = None        # SampledFMU of the one co-simulation block stepped by drive_cs
    sampled_leaf: Any = None   # its Leaf
    name: str = ""             # the module's name
    import_cost: tuple[float, float] = (0.0, 0.0)  # CPU and wall seconds its import took here (0 if loaded before)

    def load_state(self, X: np.ndarray, y: np.ndarray) -> None:
        """Set the full state in the user data and its continuous part in CVODE's vector y."""
        for sl in self.x_slices:
            self.user_data[sl] = X
        y[: self.continuous.size] = X[self.continuous]

    def state(self) -> np.ndarray:
        """A copy of the full state at CVODE's current time (kept up to date by the drivers)."""
        return self.user_data[self.x_slices[0]].copy()


def _runs(indices: Sequence[int]) -> list[tuple[int, int, int]]:
    """Contiguous runs of sorted indices as (first, end, position of first in the list)."""
    runs: list[tuple[int, int, int]] = []
    for pos, i in enumerate(indices):
        if runs and runs[-1][1] == i:
            a, _, p0 = runs[-1]
            runs[-1] = (a, i + 1, p0)
        else:
            runs.append((i, i + 1, pos))
    return runs


def _copy_lines(runs: list[tuple[int, int, int]], dst: str, src: str, to_full: bool) -> list[str]:
    """Loops copying the runs between a compact vector and a full one (either way)."""
    lines = []
    for a, b, p0 in runs:
        compact = f"i - {a - p0}" if a != p0 else "i"  # the full index is i
        d, s = ("i", compact) if to_full else (compact, "i")
        lines.append(f"for i in range({a}, {b}):\n        {dst}[{d}] = {src}[{s}]")
    return lines


def _copies(pairs: Sequence[tuple[int, int]], dst: str, src: str) -> list[str]:
    """Statements ``dst[d] = src[s]`` for each pair (d, s), a loop for each run of pairs that
    step both indices by one. numba takes about 10 ms to compile each straight-line statement
    and about as long for a whole loop, and LLVM unrolls a loop of constant length again, so
    the loops cost nothing at run time. The pairs' targets must not be among their sources."""
    lines: list[str] = []
    k = 0
    while k < len(pairs):
        d0, s0 = pairs[k]
        n = 1
        while k + n < len(pairs) and pairs[k + n] == (d0 + n, s0 + n):
            n += 1
        if n == 1:
            lines.append(f"{dst}[{d0}] = {src}[{s0}]")
        else:
            lines.append(f"for i in range({n}):\n        {dst}[{d0} + i] = {src}[{s0} + i]")
        k += n
    return lines


def _routed(matrix: np.ndarray, rows0: int, dst: str) -> list[str]:
    """``dst[rows0 + r]`` = row r of a routing matrix applied to V, for every row: the rows that
    pick one entry of V as it is are copies (:func:`_copies`), the others sums over V (one pass
    over the nonzeros)."""
    terms: list[list[tuple[int, float]]] = [[] for _ in range(matrix.shape[0])]
    rows, cols = np.nonzero(matrix)
    for r, c, w in zip(rows.tolist(), cols.tolist(), matrix[rows, cols].tolist()):
        terms[r].append((c, w))
    picks = [(rows0 + r, t[0][0]) for r, t in enumerate(terms) if len(t) == 1 and t[0][1] == 1.0]
    sums = []
    for r, t in enumerate(terms):
        if not (len(t) == 1 and t[0][1] == 1.0):
            expr = " + ".join(f"V[{c}]" if w == 1.0 else f"{w!r} * V[{c}]" for c, w in t) if t else "0.0"
            sums.append(f"{dst}[{rows0 + r}] = {expr}")
    return _copies(picks, dst, "V") + sums


def _kernels(diagram: FlatDiagram, params: Mapping[str, Any]) -> list[BlockKernel]:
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


@dataclasses.dataclass
class FusePlan:
    """A diagram's fused module before it is imported (importing compiles its CVODE callbacks)."""

    name: str                  # the module's name (it names the shape: see kernel_module)
    source: str
    stem: str
    nx: int
    kernels: list[BlockKernel]
    layout: Any
    sampled: Any
    sampled_leaf: Any


def plan_fuse(diagram: FlatDiagram, params: Mapping[str, Any], diagram_events: Sequence[Any]) -> FusePlan:
    """The fused module of a diagram, generated but not imported (nothing is compiled).

    Raises :class:`NotCompilable` when a block has no kernel, the diagram has a
    feedthrough loop or diagram-level events (their callbacks see the whole state in
    Python), or no continuous state.
    """
    _check_fusable(diagram, diagram_events)
    kernels = _kernels(diagram, params)
    sampled, sampled_leaf = _sampled_block(diagram)
    lay = _Layout(diagram, kernels, tuple(sampled.callbacks) if sampled is not None else ())
    code = _Code(diagram, kernels, lay)
    cs_src = ""
    if sampled is not None and sampled_leaf is not None:
        cs_src = sampled.driver_source(sampled_leaf, lay.u_sl[lay.index[id(sampled_leaf)]][0])
    src = code.module_source() + cs_src
    stem = f"diagram_{diagram.nx}x{len(diagram.leaves)}"
    return FusePlan(_module_name(src, stem), src, stem, diagram.nx, kernels, lay, sampled, sampled_leaf)


#: The fused modules' names by source and stem, in this process (see _module_name).
_NAMES: dict[tuple[str, str], str] = {}


def _module_name(source: str, stem: str) -> str:
    """The name :func:`~balsi.core.kernels.kernel_module` gives the fused source, once per process.

    The name stamps the digests of the kernel modules the source imports; this process runs
    the ones it imported, so a stamp made once stays true for it, and making it again cost
    every run a scan of the source and a stat of every kernel file (about a millisecond).
    """
    key = (source, stem)
    name = _NAMES.get(key)
    if name is None:
        if len(_NAMES) >= 256:  # a long study of many shapes: keep the memory bounded
            _NAMES.clear()
        name = _NAMES[key] = stamped_module(source, stem)[0]
    return name


def fuse(diagram: FlatDiagram, params: Mapping[str, Any], diagram_events: Sequence[Any],
         plan: FusePlan | None = None) -> FusedDiagram:
    """Generate (or load from the cache) the fused module of a diagram.

    ``plan`` is :func:`plan_fuse`'s result for the same arguments, if the caller has it.
    Raises :class:`NotCompilable` as :func:`plan_fuse` does.
    """
    if plan is None:
        plan = plan_fuse(diagram, params, diagram_events)
    kernels, lay, sampled, sampled_leaf = plan.kernels, plan.layout, plan.sampled, plan.sampled_leaf
    fresh = plan.name not in sys.modules
    cpu, wall = time.process_time(), time.perf_counter()
    # imported already (the name is the source's digest): nothing to write, stamp or import again
    name = kernel_module(plan.source, plan.stem) if fresh else plan.name
    module = sys.modules[name]
    cost = (time.process_time() - cpu, time.perf_counter() - wall) if fresh else (0.0, 0.0)
    ud = np.zeros(lay.n_ud)
    for k, kern in enumerate(kernels):
        a, b = lay.p_sl[k]
        ud[a:b] = kern.params
    for j, callback in enumerate(lay.callbacks):
        address = getattr(module, callback).address
        if not 0 < address < 2**53:  # pragma: no cover - user-space addresses are 47-bit
            raise NotCompilable(f"the address of {callback} does not fit a float exactly")
        ud[lay.cb0 + j] = float(address)
    nx = diagram.nx
    return FusedDiagram(
        module=module, user_data=ud, v_slice=slice(lay.v0, lay.v0 + lay.nv),
        mask_slice=slice(lay.m0, lay.m0 + lay.n_guards), n_guards=lay.n_guards, ny=diagram.ny,
        continuous=np.array(lay.continuous, dtype=np.intp),
        x_slices=(slice(lay.xt0, lay.xt0 + nx), slice(lay.xs0, lay.xs0 + nx), slice(lay.xi0, lay.xi0 + nx)),
        layout=np.array([{"nx": nx, "xt": lay.xt0, "xi": lay.xi0}[f] for f in LAYOUT_FIELDS], dtype=np.int64),
        sampled=sampled, sampled_leaf=sampled_leaf, name=name, import_cost=cost,
    )


def _check_fusable(diagram: FlatDiagram, diagram_events: Sequence[Any]) -> None:
    if diagram.loop:
        raise NotCompilable(f"the diagram has a feedthrough loop through {[lf.path for lf in diagram.loop]}")
    if diagram_events:
        raise NotCompilable("diagram-level events run in Python")
    if diagram.nx == 0:
        raise NotCompilable("the diagram has no continuous state")


class _Layout:
    """The user-data layout of a fused diagram (see the module docstring) and its held states."""

    def __init__(self, diagram: FlatDiagram, kernels: list[BlockKernel], callbacks: tuple[str, ...]) -> None:
        offset = 0
        self.p_sl: dict[int, tuple[int, int]] = {}
        for k, kern in enumerate(kernels):
            self.p_sl[k] = (offset, offset + kern.params.size)
            offset += kern.params.size
        self.nv = diagram.ny + diagram.nu
        self.v0 = offset
        offset += self.nv
        self.u_sl: dict[int, tuple[int, int]] = {}
        for k, lf in enumerate(diagram.leaves):
            self.u_sl[k] = (offset, offset + lf.nu)
            offset += lf.nu
        self.z0 = offset
        offset += max([lf.nu for lf in diagram.leaves] + [1])
        self.n_guards = sum(len(kern.guards) for kern in kernels)
        self.m0 = offset
        offset += max(self.n_guards, 1)
        nx = diagram.nx
        self.xt0, self.xs0, self.xi0 = offset, offset + nx, offset + 2 * nx
        self.callbacks, self.cb0 = callbacks, offset + 3 * nx
        self.n_ud = self.cb0 + len(callbacks)
        held = {lf.x0 + i for lf in diagram.leaves for i in getattr(lf.sys, "held_state_indices", ())}
        self.continuous = [i for i in range(nx) if i not in held]
        self.cont_runs = _runs(self.continuous)
        self.held_runs = [(a, b, a) for a, b, _ in _runs(sorted(held))]
        self.index = {id(lf): k for k, lf in enumerate(diagram.leaves)}


class _Code:
    """The straight-line bodies of the fused functions, and the kernels they import."""

    def __init__(self, diagram: FlatDiagram, kernels: list[BlockKernel], lay: _Layout) -> None:
        self.diagram, self.kernels, self.lay = diagram, kernels, lay
        self.imports: dict[str, str] = {}

    def alias(self, ref: str) -> str:
        """The name of a kernel's called copy in the module: ``_cN``."""
        if ref not in self.imports:
            self.imports[ref] = f"{len(self.imports)}"
        return "_c" + self.imports[ref]

    @staticmethod
    def xs(lf: Leaf) -> str:
        return f"X[{lf.x0}:{lf.x1}]"

    def ps(self, k: int) -> str:
        a, b = self.lay.p_sl[k]
        return f"ud[{a}:{b}]"

    def us(self, k: int) -> str:
        a, b = self.lay.u_sl[k]
        return f"ud[{a}:{b}]"

    def gather(self, lf: Leaf) -> list[str]:
        a, _ = self.lay.u_sl[self.lay.index[id(lf)]]
        if lf.W is None:
            assert lf.idx is not None
            return _copies([(a + i, int(j)) for i, j in enumerate(lf.idx)], "ud", "V")
        return _routed(lf.W, a, "ud")

    def output(self, lf: Leaf, u: str) -> list[str]:
        k = self.lay.index[id(lf)]
        kern = self.kernels[k]
        if lf.y1 == lf.y0:
            return []
        if kern.output is None:
            return _copies([(lf.y0 + i, lf.x0 + i) for i in range(lf.y1 - lf.y0)], "V", "X")
        return [f"{self.alias(kern.output)}(t, {self.xs(lf)}, {u}, {self.ps(k)}, V[{lf.y0}:{lf.y1}])"]

    def evaluate(self) -> list[str]:
        lay, diagram = self.lay, self.diagram
        ev = [f"V = ud[{lay.v0}:{lay.v0 + lay.nv}]"]
        for lf in diagram.static_first:
            ev += self.output(lf, f"ud[{lay.z0}:{lay.z0 + lf.nu}]")
        for lf in diagram.ordered:
            ev += self.gather(lf)
            ev += self.output(lf, self.us(lay.index[id(lf)]))
        for lf in diagram.static_first:
            ev += self.gather(lf)
        return ev

    def derivative(self) -> list[str]:
        der = ["_evaluate(t, X, ud)"]
        for lf in self.diagram.stateful:
            k = self.lay.index[id(lf)]
            ref = self.kernels[k].derivative
            if ref is None:  # _kernels refused this already
                raise NotCompilable(f"block {lf.path!r} has states but its kernel no derivative")
            der.append(f"{self.alias(ref)}(t, {self.xs(lf)}, {self.us(k)}, {self.ps(k)}, dX[{lf.x0}:{lf.x1}])")
        return der

    def outputs(self) -> list[str]:
        lay = self.lay
        return ["_evaluate(t, X, ud)", f"V = ud[{lay.v0}:{lay.v0 + lay.nv}]"] + _routed(self.diagram.out_map, 0, "Y")

    def guards(self) -> list[str]:
        grd = ["_evaluate(t, X, ud)"]
        j = 0
        for k, lf in enumerate(self.diagram.leaves):
            for ref in self.kernels[k].guards:
                grd.append(f"G[{j}] = {self.alias(ref)}(t, {self.xs(lf)}, {self.us(k)}, {self.ps(k)})")
                grd.append(f"if ud[{self.lay.m0 + j}] != 0.0:\n        G[{j}] = ud[{self.lay.m0 + j}]")
                j += 1
        return grd

    def module_source(self) -> str:
        """The generated module: imports, the fused functions and the CVODE callbacks."""
        lay, diagram = self.lay, self.diagram
        bodies = {
            "evaluate": self.evaluate(), "derivative": self.derivative(), "guards_v": self.guards()[1:],
            "outputs_v": self.outputs()[1:], "outputs": self.outputs(), "guards": self.guards(),
            "expand": _copy_lines(lay.cont_runs, "X", "Y", True),
            "contract": _copy_lines(lay.cont_runs, "D", "dX", False) or ["D[0] = 0.0"],
            "hold": _copy_lines(lay.held_runs, "Z", "X", True),
        }
        head = list(_HEAD)
        for ref, k in self.imports.items():
            head.append(f"_c{k} = called({ref!r})")
        return "\n".join(head) + _MODULE.format(
            nx=diagram.nx, n_ud=lay.n_ud, ng=max(lay.n_guards, 1), ny=len(diagram.output_labels),
            nc=max(len(lay.continuous), 1), xt=lay.xt0, xs=lay.xs0, xi=lay.xi0,
            **{k: _body(v) for k, v in bodies.items()},
        )


def _body(lines: list[str]) -> str:
    return "\n".join("    " + line for line in lines) or "    pass"


_HEAD = (
    '"""Generated by balsi.hybrid.compiled.fuse: the fused kernels of one diagram shape."""',
    "import numpy as np",
    "from numba import carray, cfunc, njit, types",
    "from balsi.hybrid.compiled.pointers import as_pointer, bare, nvector_data",
    "from balsi.core.scratch_kernels import stack_vector",
    "from balsi.hybrid.compiled.library import called",
)

#: The generated module after its imports (str.format fields: sizes, offsets, bodies).
_MODULE = '''

NX, NUD, NG, NY = {nx}, {n_ud}, {ng}, {ny}
NC = {nc}  # CVODE's vector: the continuous states (one dummy when there are none)
XT, XS, XI = {xt}, {xs}, {xi}  # full-state copies in the user data (see balsi.hybrid.compiled.fuse)


@njit(cache=True, inline="always")
def _expand(Y, X):
    """The continuous states Y into the full state X."""
{expand}


@njit(cache=True, inline="always")
def _contract(dX, D):
    """The continuous components of dX into CVODE's vector D."""
{contract}


@njit(cache=True, inline="always")
def _hold(X, Z):
    """The held states of X into Z (after a reset changed them)."""
{hold}


@njit(cache=True, inline="always")  # glue: the kernels it calls are compiled once (module docstring)
def _evaluate(t, X, ud):
{evaluate}


@njit(cache=True, inline="always")
def _derivative(t, X, ud, dX):
    # X and dX must be local (stack) arrays: LLVM then knows that no store into the user data
    # changes them, so it computes what several kernels compute from the same state (sin q,
    # say) only once.
{derivative}


@njit(cache=True, inline="always")
def derivative(t, X_in, ud, dX_out):
    ud = bare(ud)  # as cv_rhs sees it: a view without an owner, whose slices count no references
    X = stack_vector(NX)
    for i in range(NX):
        X[i] = X_in[i]
    dX = stack_vector(NX)
    _derivative(t, X, ud, dX)
    for i in range(NX):
        dX_out[i] = dX[i]


@njit(cache=True, inline="always")
def outputs(t, X, ud, Y):
{outputs}


@njit(cache=True, inline="always")
def _outputs_v(t, X, ud, Y):
    """The diagram's outputs from the block outputs already evaluated at (t, X)."""
{outputs_v}


@njit(cache=True, inline="always")
def guards(t, X, ud, G):
{guards}


@njit(cache=True, inline="always")
def _guards_v(t, X, ud, G):
    """The guards at (t, X) from the block outputs already evaluated there (by _derivative)."""
{guards_v}


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cv_rhs(t, y, ydot, user):
    ud = carray(user, (NUD,), np.float64)
    X = stack_vector(NX)
    _hold(ud[XS:XS + NX], X)
    _expand(carray(nvector_data(y), (NC,), np.float64), X)
    dX = stack_vector(NX)
    _derivative(t, X, ud, dX)
    D = carray(nvector_data(ydot), (NC,), np.float64)
    _contract(dX, D)
    for i in range(NC):
        if not np.isfinite(D[i]):
            return 1  # recoverable: CVODE retries with a smaller step
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.CPointer(types.float64), types.voidptr), cache=True)
def cv_root(t, y, gout, user):
    ud = carray(user, (NUD,), np.float64)
    X = ud[XS:XS + NX]
    _expand(carray(nvector_data(y), (NC,), np.float64), X)
    guards(t, X, ud, carray(gout, (NG,), np.float64))
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cv_outputs(t, x, user, y):
    """The diagram's outputs Y at (t, X), for the segment driver and Python (by address)."""
    outputs(t, carray(x, (NX,), np.float64), carray(user, (NUD,), np.float64), carray(y, (NY,), np.float64))
    return 0
'''


def _sampled_block(diagram: FlatDiagram) -> tuple[Any, Leaf | None]:
    """The one co-simulation block whose communication points the driver runs, if any."""
    found = [(lf, lf.sys.sampled_interface()) for lf in diagram.leaves if hasattr(lf.sys, "sampled_interface")]
    found = [(lf, s) for lf, s in found if s is not None]
    if len(found) != 1:
        return None, None
    lf, s = found[0]
    return s, lf
