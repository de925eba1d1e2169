"""The Python path's integrator: a scipy ODE solver on the flattened diagram.

Crossings are found by evaluating every armed guard at the end of each accepted step and
located on the solver's dense output (:func:`~balsi.hybrid.timing.locate_crossing`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.integrate import OdeSolver

from ..core.errors import InvalidArgumentError, SimulationError
from .bound import BoundEvent
from .integrator import Crossing, Integrator, non_finite_report
from .options import SimulationOptions
from .timing import locate_crossing, location_tol, time_tol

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
        self.t_bound = 0.0

    def restart(self, t: float, X: np.ndarray, t_bound: float) -> None:
        diagram, ufun = self.run.diagram, self.run.ufun

        def fun(tt: float, xx: np.ndarray) -> np.ndarray:
            return diagram.derivative(tt, xx, ufun(tt))

        opts = self.options
        h0 = None if opts.first_step is None else min(opts.first_step, t_bound - t)
        try:
            self.solver = self.solver_cls(fun, t, X, t_bound, rtol=opts.rtol, atol=opts.atol,
                                          max_step=opts.max_step, first_step=h0)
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
        self.run.record_grid(sol, t_e, inclusive=False)
        return Crossing(t_e, sol(t_e), [e for _, e in batch])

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
