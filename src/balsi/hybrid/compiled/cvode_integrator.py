"""The compiled backend's segment loop: CVODE integrates the fused diagram between events.

Only :meth:`CompiledRun.segment` differs from the Python path: the event iteration at
an instant (resets, simultaneous events, the Zeno guard), the recording of x⁻ and x⁺
and the initializers are the Python path's own code, so both backends share their
hybrid semantics. Between events no Python runs except once per chunk of recorded
samples (to check the wall-clock budget and report progress).
"""

from __future__ import annotations

import math
import time
from typing import Any, Protocol

import numpy as np

from ...core.errors import SimulationError, StiffnessError
from ..bound import BoundEvent
from ..held import check_held
from ..integrator import Crossing, Integrator, RunState, non_finite_report
from ..options import SimulationOptions
from ..routing import Leaf
from ..tolerances import MIN_RTOL
from .fuse import FusedDiagram
from .ledger import is_compiled, record_compile
from .segment_drive import drive
from .sundials import CV_ROOT_RETURN, FLAG_NAMES, Cvode, library

__all__ = ["CvodeIntegrator", "runs_points", "CompiledStepping", "Accelerator", "CHUNK", "CS_CHUNK", "TOLERANCE_FACTOR"]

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


class Accelerator(Protocol):
    """Instants that compiled code runs itself (see :meth:`Integrator.fast_forward`)."""

    def fast_forward(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, Any]: ...


class CompiledStepping(Protocol):
    """What a block offers to have compiled code run its instants (``sampled_interface()``).

    A co-simulation FMU block returns one (built in :mod:`balsi.fmi`): its driver's
    numba source is appended to the fused module, and its accelerator runs the
    communication points between the event loop's segments.
    """

    #: The names of the driver's C callbacks (cfuncs of its source): the fused module writes their
    #: addresses into the user data at ``CB + i``, where the driver reads them.
    callbacks: tuple[str, ...]

    def driver_source(self, leaf: Leaf, u0: int) -> str:
        """The numba source of the driver (u0: the block's input buffer in the user data)."""
        ...

    def accelerator(self, integrator: CvodeIntegrator, leaf: Leaf) -> Accelerator:
        """The object whose ``fast_forward`` runs the block's instants for this integrator."""
        ...


def runs_points(fused: FusedDiagram, options: SimulationOptions) -> bool:
    """Whether compiled code runs the co-simulation block's points (explicit methods only: its
    driver integrates the intervals with DOPRI5, which a stiff diagram would not suit)."""
    return fused.sampled is not None and fused.sampled_leaf is not None and bool(options.explicit)


