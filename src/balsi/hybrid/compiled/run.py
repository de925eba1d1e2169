"""The compiled backend's segment loop: CVODE integrates the fused diagram between events.

Only :meth:`CompiledRun.segment` differs from the Python path: the event iteration at
an instant (resets, simultaneous events, the Zeno guard), the recording of x⁻ and x⁺
and the initializers are the Python path's own code, so both backends share their
hybrid semantics. Between events no Python runs except once per chunk of recorded
samples (to check the wall-clock budget and report progress).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...core.errors import InvalidArgumentError, SimulationError, StiffnessError
from .fuse import FusedDiagram
from .sundials import CV_ROOT_RETURN, FLAG_NAMES, Cvode, library

__all__ = ["CompiledSegments", "CHUNK", "CS_CHUNK", "TOLERANCE_FACTOR", "MIN_RTOL"]

#: Samples recorded between two returns to Python (wall-clock and progress checks).
CHUNK = 512
#: Samples and events between two returns to Python when the driver runs a co-simulation
#: FMU's communication points (two of each per point): the Python between chunks costs
#: about a millisecond, a point some tens of microseconds.
CS_CHUNK = 4096
#: CVODE runs at this fraction of the given rtol and atol. Its error control is local and
#: its Adams steps many: at the same nominal tolerances its global error was 100-1000 times
#: DOP853's on the tests' problems (a damped spring with events, the paper's loop); at a
#: thousandth it is as accurate, for a compiled right-hand side that costs about 1 µs a call.
TOLERANCE_FACTOR = 1e-3
#: The smallest relative tolerance CVODE is given (it refuses tolerances near round-off).
MIN_RTOL = 100 * float(np.finfo(float).eps)


class CompiledSegments:
    """The compiled integrator of one run; :meth:`segment` replaces the Python path's.

    Parameters
    ----------
    run : balsi.hybrid.simulator._Run
        The run whose events, recorder, guards and signs it shares.
    fused : FusedDiagram
        The fused diagram.
    stiff : bool
        BDF (True) or Adams.
    rtol, atol, max_step, first_step
        Solver settings.

    Examples
    --------
    >>> CHUNK > 0
    True
    """

    def __init__(
        self, run: Any, fused: FusedDiagram, *, stiff: bool, rtol: float, atol: Any, max_step: float,
        first_step: float | None,
    ) -> None:
        self.run, self.fused = run, fused
        mod = fused.module
        atol = np.asarray(atol, dtype=float) * TOLERANCE_FACTOR
        if atol.ndim:  # one per state: CVODE's vector has the continuous ones (or one dummy)
            atol = atol[fused.continuous] if fused.continuous.size else atol[:1]
        self.cvode = Cvode(
            max(fused.continuous.size, 1), mod.cv_rhs.address, mod.cv_root.address, fused.n_guards, fused.user_data,
            stiff=stiff, rtol=max(rtol * TOLERANCE_FACTOR, MIN_RTOL), atol=atol, max_step=max_step,
            first_step=first_step,
        )
        self.t_eval = run.t_eval if run.t_eval is not None else np.zeros(0)
        self.one_step = run.t_eval is None
        self.totals = {"n_steps": 0, "n_rhs": 0}
        self.uncounted = False  # CVODE's counters hold steps not yet in totals
        self.directions = np.array([e.decl.direction for e in run.state_events], dtype=np.intc)
        self.sampled = None if fused.sampled is None else _SampledRun(self, fused)
        self.held_checked = False
        run.record_many = self.record_many  # event samples through the compiled outputs too

    def buffers(self, rows: int = CHUNK) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The recorder's next rows (t, x, y), where the drivers write their samples."""
        rec = self.run.rec
        sl = rec.reserve(rows)
        return rec.t[sl], rec.x[sl], rec.y[sl]

    def store(self, n: int, U: np.ndarray) -> None:
        """Count the first n rows of the last :meth:`buffers` as recorded."""
        if not n:
            return
        rec = self.run.rec
        if self.run.diagram.nu:
            rec.u[rec.n : rec.n + n] = U
        rec.n += n

    def record_many(self, times: np.ndarray, xs: np.ndarray) -> None:
        """Record samples at ``times`` with states ``xs`` (one column each), compiled."""
        run = self.run
        rec, outputs, ud = run.rec, self.fused.module.outputs, self.fused.user_data
        sl = rec.rows(times)
        rec.x[sl] = xs.T
        U = run.ufun(float(times[0])) if run.diagram.nu else None
        if U is not None:
            rec.u[sl] = U
            ud[self.fused.v_slice][self.fused.ny :] = U
        for i, t in enumerate(times.tolist()):
            outputs(t, np.ascontiguousarray(xs[:, i]), ud, rec.y[sl.start + i])

    def load(self, t: float, X: np.ndarray) -> None:
        """Start from the full state X at t (the external inputs are already in the user data).

        The first time, the held states' derivatives are checked to be zero: CVODE does
        not integrate them, so a block that declares a state held and moves it would give
        other results here than on the Python path.
        """
        fused = self.fused
        if not self.held_checked:
            self.held_checked = True
            dX = np.zeros(X.size)
            fused.module.derivative(t, np.ascontiguousarray(X, dtype=float), fused.user_data, dX)
            dX[fused.continuous] = 0.0
            moving = np.flatnonzero(dX)
            if moving.size:
                i = int(moving[0])
                lf = next(lf for lf in self.run.diagram.leaves if lf.x0 <= i < lf.x1)
                raise InvalidArgumentError(
                    f"block {lf.path!r}: held state {lf.sys.state_labels[i - lf.x0]!r} has derivative "
                    f"{dX[i]:.6g} at t={t:.12g}; a held state changes only at events (its derivative "
                    "must be zero), so drop it from held_states"
                )
        fused.load_state(X, self.cvode.y_array)

    def _count(self) -> None:
        if self.uncounted:
            for key, name in (("n_steps", "steps"), ("n_rhs", "rhs")):
                self.totals[key] += self.cvode.counter(name)
        self.uncounted = False

    def finish(self) -> dict[str, int]:
        """The run's step and right-hand-side counts (CVODE's), and free CVODE."""
        self._count()
        self.cvode.close()
        return dict(self.totals)

    def segment(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, list] | None:
        """Integrate from (t, X) to the first event or t_end; return (t_e, x-, events) or None."""
        from ..simulator import _orientation, _time_tol

        run, fused, cv = self.run, self.fused, self.cvode
        diagram, ufun = run.diagram, run.ufun
        if self.sampled is not None:
            t, X, hit = self.sampled.fast_forward(t, X, t_end)
            if hit is not None:
                return t, X, hit
            if t >= t_end:
                return None
        U = ufun(t)
        diagram.evaluate(t, X, U)
        run.t_seg = t
        state_events = run.state_events
        run.signs = {id(e): _orientation(e.decl.direction, e.guard(t, X, U)) for e in state_events}
        timed = [(e.next_time(t, X, U), e) for e in run.timed_events]
        timed = [(tn, e) for tn, e in timed if tn > t + _time_tol(t)]
        t_timed = min((tn for tn, _ in timed), default=math.inf)
        due = [e for tn, e in timed if abs(tn - t_timed) <= _time_tol(t_timed)]
        t_bound = min(t_end, t_timed)

        ud = fused.user_data
        ud[fused.v_slice][fused.ny :] = U
        ud[fused.mask_slice] = 0.0
        self._count()  # CVodeReInit restarts CVODE's counters
        self.load(t, X)
        cv.restart(t, t_bound, self.directions)
        self.uncounted = True
        run.stats["n_segments"] += 1
        guards = run.guards
        lib = library()
        at_root = False
        while True:
            flag, run.k_eval, n = fused.module.drive(
                lib.addresses["CVode"], lib.addresses["CVodeGetDky"], cv.mem.value, cv.y, cv.yi, cv.tret, t_bound,
                self.t_eval, run.k_eval, at_root, self.one_step, ud, *self.buffers(), guards.max_state,
            )
            self.store(n, U)
            t_now = float(cv.tret[0])
            if flag < 0:
                self._fail(flag, t_now)
            X_now = fused.state()
            if flag == 3:
                guards.state(t_now, X_now)  # raises DivergenceError naming the state
            guards.clock(t_now)
            at_root = flag == 4  # a root, with earlier samples still to record
            if flag == CV_ROOT_RETURN:
                hits = self._fired(t_now, X_now)
                if hits:
                    if abs(t_now - t_timed) <= _time_tol(t_now):
                        hits += due
                    return t_now, X_now, hits
            elif flag == 1:
                break
        if t_bound == t_timed:
            return t_bound, fused.state(), due
        return None

    def _fired(self, t_e: float, X: np.ndarray) -> list:
        """The events of a root return; a guard a reset left at zero is masked instead."""
        from ..simulator import _time_tol

        run, fused = self.run, self.fused
        found = self.cvode.roots_found()
        U = run.ufun(t_e)
        run.diagram.evaluate(t_e, X, U)
        hits = []
        at_start = t_e <= run.t_seg + _time_tol(run.t_seg)
        mask = fused.user_data[fused.mask_slice]
        for j, e in enumerate(run.state_events):
            if not found[j]:
                continue
            g = e.guard(t_e, X, U)
            if at_start and id(e) in run.touched:
                mask[j] = g if g != 0.0 else 1.0  # hold it on its side for this segment
                run.signs[id(e)] = 0.0
                continue
            d = e.decl.direction
            run.signs[id(e)] = float(d) if d else (math.copysign(1.0, g) if g != 0.0 else float(found[j]))
            hits.append(e)
        return hits

    def _fail(self, flag: int, t: float) -> None:
        name = FLAG_NAMES.get(flag, f"flag {flag}")
        h = self.cvode.current_step()
        floor = self.run.guards.ratio * max(abs(t), self.run.guards.horizon)
        if flag in (-1, -2, -3, -4) and abs(h) <= max(floor, 1e-14 * max(1.0, abs(t))):
            raise StiffnessError(
                f"CVODE stopped at t={t:.12g} with {name}: the step collapsed to {h:.3g} s "
                "(stiff or discontinuous? try method='BDF', or backend='python')"
            )
        hint = self.run._non_finite_report(t, self.fused.state())
        raise SimulationError(f"the ODE solver (CVODE) failed at t={t:.12g}: {name}{hint}")



