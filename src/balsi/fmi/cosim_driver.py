"""Co-simulation FMUs stepped inside the compiled backend: their communication points in compiled code.

A co-simulation block's communication points are instants of two timed events
(``publish`` the FMU's outputs, then ``step`` it with the diagram's inputs). On the
Python path each is an event iteration and a solver restart. The compiled backend
instead runs them inside a compiled driver (:func:`driver_module`), calling the FMU's own C
functions, so a communication point costs one ``doStep`` and the blocks' work. The driver
is the same for every diagram: it reads the shape's sizes and offsets from an array and
calls the diagram through C callbacks that the fused module defines
(:func:`drive_cs_source`), by their addresses; so numba compiles it once per machine and a
new shape compiles only its callbacks. :class:`CommunicationPoints` hands an instant back to the event loop whenever
something else happens there (another block's event, a guard that the published outputs
make cross, a failing step), so the semantics stay the Python path's; the event log and
the x⁻/x⁺ samples of every communication point are the same.

Between two points the state is continuous and the FMU's outputs are held, so the
driver integrates each interval with the one-step Dormand–Prince 5(4) pair of
:mod:`balsi.hybrid.compiled.dopri5` (SciPy's RK45, at the run's rtol and atol) from
the step size the interval before proposed: nothing restarts at a point but the first
stage. Guard crossings inside an interval are located on its dense output. CVODE runs
the ordinary segments (from a point where something else happens to the next).

:class:`SampledFMU` is what a co-simulation block offers the compiled backend
(:class:`~balsi.hybrid.compiled.cvode_integrator.CompiledStepping`): the generated driver and
the accelerator that runs it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from typing import Any, ClassVar

import numpy as np

from ..core.errors import SimulationError
from ..core.kernels import kernel_module
from ..hybrid.compiled.cvode_integrator import CS_CHUNK, CvodeIntegrator
from ..hybrid.compiled.dopri5 import TOO_SMALL, dopri5_source
from ..hybrid.compiled.pointers import c_caller
from ..hybrid.integrator import non_finite_report
from ..hybrid.results import EventRecord
from ..hybrid.routing import Leaf

__all__ = ["SampledFMU", "CommunicationPoints", "drive_cs_source", "driver_module", "fresh_rows", "HUGE_PAGE",
           "CALLBACKS", "LAYOUT_FIELDS",
           "call_callback", "call_callback2", "call_fmi2_reals", "call_fmi3_reals", "call_fmi2_step", "call_fmi3_step"]

#: The huge-page size of x86-64 Linux [bytes].
HUGE_PAGE = 2 << 20

#: The co-simulation driver's C callbacks (cfuncs of the fused module), whose addresses it reads
#: from the user data: the derivative, it and the guards, the guards (of the continuous state;
#: of the full state), the outputs (the CVODE driver's), and the outputs from the block outputs
#: evaluated already.
CALLBACKS = ("cs_f", "cs_fg", "cs_g", "cs_guards", "cv_outputs", "cs_outputs_v")
#: A callback f(t, x*, ud*, out*) and one with two outputs, by address.
call_callback = c_caller("call_callback", "f64", "ptr", "ptr", "ptr")
call_callback2 = c_caller("call_callback2", "f64", "ptr", "ptr", "ptr", "ptr")
#: fmi2SetReal / fmi2GetReal(c, vr*, n, values*)
call_fmi2_reals = c_caller("call_fmi2_reals", "ptr", "ptr", "i64", "ptr")
#: fmi3SetFloat64 / fmi3GetFloat64(instance, vr*, n, values*, n_values)
call_fmi3_reals = c_caller("call_fmi3_reals", "ptr", "ptr", "i64", "ptr", "i64")
#: fmi2DoStep(c, t, h, noSetFMUStatePriorToCurrentPoint)
call_fmi2_step = c_caller("call_fmi2_step", "ptr", "f64", "f64", "i32")
#: fmi3DoStep(instance, t, h, noSet..., eventHandlingNeeded*, terminate*, earlyReturn*, lastSuccessfulTime*)
call_fmi3_step = c_caller("call_fmi3_step", "ptr", "f64", "f64", "bool", "ptr", "ptr", "ptr", "ptr")


def fresh_rows(rows: int, cols: int) -> np.ndarray:
    """An empty float (rows, cols) array that starts on a huge-page boundary.

    The event buffers are written once and kept by the log, so every chunk writes fresh
    memory. numpy asks for huge pages for an allocation of 4 MiB or more, but only its
    aligned 2 MiB pieces can be huge; the rest faults in 4 KiB at a time (a thousand faults
    for a chunk of 4096 events of 61 states, a quarter of a paper run's time). Allocated
    in whole huge pages, one more than it needs, and aligned, a buffer of up to 2 MiB is one
    fault. A buffer under 1 MiB is an ordinary array.

    Examples
    --------
    >>> a = fresh_rows(4096, 61)
    >>> a.shape, a.ctypes.data % HUGE_PAGE, a.flags.c_contiguous
    ((4096, 61), 0, True)
    """
    size = rows * cols * 8
    if size < HUGE_PAGE // 2:  # a huge page would be mostly empty: more memory to zero than to write
        return np.empty((rows, cols))
    raw = np.empty((-(-size // HUGE_PAGE) + 1) * HUGE_PAGE, dtype=np.uint8)  # whole pages: at least 4 MiB
    start = -raw.ctypes.data % HUGE_PAGE
    return raw[start : start + size].view(np.float64).reshape(rows, cols)


@dataclasses.dataclass(frozen=True)
class SampledFMU:
    """Raw FMI calls and layout of one co-simulation block (built by the block).

    Parameters
    ----------
    fmi3 : bool
        FMI 3.0 (else 2.0) signatures.
    component : int
        The instance pointer.
    set_reals, get_reals, do_step : int
        Addresses of ``fmi2SetReal``/``fmi3SetFloat64``, the getter and ``doStep``.
    input_refs, output_refs : ndarray of uint32
        Value references of the block's inputs and outputs, in signal order.
    step : float
        Communication step h.
    n_outputs, i_end, i_held, i_t0, i_count : int
        Outputs held in the first states; positions of the outputs at the end of the step, of
        the inputs held over it, of ``comm_t0`` and of ``comm_count``.
    step_failed : callable
        ``step_failed(t, status) -> reason``: after ``doStep`` at ``t`` returned
        ``status`` (1000: FMI 3's terminate flag), the reason when the FMU asked to
        terminate (the block then fires its terminal event); otherwise it raises the
        block's :class:`~balsi.core.FMUError`.
    io_failed : callable
        ``io_failed(status, what) -> Exception``: the error of a failed get or set.

    Examples
    --------
    >>> SampledFMU.__name__
    'SampledFMU'
    """

    fmi3: bool
    component: int
    set_reals: int
    get_reals: int
    do_step: int
    input_refs: np.ndarray
    output_refs: np.ndarray
    step: float
    n_outputs: int
    i_end: int
    i_held: int
    i_t0: int
    i_count: int
    step_failed: Any
    io_failed: Any
    callbacks: ClassVar[tuple[str, ...]] = CALLBACKS

    def driver_source(self, leaf: Leaf, u0: int) -> str:
        """The numba source of ``drive_cs`` for this FMU (see :func:`drive_cs_source`)."""
        return drive_cs_source(self, leaf, u0)

    def accelerator(self, integrator: CvodeIntegrator, leaf: Leaf) -> CommunicationPoints:
        """The runner of this FMU's communication points for one run's integrator."""
        return CommunicationPoints(integrator, self, leaf)


class CommunicationPoints:
    """Communication points of the diagram's co-simulation FMU, run inside compiled code.

    Parameters
    ----------
    segments : CvodeIntegrator
        The run's integrator (its CVODE, buffers and run).
    s : SampledFMU
        The FMU's raw calls.
    leaf : Leaf
        The FMU's block in the diagram.

    Examples
    --------
    >>> CommunicationPoints.__name__
    'CommunicationPoints'
    """

    def __init__(self, segments: CvodeIntegrator, s: SampledFMU, leaf: Leaf) -> None:
        self.seg, self.fused, self.s, self.leaf = segments, segments.fused, s, leaf
        run = segments.run
        self.events = {e.name: e for e in run.timed_events if e.block == leaf.path}
        self.other_timed = [e for e in run.timed_events if e.block != leaf.path]
        nx = run.diagram.nx
        self.ev_t = np.empty(CS_CHUNK)
        self.ev_code = np.empty(CS_CHUNK, dtype=np.int64)
        self.ev_xb, self.ev_xa = fresh_rows(CS_CHUNK, nx), fresh_rows(CS_CHUNK, nx)
        self.counts = np.zeros(2, dtype=np.int64)
        self.times = np.zeros(2)  # [segment start, live] (see drive_cs)
        self.buf_in = np.zeros(max(s.input_refs.size, 1))
        self.buf_out = np.zeros(max(s.output_refs.size, 1))
        self.flags = np.zeros(8, dtype=np.uint8)
        self.last = np.zeros(1)
        self.xm = np.zeros(nx)
        self.driver = driver_module()
        fused = self.fused
        self.layout = np.array(fused.module.CS_LAYOUT, dtype=np.int64)
        self.held = np.setdiff1d(np.arange(nx), fused.continuous).astype(np.intp)
        self._dopri5_work(segments)

    def _dopri5_work(self, segments: CvodeIntegrator) -> None:
        """DOPRI5's arrays for the run (see drive_cs): allocated once, reused by every step."""
        fused, options = segments.fused, segments.options
        nc = max(fused.continuous.size, 1)
        self.tret = np.zeros(1)
        self.dp = np.array([float(options.rtol), float(options.max_step), 0.0, 0.0, 0.0, -np.inf])
        self.yb = np.zeros(max(int(fused.module.NY), 1))  # the outputs at the last step's end
        self.w = np.zeros((8, nc))
        atol = np.asarray(options.atol, dtype=float)
        if atol.ndim:  # one per state: DOPRI5's vector holds the continuous ones (or one dummy)
            atol = atol[fused.continuous] if fused.continuous.size else atol[:1]
        self.w[7] = atol
        self.K = np.zeros((7, nc))
        self.gw = np.zeros((4, max(fused.n_guards, 1)))
        self.roots = np.zeros(max(fused.n_guards, 1), dtype=np.int64)

    def _hand_over(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """The first m states before and after the events, for the log. A nearly full buffer is
        given away and replaced (copying megabytes per chunk cost more than the points' work)."""
        if 4 * m < CS_CHUNK:
            return self.ev_xb[:m].copy(), self.ev_xa[:m].copy()
        given = self.ev_xb[:m], self.ev_xa[:m]
        self.ev_xb, self.ev_xa = fresh_rows(*self.ev_xb.shape), fresh_rows(*self.ev_xa.shape)
        return given

    def fast_forward(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, Any]:
        """Run communication points from (t, X) until something needs Python.

        Returns (t, X, None) to continue with an ordinary segment from there, or
        (t, X, hit) with the instant the ordinary path must handle.
        """
        seg, run, s = self.seg, self.seg.run, self.s
        ud = self.fused.user_data
        diagram = run.diagram
        U = run.ufun(t)
        diagram.evaluate(t, X, U)
        ud[self.fused.v_slice][self.fused.ny :] = U
        ud[self.fused.mask_slice] = 0.0
        t_other = min((e.next_time(t, X, U) for e in self.other_timed), default=math.inf)
        t_limit = min(t_end, t_other)
        seg.count()
        if math.isfinite(t_end):  # two samples per point to the end: one allocation, not growing copies
            points = math.ceil((t_end - t) / s.step)
            run.rec.reserve(2 * points + seg.t_eval.size - run.k_eval + CS_CHUNK)
        seg.load(t, X)
        self.times[:] = (t, 0.0)
        self.counts[:] = 0
        run.watch.arm(t, X, U)
        block = self.leaf.path
        names = ("publish", "step")
        while True:
            flag, run.k_eval, n, ne, status = self.driver.drive_cs(
                t_limit, seg.t_eval, run.k_eval, seg.one_step, ud,
                *seg.buffers(CS_CHUNK), self.ev_t, self.ev_code, self.ev_xb, self.ev_xa, run.guards.max_state,
                seg.directions, self.counts, self.times, s.set_reals, s.get_reals, s.do_step, s.component,
                s.input_refs, s.output_refs, self.buf_in, self.buf_out, self.flags, self.last, s.step, self.xm,
                self.tret, self.dp, self.w, self.K, self.gw, self.roots, self.yb, self.layout, self.fused.continuous,
                self.held,
            )
            seg.totals["n_steps"] += int(self.counts[0])
            seg.totals["n_rhs"] += int(self.counts[1])
            self.counts[:] = 0
            seg.store(n, U)
            burst = run.guards.too_fast(self.ev_t[:ne])
            m = ne if burst is None else burst + 1  # the log keeps the event that breaks the limit
            run.log.append_batch(self.ev_t[:m].copy(), self.ev_code[:m].copy(), names, block, "communication",
                                 *self._hand_over(m))
            if burst is not None:
                for t_i in self.ev_t[:m].tolist():
                    run.guards.event(t_i)  # raises at the last one
            run.guards.recent.extend(self.ev_t[:ne].tolist())
            run.stats["n_segments"] += ne // 2
            t_now = float(self.tret[0])
            X_now = self.fused.state()
            run.watch.t_seg = float(self.times[0])
            if flag == TOO_SMALL:
                self.step_too_small(t_now, X_now)
            if flag == 3:
                run.guards.state(t_now, X_now)
            run.guards.clock(t_now)
            if flag == 0:
                continue  # buffers were full: the driver resumes where it stopped
            if flag == 1:
                run.watch.touched = set()
                return t_now, X_now, None
            if flag == 2:
                hits = seg.fired(t_now, X_now, self.roots)
                if hits:
                    return t_now, X_now, hits
                self.times[:] = (t_now, 0.0)  # a masked root: go on from here
                continue
            if flag == 4:
                run.watch.t_seg = t_now - s.step
                return t_now, X_now, [self.events["publish"], self.events["step"]]
            if flag == 5:
                self.fmu_failed(int(status), t_now, X_now, t_end)
                return t_end, X_now, None
            raise AssertionError(f"drive_cs returned flag {flag}")  # pragma: no cover

    def step_too_small(self, t: float, X: np.ndarray) -> None:
        """Raise the error of a DOPRI5 step that fell below 10 ulps of t (as SciPy's solvers fail)."""
        run = self.seg.run
        hint = non_finite_report(run.diagram, run.ufun, t, X)
        raise SimulationError(
            f"the ODE solver (DOPRI5, between the communication points of {self.leaf.path!r}) failed at "
            f"t={t:.12g}: the step size fell below 10 ulps of t{hint}"
        )

    def fmu_failed(self, status: int, t: float, X: np.ndarray, t_end: float) -> None:
        """A failed FMI call at a communication point: raise, or end the run as the Python path does
        when the FMU asks to terminate (x-, publish, step, terminate, x+)."""
        run, s = self.seg.run, self.s
        if 100 <= status < 1000:
            what = "getting its outputs" if status < 200 else "setting its inputs"
            raise s.io_failed(status % 100, f"{what} at t={t:.12g}")
        reason = s.step_failed(t, status)  # raises unless the FMU asked to terminate
        block = self.leaf.path
        xm = self.xm.copy()
        run.record(t, xm)
        run.log.append(EventRecord(t, "publish", block, "communication", xm, X.copy(), {}))
        run.log.append(EventRecord(t, "step", block, "communication", X.copy(), X.copy(), {}))
        run.log.append(EventRecord(t, "terminate", block, "fmu_terminate", X.copy(), X.copy(),
                                   {"terminated": True, "reason": reason}))
        run.record(t, X)
        run.status, run.stop_reason = "terminated", f"terminal event at t={t:.12g}"


#: What the ``layout`` array of drive_cs holds, in order: the number of states; where the full
#: state at the driver's time, the one the callbacks see and the interpolated one start in the
#: user data; the FMU's inputs and outputs (how many, where its outputs, their values at the
#: step's end and its held inputs are in the state); where comm_t0 and comm_count are; where its
#: input buffer is in the user data; and 1 for FMI 3.0 (else 2.0).
LAYOUT_FIELDS = ("nx", "xt", "xs", "xi", "n_in", "n_out", "x_out", "x_end", "x_held", "i_t0", "i_n", "u0", "fmi3")


def drive_cs_source(s: SampledFMU, lf: Leaf, u0: int) -> str:
    """What of the co-simulation driver depends on the diagram's shape, as source for its fused module.

    That is the C callbacks of :data:`CALLBACKS` (the diagram's evaluations, which the driver
    calls by their addresses) and ``CS_LAYOUT``, the values of :data:`LAYOUT_FIELDS`. The
    driver itself (:func:`driver_module`) is compiled once for every shape.
    """
    values = {"nx": "NX", "xt": "XT", "xs": "XS", "xi": "XI", "n_in": s.input_refs.size, "n_out": s.output_refs.size,
              "x_out": lf.x0, "x_end": lf.x0 + s.i_end, "x_held": lf.x0 + s.i_held, "i_t0": lf.x0 + s.i_t0,
              "i_n": lf.x0 + s.i_count, "u0": u0, "fmi3": int(s.fmi3)}
    layout = ", ".join(str(values[name]) for name in LAYOUT_FIELDS)
    return CALLBACK_SOURCE.format(layout=layout)


@functools.cache
def driver_module() -> Any:
    """The module of drive_cs, the same for every diagram shape: numba compiles it once per machine."""
    unpack = "\n".join(f"    {name} = layout[{i}]" for i, name in enumerate(LAYOUT_FIELDS))
    source = DRIVER_SOURCE.format(dopri5=dopri5_source(), n_callbacks=len(CALLBACKS), unpack_layout=unpack)
    return sys.modules[kernel_module(source, "cosim_drive")]


CALLBACK_SOURCE = """

# The co-simulation driver's callbacks (balsi.fmi.cosim_driver.CALLBACKS), which it calls by address.
CS_LAYOUT = ({layout})  # balsi.fmi.cosim_driver.LAYOUT_FIELDS


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cs_f(t, y, user, f):
    ud = carray(user, (NUD,), np.float64)
    X = stack_vector(NX)
    _hold(ud[XS:XS + NX], X)
    _expand(carray(y, (NC,), np.float64), X)
    dX = stack_vector(NX)
    _derivative(t, X, ud, dX)
    _contract(dX, carray(f, (NC,), np.float64))
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cs_fg(t, y, user, f, g):
    ud = carray(user, (NUD,), np.float64)
    X = stack_vector(NX)
    _hold(ud[XS:XS + NX], X)
    _expand(carray(y, (NC,), np.float64), X)
    dX = stack_vector(NX)
    _derivative(t, X, ud, dX)
    _guards_v(t, X, ud, carray(g, (NG,), np.float64))  # from the block outputs _derivative evaluated
    _contract(dX, carray(f, (NC,), np.float64))
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cs_g(t, y, user, g):
    ud = carray(user, (NUD,), np.float64)
    X = stack_vector(NX)
    _hold(ud[XS:XS + NX], X)
    _expand(carray(y, (NC,), np.float64), X)
    guards(t, X, ud, carray(g, (NG,), np.float64))
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cs_guards(t, x, user, g):
    guards(t, carray(x, (NX,), np.float64), carray(user, (NUD,), np.float64), carray(g, (NG,), np.float64))
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def cs_outputs_v(t, x, user, y):
    _outputs_v(t, carray(x, (NX,), np.float64), carray(user, (NUD,), np.float64), carray(y, (NY,), np.float64))
    return 0
"""


DRIVER_SOURCE = """\"\"\"Generated by balsi.fmi.cosim_driver: the co-simulation driver, for every diagram shape.\"\"\"
import numpy as np
from numba import carray, njit

from balsi.fmi.cosim_driver import (
    call_callback, call_callback2, call_fmi2_reals, call_fmi2_step, call_fmi3_reals, call_fmi3_step,
)
from balsi.hybrid.compiled.pointers import as_pointer
from balsi.core.scratch_kernels import stack_vector

N_CALLBACKS = {n_callbacks}


# The diagram's evaluations are the fused module's C callbacks, called by the addresses that the
# last N_CALLBACKS entries of the user data hold (in CALLBACKS order). So this code depends on no
# shape and compiles once; linked in as numba functions, the diagram was also optimised again in
# each of its callers (the driver, the stages, the root search).
@njit(cache=True, inline="always")
def _callback(ud, k):
    return int(ud[ud.size - N_CALLBACKS + k])


@njit(cache=True, inline="always")
def _dp_f(t, Y, ud, F):
    call_callback(_callback(ud, 0), t, Y.ctypes.data, ud.ctypes.data, F.ctypes.data)


@njit(cache=True, inline="always")
def _dp_g(t, Y, ud, G):
    call_callback(_callback(ud, 2), t, Y.ctypes.data, ud.ctypes.data, G.ctypes.data)


@njit(cache=True, inline="always")
def _dp_fg(t, Y, ud, F, G):
    call_callback2(_callback(ud, 1), t, Y.ctypes.data, ud.ctypes.data, F.ctypes.data, G.ctypes.data)


@njit(cache=True, inline="always")
def _cs_guards(t, X, ud, G):
    call_callback(_callback(ud, 3), t, X.ctypes.data, ud.ctypes.data, G.ctypes.data)


@njit(cache=True, inline="always")
def _cs_outputs(t, X, ud, Y):
    call_callback(_callback(ud, 4), t, X.ctypes.data, ud.ctypes.data, Y.ctypes.data)


@njit(cache=True, inline="always")
def _cs_outputs_v(t, X, ud, Y):
    call_callback(_callback(ud, 5), t, X.ctypes.data, ud.ctypes.data, Y.ctypes.data)
{dopri5}

@njit(cache=True, inline="always")
def _expand(Y, X, continuous):
    \"\"\"The continuous states Y into the full state X.\"\"\"
    for j in range(continuous.size):
        X[continuous[j]] = Y[j]


@njit(cache=True, inline="always")
def _contract(X, Y, continuous):
    \"\"\"The continuous components of X into Y (a zero into its dummy entry when there are none).\"\"\"
    if continuous.size == 0:
        Y[0] = 0.0
    for j in range(continuous.size):
        Y[j] = X[continuous[j]]


@njit(cache=True, inline="always")
def _hold(X, Z, held):
    \"\"\"The held states of X into Z.\"\"\"
    for j in range(held.size):
        Z[held[j]] = X[held[j]]


@njit(cache=True, inline="always")
def _get_outputs(fmi3, get_fn, comp, vr_out, n_out, buf_out):
    if fmi3:
        return call_fmi3_reals(get_fn, comp, vr_out.ctypes.data, n_out, buf_out.ctypes.data, n_out)
    return call_fmi2_reals(get_fn, comp, vr_out.ctypes.data, n_out, buf_out.ctypes.data)


@njit(cache=True, inline="always")
def _set_inputs(fmi3, set_fn, comp, vr_in, n_in, buf_in):
    if fmi3:
        return call_fmi3_reals(set_fn, comp, vr_in.ctypes.data, n_in, buf_in.ctypes.data, n_in)
    return call_fmi2_reals(set_fn, comp, vr_in.ctypes.data, n_in, buf_in.ctypes.data)


@njit(cache=True, inline="always")
def _do_step(fmi3, step_fn, comp, t_c, h, flags, last):
    if fmi3:
        return call_fmi3_step(step_fn, comp, t_c, h, True, flags.ctypes.data, flags.ctypes.data + 1,
                              flags.ctypes.data + 2, last.ctypes.data)
    return call_fmi2_step(step_fn, comp, t_c, h, 1)


@njit(cache=True, inline="always")
def _put(A, r, v):
    \"\"\"v into row r of A: a loop, where a slice assignment copies v to a temporary on the
    heap first (its arrays might overlap), an allocation and a free for every row.\"\"\"
    for i in range(v.size):
        A[r, i] = v[i]


@njit(cache=True, inline="always")
def _bare(a):
    \"\"\"The C-contiguous float array a as a view without an owner (its data outlives the call).\"\"\"
    if not a.flags.c_contiguous:
        raise ValueError("drive_cs: its arrays must be C-contiguous")
    return carray(as_pointer(a.ctypes.data), a.shape, np.float64)


@njit(cache=True, inline="always")
def _begin(t, t_c, X, ud, w, K, dp, gw, counts, continuous):
    \"\"\"Start DOPRI5 on a communication interval from (t, X): its f, and the step to try first
    (the last proposal, warm from the interval before; SciPy's first step at the first).\"\"\"
    _contract(X, w[0], continuous)
    _dp_fg_once(t, w[0], ud, w[1], gw[0])
    counts[1] += 1
    if dp[2] == 0.0:
        dp[2] = _dp_first_step(t, w[0], w[1], t_c, dp[1], dp[0], w[7], ud, w[5], w[3], w[4])
        counts[1] += 1
    dp[3] = t
    dp[4] = 0.0
    dp[5] = -np.inf  # yb is not the outputs here
    for i in range(w.shape[1]):
        w[2, i] = w[0, i]


@njit(cache=True, inline="always")  # once a step: no call
def _advance(t, t_c, X, ud, w, K, dp, gw, dirs, roots, counts, tret, max_state, yb, continuous):
    \"\"\"One accepted DOPRI5 step from (t, w[0]) towards t_c, stopping at the first crossing.

    Returns 0 (tret the step's end, X the state there), 1 a crossing (tret its instant, X
    the state there, roots the guards' signs), 3 diverged, or TOO_SMALL.
    \"\"\"
    out = stack_vector(3)
    n_rhs = _dp_step(t, w[0], w[1], dp[2], t_c, dp[1], dp[0], w[7], K, w[3], w[4], w[5], ud, out, gw[1])
    if n_rhs < 0:
        return n_rhs
    counts[0] += 1
    counts[1] += n_rhs
    dp[2] = out[1]
    dp[3] = t
    dp[4] = out[2]
    for i in range(w.shape[1]):
        w[2, i] = w[0, i]
        w[0, i] = w[3, i]
        w[1, i] = K[6, i]
    tret[0] = out[0]
    _expand(w[0], X, continuous)
    for i in range(X.size):
        if not abs(X[i]) <= max_state:
            return 3
    t_e = _dp_crossing(t, out[2], w[2], K, gw[0], gw[1], dirs, roots, gw[2], ud, w[4], gw[3])
    if t_e < np.inf:
        tret[0] = t_e
        _dp_dense(t_e, t, out[2], w[2], K, w[0])
        _expand(w[0], X, continuous)
        return 1
    for j in range(gw.shape[1]):
        gw[0, j] = gw[1, j]
    if tret[0] == t_c:  # the point's x- outputs, from the last stage's evaluation there
        _cs_outputs_v(t_c, X, ud, yb)
        dp[5] = t_c
    return 0


@njit(cache=True)
def drive_cs(t_limit, t_eval, k, one_step, ud, rec_t, rec_x, rec_y, ev_t, ev_code, ev_xb, ev_xa, max_state, dirs,
             counts, times, set_fn, get_fn, step_fn, comp, vr_in, vr_out, buf_in, buf_out, flags, last, h, xm,
             tret, dp, w, K, gw, roots, yb, layout, continuous, held):
    \"\"\"Integrate and run the co-simulation block's communication points below t_limit.

    DOPRI5 integrates each communication interval (the state is continuous there and the
    FMU's outputs held), from the last proposed step. times = [segment start, live]: live 1
    resumes the interval DOPRI5 is in (after a full buffer), 2 a root found there whose
    earlier points are still to record, 3 an interval begun at the point before (its first
    stage evaluated there) whose bounds are still to check. dp = [rtol, max_step, next step, last step's start,
    its size, the time of yb (the outputs at a step's end on a point)]; w the rows y, f,
    y_old, y_new, scratch, scale, interpolated, atol; K the
    last step's stages; gw the guards at the step's ends and scratch. Returns (flag, k, n,
    ne, status): flag 0 buffers full (call again), 1 the next point is at or past t_limit
    (the state is at tret), 2 root at tret (roots: the guards' signs), 3 diverged, 4 the
    published outputs make a guard cross (Python runs that instant, at tret, from the state
    in X), 5 an FMI call failed (status: 100 + s getting the outputs, 200 + s setting the
    inputs) or doStep failed or asked to terminate (status s, or 1000 for FMI 3's terminate
    flag; the state is then the published one and xm the one before), TOO_SMALL the step
    fell below 10 ulps of t. counts accumulate the steps and right-hand sides. layout holds
    the shape's sizes and offsets (LAYOUT_FIELDS), continuous and held the state's indices
    that DOPRI5 integrates and that it holds.
    \"\"\"
    # the arrays again without their owner: a view of an array from Python counts references to
    # it atomically, and every slice and call of a point takes one (a sixth of a point's time)
    ud = _bare(ud)
    w = _bare(w)
    K = _bare(K)
    gw = _bare(gw)
    dp = _bare(dp)
    tret = _bare(tret)
    yb = _bare(yb)
    rec_x = _bare(rec_x)
    rec_y = _bare(rec_y)
    rec_t = _bare(rec_t)
    ev_xb = _bare(ev_xb)
    ev_xa = _bare(ev_xa)
    xm = _bare(xm)
{unpack_layout}
    X = ud[xt:xt + nx]
    Xi = ud[xi:xi + nx]
    Xs = ud[xs:xs + nx]
    Ga = np.empty(gw.shape[1])
    Xa = np.empty(nx)
    cap = rec_t.size
    n = 0
    ne = 0
    while True:
        t_c = X[i_t0] + X[i_n] * h
        if times[1] == 0.0 or times[1] == 3.0:
            t = times[0]
            tret[0] = t
            if t_c >= t_limit - 1e-12 * max(1.0, abs(t_limit)):
                return 1, k, n, ne, 0
            if ne + 2 > ev_t.size:
                return 0, k, n, ne, 0
            if times[1] == 0.0:
                _begin(t, t_c, X, ud, w, K, dp, gw, counts, continuous)
            times[1] = 1.0
        at_root = times[1] == 2.0
        # the grid points passed (a point at t_c is the instant's x-; one at a root, the root's)
        while k < t_eval.size and t_eval[k] < t_c and (
                t_eval[k] < tret[0] or (t_eval[k] == tret[0] and not at_root)):
            if n >= cap:
                return 0, k, n, ne, 0
            _dp_dense(t_eval[k], dp[3], dp[4], w[2], K, w[6])
            _expand(w[6], Xi, continuous)
            rec_t[n] = t_eval[k]
            _put(rec_x, n, Xi)
            _cs_outputs(t_eval[k], Xi, ud, rec_y[n])
            n += 1
            k += 1
        if at_root:
            times[1] = 0.0
            return 2, k, n, ne, 0
        if tret[0] < t_c:
            if n >= cap:
                return 0, k, n, ne, 0
            flag = _advance(tret[0], t_c, X, ud, w, K, dp, gw, dirs, roots, counts, tret, max_state, yb, continuous)
            if flag == 1:
                times[1] = 2.0
            elif flag != 0:
                return flag, k, n, ne, 0
            elif one_step and tret[0] < t_c:
                rec_t[n] = tret[0]
                _put(rec_x, n, X)
                _cs_outputs(tret[0], X, ud, rec_y[n])
                n += 1
            continue
        # at the communication point t_c: publish, then step, as the Python event iteration
        if n + 2 > cap:
            return 0, k, n, ne, 0
        times[1] = 0.0
        while k < t_eval.size and t_eval[k] <= t_c:
            k += 1
        st = _get_outputs(fmi3, get_fn, comp, vr_out, n_out, buf_out)
        if st > 1:
            return 5, k, n, ne, 100 + st
        Gb = gw[0]  # the guards at (t_c, X): the interval's last step ended here
        for i in range(nx):
            Xa[i] = X[i]
        for i in range(n_out):
            Xa[x_out + i] = buf_out[i]
        _cs_guards(t_c, Xa, ud, Ga)
        for j in range(dirs.size):  # the real guards (NG is at least one)
            d = dirs[j]
            s = 0.0
            if d == 1:
                s = 1.0 if Gb[j] < 0.0 else 0.0
            elif d == -1:
                s = -1.0 if Gb[j] > 0.0 else 0.0
            elif Gb[j] != 0.0:
                s = -1.0 if Gb[j] > 0.0 else 1.0
            if s != 0.0 and s * Ga[j] >= 0.0:
                return 4, k, n, ne, 0
        for i in range(nx):
            xm[i] = X[i]
            X[i] = Xa[i]
        # the diagram was evaluated at Xa (the new X) by _cs_guards: the FMU's inputs are in place
        for i in range(n_in):
            buf_in[i] = ud[u0 + i]
        st = _set_inputs(fmi3, set_fn, comp, vr_in, n_in, buf_in)
        if st > 1:
            return 5, k, n, ne, 200 + st
        st = _do_step(fmi3, step_fn, comp, t_c, h, flags, last)
        terminated = fmi3 != 0 and flags[1] != 0
        if st > 1 or terminated:
            return 5, k, n, ne, max(st, 1000 if terminated else 0)
        st = _get_outputs(fmi3, get_fn, comp, vr_out, n_out, buf_out)  # the outputs at the step's end
        if st > 1:
            return 5, k, n, ne, 100 + st
        # x-, publish, step, x+: the samples and the log of the Python path's event iteration
        rec_t[n] = t_c
        _put(rec_x, n, xm)
        if dp[5] == t_c:
            for i in range(rec_y.shape[1]):
                rec_y[n, i] = yb[i]
        else:
            _cs_outputs(t_c, xm, ud, rec_y[n])
        n += 1
        ev_t[ne] = t_c
        ev_code[ne] = 0
        _put(ev_xb, ne, xm)
        _put(ev_xa, ne, X)
        ne += 1
        ev_t[ne] = t_c
        ev_code[ne] = 1
        _put(ev_xb, ne, X)
        for i in range(n_out):
            X[x_end + i] = buf_out[i]
        for i in range(n_in):
            X[x_held + i] = buf_in[i]
        X[i_n] += 1.0
        _put(ev_xa, ne, X)
        ne += 1
        rec_t[n] = t_c
        _put(rec_x, n, X)
        _hold(X, Xs, held)  # the published outputs and the counter are held states
        _hold(X, Xi, held)
        times[0] = t_c
        tret[0] = t_c
        # the next interval's first stage evaluates the diagram at x+: x+'s outputs come from it
        warm = dp[2] != 0.0  # (else SciPy's first step evaluates it elsewhere too)
        _begin(t_c, X[i_t0] + X[i_n] * h, X, ud, w, K, dp, gw, counts, continuous)
        if warm:
            _cs_outputs_v(t_c, X, ud, rec_y[n])
        else:
            _cs_outputs(t_c, X, ud, rec_y[n])
        n += 1
        times[1] = 3.0
"""