class CvodeIntegrator(Integrator):
    """CVODE on the fused diagram, with its own root finding and recording in compiled code.

    Parameters
    ----------
    fused : FusedDiagram
        The fused diagram.
    options : SimulationOptions
        Method (BDF for the implicit ones, else Adams), tolerances, largest and first step.

    Examples
    --------
    >>> CHUNK > 0
    True
    """

    def __init__(self, fused: FusedDiagram, options: SimulationOptions) -> None:
        self.fused = fused
        self.options = options
        mod = fused.module
        stiff = not options.explicit
        self.name = "CVODE BDF" if stiff else "CVODE Adams"
        atol = np.asarray(options.atol, dtype=float) * TOLERANCE_FACTOR
        if atol.ndim:  # one per state: CVODE's vector has the continuous ones (or one dummy)
            atol = atol[fused.continuous] if fused.continuous.size else atol[:1]
        self.cvode = Cvode(
            max(fused.continuous.size, 1), mod.cv_rhs.address, mod.cv_root.address, fused.n_guards, fused.user_data,
            stiff=stiff, rtol=max(float(options.rtol) * TOLERANCE_FACTOR, MIN_RTOL), atol=atol,
            max_step=options.max_step, first_step=options.first_step,
        )
        self.totals = {"n_steps": 0, "n_rhs": 0}
        self.uncounted = False  # CVODE's counters hold steps not yet in totals
        self.held_checked = False
        self.accelerator: Accelerator | None = None
        self.t_bound = 0.0
        self.compile_cost = list(fused.import_cost)  # CPU and wall seconds: the import, then the first drive
        self.first_drive = not is_compiled(fused.name)

    def attach(self, run: RunState) -> None:
        super().attach(run)
        self.t_eval = run.t_eval if run.t_eval is not None else np.zeros(0)
        self.one_step = run.t_eval is None
        self.directions = np.array([e.decl.direction for e in run.state_events], dtype=np.intc)
        fused = self.fused
        if runs_points(fused, self.options):
            assert fused.sampled is not None
            self.accelerator = fused.sampled.accelerator(self, fused.sampled_leaf)

    def fast_forward(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, Any]:
        if self.accelerator is None:
            return t, X, None
        return self.accelerator.fast_forward(t, X, t_end)

    def state(self) -> np.ndarray:
        return self.fused.state()

    def interpolate(self, times: np.ndarray) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = np.empty((self.run.diagram.nx, times.size))
        held = self.fused.state()
        for i, t in enumerate(times.tolist()):
            out[:, i] = held
            out[self.fused.continuous, i] = self.cvode.interpolate(t)[: self.fused.continuous.size]
        return out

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

    def sample_outputs(self, times: np.ndarray, xs: np.ndarray, us: np.ndarray, y: np.ndarray) -> None:
        """The outputs of event samples, by the compiled outputs (the inputs are constant)."""
        outputs, ud = self.fused.module.cv_outputs.ctypes, self.fused.user_data
        if self.run.diagram.nu:
            ud[self.fused.v_slice][self.fused.ny :] = us[0]
        row = np.empty(y.shape[1])
        for i, t in enumerate(times.tolist()):
            x = np.ascontiguousarray(xs[:, i])
            outputs(t, x.ctypes.data, ud.ctypes.data, row.ctypes.data)
            y[i] = row

    def load(self, t: float, X: np.ndarray) -> None:
        """Start from the full state X at t (the external inputs are already in the user data).

        The first time, the held states' derivatives are checked to be zero: CVODE does
        not integrate them, so a block that declares a state held and moves it would give
        other results here than on the Python path. The check evaluates the blocks' Python
        derivatives (the statement the kernels follow): compiling the fused derivative as a
        function of its own only for this call cost seconds for every new diagram shape.
        """
        fused = self.fused
        if not self.held_checked:
            self.held_checked = True
            run = self.run
            dX = np.array(run.diagram.derivative(t, np.asarray(X, dtype=float), run.ufun(t)), dtype=float)
            check_held(run.diagram, np.setdiff1d(np.arange(dX.size), fused.continuous), t, dX)
        fused.load_state(X, self.cvode.y_array)

    def count(self) -> None:
        """Add CVODE's counters since the last restart to the totals."""
        if self.uncounted:
            for key, name in (("n_steps", "steps"), ("n_rhs", "rhs")):
                self.totals[key] += self.cvode.counter(name)
        self.uncounted = False

    def finish(self) -> dict[str, Any]:
        """The run's step and right-hand-side counts (CVODE's), and free CVODE; the first run of a
        shape notes that it is compiled (see :mod:`balsi.hybrid.compiled.ledger`)."""
        self.count()
        self.cvode.close()
        if not is_compiled(self.fused.name):
            record_compile(self.fused.name, self.run.diagram.nx, *self.compile_cost)
        return dict(self.totals)

    def restart(self, t: float, X: np.ndarray, t_bound: float) -> None:
        fused, run = self.fused, self.run
        ud = fused.user_data
        if run.diagram.nu:
            ud[fused.v_slice][fused.ny :] = run.ufun(t)
        ud[fused.mask_slice] = 0.0
        self.count()  # CVodeReInit restarts CVODE's counters
        self.load(t, X)
        self.cvode.restart(t, t_bound, self.directions)
        self.uncounted = True
        self.t_bound = t_bound
        self.at_root = False

    def advance(self) -> Crossing | None:
        run, fused, cv = self.run, self.fused, self.cvode
        U = run.ufun(float(cv.tret[0]))
        guards = run.guards
        lib = library()
        while True:
            if self.first_drive:  # its first call in a process compiles it (or loads it from numba's cache)
                cpu, wall = time.process_time(), time.perf_counter()
            flag, run.k_eval, n = drive(
                lib.addresses["CVode"], lib.addresses["CVodeGetDky"], fused.module.cv_outputs.address, cv.mem.value,
                cv.y, cv.yi, cv.tret, self.t_bound, self.t_eval, run.k_eval, self.at_root, self.one_step,
                fused.user_data, fused.layout, fused.continuous, *self.buffers(), guards.max_state,
            )
            if self.first_drive:
                self.first_drive = False
                self.compile_cost[0] += time.process_time() - cpu
                self.compile_cost[1] += time.perf_counter() - wall
            self.store(n, U)
            t_now = float(cv.tret[0])
            if flag < 0:
                self.fail(flag, t_now)
            X_now = fused.state()
            if flag == 3:
                guards.state(t_now, X_now)  # raises DivergenceError naming the state
            guards.clock(t_now)
            self.check_masked(t_now, X_now)
            self.at_root = flag == 4  # a root, with earlier samples still to record
            if flag == CV_ROOT_RETURN:
                hits = self.fired(t_now, X_now)
                if hits:
                    return Crossing(t_now, X_now, hits)
            elif flag == 1:
                return None

    def check_masked(self, t: float, X: np.ndarray) -> None:
        """Stop a run whose state went past a masked guard (see :class:`~balsi.hybrid.bound.Watch`)."""
        watch = self.run.watch
        if not watch.masked:
            return
        U = self.run.ufun(t)
        self.run.diagram.evaluate(t, X, U)
        for e in self.run.state_events:
            if id(e) in watch.masked:
                watch.check_overrun(e, t, e.guard(t, X, U))

    def fired(self, t_e: float, X: np.ndarray, found: np.ndarray | None = None) -> list[BoundEvent]:
        """The events of a root return; a guard a reset left at zero is masked instead.

        ``found`` holds the sign of each guard's crossing (0: none), CVODE's by default.
        """
        run, fused, watch = self.run, self.fused, self.run.watch
        if found is None:
            found = self.cvode.roots_found()
        U = run.ufun(t_e)
        run.diagram.evaluate(t_e, X, U)
        hits = []
        mask = fused.user_data[fused.mask_slice]
        for j, e in enumerate(run.state_events):
            if not found[j]:
                continue
            g = e.guard(t_e, X, U)
            d = e.decl.direction
            s = float(d) if d else (math.copysign(1.0, g) if g != 0.0 else float(found[j]))
            if watch.at_start(e, t_e):
                mask[j] = g if g != 0.0 else 1.0  # hold it on its side for this segment
                watch.mask(e, s)
                continue
            watch.signs[id(e)] = s
            watch.masked.pop(id(e), None)  # it was armed again, since it crossed
            hits.append(e)
        return hits

    def fail(self, flag: int, t: float) -> None:
        """Raise the error of a CVODE failure flag at t."""
        name = FLAG_NAMES.get(flag, f"flag {flag}")
        h = self.cvode.current_step()
        floor = self.run.guards.step_floor(t)
        if flag in (-1, -2, -3, -4) and abs(h) <= max(floor, 1e-14 * max(1.0, abs(t))):
            raise StiffnessError(
                f"CVODE stopped at t={t:.12g} with {name}: the step collapsed to {h:.3g} s "
                "(stiff or discontinuous? try method='BDF', or backend='python')"
            )
        hint = non_finite_report(self.run.diagram, self.run.ufun, t, self.fused.state())
        raise SimulationError(f"the ODE solver (CVODE) failed at t={t:.12g}: {name}{hint}")