class _SampledRun:
    """Communication points of the diagram's co-simulation FMU, run inside compiled code."""

    def __init__(self, segments: CompiledSegments, fused: FusedDiagram) -> None:
        self.seg, self.fused = segments, fused
        s = self.s = fused.sampled
        leaf = fused.sampled_leaf
        self.events = {e.name: e for e in segments.run.timed_events if e.block == leaf.path}
        self.other_timed = [e for e in segments.run.timed_events if e.block != leaf.path]
        nx = segments.run.diagram.nx
        self.ev_t = np.empty(CS_CHUNK)
        self.ev_code = np.empty(CS_CHUNK, dtype=np.int64)
        self.ev_xb = np.empty((CS_CHUNK, nx))
        self.ev_xa = np.empty((CS_CHUNK, nx))
        self.counts = np.zeros(2, dtype=np.int64)
        self.times = np.zeros(2)  # [segment start, live] (see drive_cs)
        self.buf_in = np.zeros(max(s.input_refs.size, 1))
        self.buf_out = np.zeros(max(s.output_refs.size, 1))
        self.flags = np.zeros(8, dtype=np.uint8)
        self.last = np.zeros(1)
        self.xm = np.zeros(nx)

    def _hand_over(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """The first m states before and after the events, for the log. A nearly full buffer is
        given away and replaced (copying megabytes per chunk cost more than the points' work)."""
        if 4 * m < CS_CHUNK:
            return self.ev_xb[:m].copy(), self.ev_xa[:m].copy()
        given = self.ev_xb[:m], self.ev_xa[:m]
        self.ev_xb, self.ev_xa = np.empty_like(self.ev_xb), np.empty_like(self.ev_xa)
        return given

    def fast_forward(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, Any]:
        """Run communication points from (t, X) until something needs Python.

        Returns (t, X, None) to continue with an ordinary segment from there, or
        (t, X, hit) with the instant the ordinary path must handle.
        """
        from ..simulator import _orientation

        seg, run, s = self.seg, self.seg.run, self.s
        cv, lib, ud = seg.cvode, library(), self.fused.user_data
        diagram = run.diagram
        U = run.ufun(t)
        diagram.evaluate(t, X, U)
        ud[self.fused.v_slice][self.fused.ny :] = U
        ud[self.fused.mask_slice] = 0.0
        t_other = min((e.next_time(t, X, U) for e in self.other_timed), default=math.inf)
        t_limit = min(t_end, t_other)
        seg._count()
        if math.isfinite(t_end):  # two samples per point to the end: one allocation, not growing copies
            points = math.ceil((t_end - t) / s.step)
            run.rec.reserve(2 * points + seg.t_eval.size - run.k_eval + CS_CHUNK)
        seg.load(t, X)
        self.times[:] = (t, 0.0)
        self.counts[:] = 0
        run.signs = {id(e): _orientation(e.decl.direction, e.guard(t, X, U)) for e in run.state_events}
        block = self.fused.sampled_leaf.path
        names = ("publish", "step")
        while True:
            flag, run.k_eval, n, ne, status = self.fused.module.drive_cs(
                *(lib.addresses[n] for n in ("CVode", "CVodeGetDky", "CVodeReInit", "CVodeSetStopTime",
                                             "CVodeGetNumSteps", "CVodeGetNumRhsEvals")),
                cv.mem.value, cv.y, cv.yi, cv.tret, t_limit, seg.t_eval, run.k_eval,
                seg.one_step, ud,
                *seg.buffers(CS_CHUNK), self.ev_t, self.ev_code, self.ev_xb, self.ev_xa, run.guards.max_state,
                seg.directions, self.counts, self.times, s.set_reals, s.get_reals, s.do_step, s.component,
                s.input_refs, s.output_refs, self.buf_in, self.buf_out, self.flags, self.last, s.step, self.xm,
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
            t_now = float(cv.tret[0])
            X_now = self.fused.state()
            run.t_seg = float(self.times[0])
            if flag < 0:
                seg._fail(flag, t_now)
            if flag == 3:
                run.guards.state(t_now, X_now)
            run.guards.clock(t_now)
            if flag == 0:
                continue  # buffers were full: the driver resumes where it stopped
            if flag == 1:
                run.touched = set()
                return t_now, X_now, None
            if flag == 2:
                hits = seg._fired(t_now, X_now)
                if hits:
                    return t_now, X_now, hits
                self.times[:] = (t_now, 0.0)  # a masked root: go on from here
                continue
            if flag == 4:
                run.t_seg = t_now - s.step
                return t_now, X_now, [self.events["publish"], self.events["step"]]
            if flag == 5:
                self.fmu_failed(int(status), t_now, X_now, t_end)
                return t_end, X_now, None

    def fmu_failed(self, status: int, t: float, X: np.ndarray, t_end: float) -> None:
        """A failed FMI call at a communication point: raise, or end the run as the Python path does
        when the FMU asks to terminate (x-, publish, step, terminate, x+)."""
        from ..results import EventRecord

        run, s = self.seg.run, self.s
        if 100 <= status < 1000:
            what = "getting its outputs" if status < 200 else "setting its inputs"
            raise s.io_failed(status % 100, f"{what} at t={t:.12g}")
        reason = s.step_failed(t, status)  # raises unless the FMU asked to terminate
        block = self.fused.sampled_leaf.path
        xm = self.xm.copy()
        run.record(t, xm)
        run.log.append(EventRecord(t, "publish", block, "communication", xm, X.copy(), {}))
        run.log.append(EventRecord(t, "step", block, "communication", X.copy(), X.copy(), {}))
        run.log.append(EventRecord(t, "terminate", block, "fmu_terminate", X.copy(), X.copy(),
                                   {"terminated": True, "reason": reason}))
        run.record(t, X)
        run.status, run.stop_reason = "terminated", f"terminal event at t={t:.12g}"
