"""The Python path's integrator: a scipy ODE solver on the flattened diagram.

Crossings are found by evaluating every armed guard at the end of each accepted step and
located on the solver's dense output (:func:`~balsi.hybrid.timing.locate_crossing`). With
an explicit method the crossing is then located again on states that end error-controlled
steps (:mod:`balsi.hybrid.event_step`), so the state an event's reset sees is as accurate
as a step end, not only as the interpolant.

The solver's error norm is a root mean square over its components, and the blocks' held
states (:mod:`balsi.hybrid.held`) always contribute zero error to it: n_h of them among n states
would loosen the step control of the others by √(n / (n − n_h)). The tolerances are scaled by
√((n − n_h) / n) instead, which gives the norm of the continuous states alone (what CVODE,
which integrates only those, controls) at no cost per step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import OdeSolver

from ..core.errors import InvalidArgumentError, SimulationError
from .bound import BoundEvent
from .event_step import EventStep, refine_crossing
from .held import check_held, held_indices
from .integrator import Crossing, Integrator, RunState, non_finite_report
from .options import SimulationOptions
from .timing import locate_crossing, location_tol, time_tol
from .tolerances import MIN_RTOL, state_tolerances

__all__ = ["ScipyIntegrator"]


class ScipyIntegrator(Integrator):
    """A scipy ``OdeSolver`` restarted at every segment.

    Parameters
    ----------
    options : SimulationOptions
        Method, tolerances, largest and first step.

    Examples
    --------
    >>> ScipyIntegrator(SimulationOptions()).name
    'scipy DOP853'
    """

    def __init__(self, options: SimulationOptions) -> None:
        self.options = options
        self.solver_cls: Any = options.solver  # scipy-stubs type OdeSolver's base signature only
        self.name = f"scipy {self.solver_cls.__name__}"
        self.totals = {"n_steps": 0, "n_rhs": 0}
        self.solver: OdeSolver | None = None
        self.held = np.zeros(0, dtype=int)
        self.held_checked = False
        self.t_bound = 0.0
        self.tolerances: dict[str, Any] = {"rtol": options.rtol, "atol": options.atol, "max_step": options.max_step}

    def attach(self, run: RunState) -> None:
        super().attach(run)
        rtol, atol = state_tolerances(run.diagram, self.options)  # the blocks' precise states tighter
        self.held = held_indices(run.diagram)
        self.held_checked = False
        n = run.diagram.nx
        undiluted = math.sqrt((n - self.held.size) / n) if n > self.held.size else 1.0
        self.tolerances.update(rtol=_scaled(rtol, undiluted, MIN_RTOL), atol=_scaled(atol, undiluted))

    def restart(self, t: float, X: np.ndarray, t_bound: float) -> None:
        diagram, ufun = self.run.diagram, self.run.ufun
        if not self.held_checked:  # once a run: the tolerances' scaling holds for states that do not move
            self.held_checked = True
            check_held(diagram, self.held, t, np.asarray(diagram.derivative(t, X, ufun(t)), dtype=float))

        def fun(tt: float, xx: np.ndarray) -> np.ndarray:
            return diagram.derivative(tt, xx, ufun(tt))

        opts = self.options
        h0 = None if opts.first_step is None else min(opts.first_step, t_bound - t)
        try:
            self.solver = self.solver_cls(fun, t, X, t_bound, first_step=h0, **self.tolerances)
        except ValueError as exc:
            raise InvalidArgumentError(f"solver settings rejected: {exc}") from exc
        self.t_bound = t_bound

    def state(self) -> np.ndarray:
        assert self.solver is not None
        return np.array(self.solver.y, dtype=float)

    def interpolate(self, times: np.ndarray) -> np.ndarray:
        assert self.solver is not None
        return self.solver.dense_output()(times)

    def finish(self) -> dict[str, Any]:
        return dict(self.totals)

    def advance(self) -> Crossing | None:
        solver, run = self.solver, self.run
        assert solver is not None
        guards = run.guards
        try:
            while solver.status == "running":
                message = solver.step()
                if solver.status == "failed":
                    self._fail(solver, message)
                self.totals["n_steps"] += 1
                ta, tb, Xb = solver.t_old, solver.t, solver.y
                if Xb.size and not np.max(np.abs(Xb)) <= guards.max_state and np.all(np.isfinite(Xb)):
                    # Diverged within this step: record up to the first exceedance, then stop.
                    sol = solver.dense_output()
                    t_d, X_d = guards.first_exceedance(ta, tb, sol)
                    run.record_grid(sol, t_d, inclusive=False)
                    run.record(t_d, X_d)
                    guards.state(t_d, X_d)
                guards.state(tb, Xb)
                guards.step(ta, tb, Xb, tb >= self.t_bound)
                guards.clock(tb)
                hits = run.crossings(tb, Xb)
                if hits:
                    found = self._first(hits, ta, tb)
                    if found is not None:
                        return found
                if run.t_eval is None:
                    run.record(tb, Xb)
                elif run.k_eval < run.t_eval.size and run.t_eval[run.k_eval] <= tb:
                    run.record_grid(solver.dense_output(), tb, inclusive=True)
        finally:
            self.totals["n_rhs"] += solver.nfev
            solver.nfev = 0  # counted once, though a failure may come back here
        return None

    def _fail(self, solver: OdeSolver, message: str | None) -> None:
        run = self.run
        hint = self._diagnose(solver)
        if not hint and run.guards.explicit:
            hint = f"; stiff? try method='Radau' or method='BDF' (the {run.guards.method} method is explicit)"
        raise SimulationError(f"the ODE solver failed at t={solver.t:.12g}: {message}{hint}")

    def _diagnose(self, solver: OdeSolver) -> str:
        """Name the non-finite signals or derivatives near a solver failure.

        The failed trial point is not exposed by scipy, so probe the last state at the last
        time and just after it (within the last attempted step).
        """
        t, X = solver.t, solver.y
        h = float(getattr(solver, "h_abs", 0.0) or 0.0)
        for tt in (t, t + h, t + 1e-9 * max(1.0, abs(t)), t + 1e-6 * max(1.0, abs(t))):
            text = non_finite_report(self.run.diagram, self.run.ufun, tt, X)
            if text:
                return text
        return ""

    def _first(self, hits: list[BoundEvent], ta: float, tb: float) -> Crossing | None:
        """The earliest crossings of this step (within the simultaneity tolerance), or None."""
        assert self.solver is not None
        sol = self.solver.dense_output()
        found = self._locate(hits, ta, tb, sol)
        if not found:
            return None
        t_first = min(tc for tc, _ in found)
        batch = [(tc, e) for tc, e in found if tc <= t_first + time_tol(t_first)]
        # The instant is the latest crossing of the batch, so every guard in it is on its
        # crossing side in x-.
        t_e = max(tc for tc, _ in batch)
        events = [e for _, e in batch]
        t_e, X_e = self._refine(events, ta, tb, t_e, sol) if self.options.explicit else (t_e, sol(t_e))
        self.run.record_grid(sol, t_e, inclusive=False)
        return Crossing(t_e, X_e, events)

    def _refine(self, events: list[BoundEvent], ta: float, tb: float, t_e: float, sol: Any) -> tuple[float, np.ndarray]:
        """The crossing of a batch and its state, located on the ends of fresh steps from ta.

        The batch fires when its last guard crosses: the level is the smallest of the
        oriented guards. Where the fresh steps fail (a non-finite state), the dense
        output's crossing and state stand.
        """
        assert self.solver is not None
        diagram, ufun, signs = self.run.diagram, self.run.ufun, self.run.watch.signs

        y_old = self.solver.y_old  # type: ignore[attr-defined]  # every Runge-Kutta solver has it
        f_old = np.array(diagram.derivative(ta, y_old, ufun(ta)), dtype=float)
        calls = [1]

        def fun(tt: float, xx: np.ndarray) -> np.ndarray:
            # Every fresh step starts at (ta, y_old): its first derivative is computed once.
            if tt == ta and np.array_equal(xx, y_old):
                return f_old.copy()
            calls[0] += 1
            return diagram.derivative(tt, xx, ufun(tt))

        def level_of(tt: float, xx: np.ndarray) -> float:
            uu = ufun(tt)
            diagram.evaluate(tt, xx, uu)
            return min(signs[id(e)] * e.guard(tt, xx, uu) for e in events)

        steps = EventStep(self.solver_cls, fun, ta, y_old, self.tolerances)
        # The level's rate near t_e on the dense output, for the Newton steps.
        # A central difference over a small fraction of the step: its truncation error is
        # second order, and a slope right to 1e-6 lets one Newton step settle the crossing.
        dt = 1e-4 * min(t_e - ta, tb - t_e)
        slope = (level_of(t_e + dt, sol(t_e + dt)) - level_of(t_e - dt, sol(t_e - dt))) / (2 * dt) if dt > 0.0 else 0.0
        try:
            t_new = refine_crossing(lambda tt: level_of(tt, steps.state(tt)), t_e, ta, tb, slope, location_tol(tb))
        finally:
            self.totals["n_rhs"] += calls[0]
        if t_new is None:
            return t_e, sol(t_e)
        return t_new, steps.state(t_new).copy()

    def _locate(self, hits: list[BoundEvent], ta: float, tb: float, sol: Any) -> list[tuple[float, BoundEvent]]:
        """Locate each crossing in (ta, tb]; return [(time, event)].

        A guard that the previous instant's resets moved, and that crosses within the
        simultaneity tolerance of the segment's start, sat at zero up to rounding there (a
        reset left it at −2e-16, say): it does not fire, and is re-armed only when it leaves
        its crossing side (:meth:`~balsi.hybrid.bound.Watch.mask`). A guard no reset touched
        fires as usual.
        """
        diagram, ufun, watch = self.run.diagram, self.run.ufun, self.run.watch
        xtol = location_tol(tb)
        found = []
        for e in hits:
            s = watch.signs[id(e)]

            def h(tt: float, e: BoundEvent = e, s: float = s) -> float:
                xx, uu = sol(tt), ufun(tt)
                diagram.evaluate(tt, xx, uu)
                return s * e.guard(tt, xx, uu)

            tc = locate_crossing(h, ta, tb, h(ta), h(tb), xtol)
            if watch.at_start(e, tc):
                watch.mask(e, s)
            else:
                found.append((tc, e))
        return found


def _scaled(tolerance: Any, factor: float, floor: float = 0.0) -> Any:
    """A scalar or per-state tolerance times ``factor``, at least ``floor`` (a scalar stays a float:
    implicit methods take one)."""
    arr = np.maximum(np.asarray(tolerance, dtype=float) * factor, floor)
    return float(arr) if arr.ndim == 0 else arr
