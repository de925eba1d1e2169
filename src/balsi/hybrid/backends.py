"""Which integrator runs a simulation: the backend option, and why a diagram runs where it does."""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from .integrator import Integrator
from .options import SimulationOptions
from .routing import FlatDiagram
from .scipy_integrator import ScipyIntegrator

__all__ = ["choose_integrator", "compiled_integrator", "Readiness", "readiness", "compile_notice",
           "compile_notices"]

#: Where the notice of a compilation goes in this context (None: standard error); see :func:`compile_notices`.
_NOTICE: contextvars.ContextVar[Callable[[str], None] | None] = contextvars.ContextVar("balsi_compile_notice",
                                                                                      default=None)


@dataclasses.dataclass(frozen=True)
class Readiness:
    """Whether a diagram can run compiled, and whether its shape is compiled on this machine.

    Parameters
    ----------
    compilable : bool
        Every block has a kernel (and the options allow the compiled backend).
    compiled : bool
        The diagram's fused module is compiled here (numba loads it from its disk cache).
    reason : str
        Why not, when it is not compilable.
    module : str
        The fused module's name ("" when not compilable).
    estimate : float
        Expected CPU seconds of compiling it (0 when compiled or not compilable).
    basis : str
        Where the estimate comes from.
    cache : str
        The folder the compiled code is cached in.
    plan : FusePlan or None
        The generated (not imported) module, for :func:`compiled_integrator`.
    """

    compilable: bool
    compiled: bool
    reason: str
    module: str = ""
    estimate: float = 0.0
    basis: str = ""
    cache: str = ""
    plan: Any = dataclasses.field(default=None, repr=False, compare=False)


def compile_notice(ready: Readiness, seconds: float | None = None) -> str:
    """The line that says a new shape is being compiled: how long it should take and where it is cached.

    Parameters
    ----------
    ready : Readiness
        The shape's readiness (its estimate and cache folder).
    seconds : float, optional
        The expected seconds, when the caller knows better than ``ready.estimate`` (a loaded machine).

    Examples
    --------
    >>> compile_notice(Readiness(True, False, "", "m", 12.3, "default", "/tmp/kernels"))
    'compiling the loop for this shape once (~12 s, cached in /tmp/kernels)'
    """
    expected = ready.estimate if seconds is None else seconds
    return f"compiling the loop for this shape once (~{expected:.0f} s, cached in {ready.cache})"


@contextlib.contextmanager
def compile_notices(say: Callable[[str], None] | None) -> Iterator[None]:
    """Send the notice of a compilation (:func:`compile_notice`) to ``say`` while the block runs.

    Outside such a block the notice goes to standard error. A command that reports progress its
    own way passes its writer; ``say=lambda text: None`` silences it (``--quiet``).

    Parameters
    ----------
    say : callable or None
        Writes one line (None: standard error).

    Examples
    --------
    >>> said = []
    >>> with compile_notices(said.append):
    ...     _announce(Readiness(True, False, "", "m", 3.0, "default", "/c"))
    >>> said
    ['compiling the loop for this shape once (~3 s, cached in /c)']
    """
    token = _NOTICE.set(say)
    try:
        yield
    finally:
        _NOTICE.reset(token)


def _announce(ready: Readiness) -> None:
    say = _NOTICE.get()
    text = compile_notice(ready)
    if say is not None:
        say(text)
        return
    sys.stderr.write(f"balsi: {text}\n")
    sys.stderr.flush()


def choose_integrator(
    options: SimulationOptions, diagram: FlatDiagram, params: Mapping[str, Any], events: Sequence[Any], inputs: Any,
) -> tuple[Integrator, str, str]:
    """The integrator of a run: (integrator, backend used, the reason).

    ``backend="python"`` takes scipy; ``"compiled"`` CVODE on the fused diagram (an
    :class:`~balsi.core.InvalidArgumentError` saying why when it cannot), compiling it first
    if its shape is new (and saying so, see :func:`compile_notices`); ``"auto"`` CVODE where it
    can and the shape is compiled on this machine already, else scipy: one run never repays a
    compilation (a study compiles a new shape when its runs repay it, see :mod:`balsi.analysis.ahead`).

    Examples
    --------
    >>> import control as ct
    >>> lag = ct.nlsys(lambda t, x, u, p: -x, None, states=1, outputs=1, inputs=0, name="lag")
    >>> choose_integrator(SimulationOptions(), FlatDiagram(lag), {}, (), None)[1:]
    ('python', "backend='python' asked for")
    """
    if options.backend == "python":
        return ScipyIntegrator(options), "python", "backend='python' asked for"
    ready = readiness(options, diagram, params, events, inputs)
    if ready.compilable and not ready.compiled:
        if options.backend == "auto":
            return ScipyIntegrator(options), "python", (
                f"the compiled code of this diagram shape is not on this machine yet (compiling it takes "
                f"~{ready.estimate:.0f} s of CPU, more than one run saves)")
        _announce(ready)
    plan = ready.plan
    compiled, reason = compiled_integrator(options, diagram, params, events, inputs, plan)
    if compiled is None:
        if options.backend == "compiled":
            raise InvalidArgumentError(f"backend='compiled' cannot run this diagram: {reason}")
        return ScipyIntegrator(options), "python", reason
    return compiled, "compiled", reason


def _not_compilable(options: SimulationOptions, inputs: Any) -> str | None:
    from ..core.kernels import numba_available

    if not numba_available():
        return "numba is not installed"
    if callable(inputs):
        return "the external inputs are a function of time (only constant inputs are compiled)"
    if np.ndim(options.rtol) != 0:
        return "rtol is a vector"
    return None


def readiness(
    options: SimulationOptions, diagram: FlatDiagram, params: Mapping[str, Any], events: Sequence[Any], inputs: Any,
) -> Readiness:
    """Whether the diagram can run compiled and whether its shape is compiled here, compiling nothing.

    Examples
    --------
    >>> import control as ct
    >>> lag = ct.nlsys(lambda t, x, u, p: -x, None, states=1, outputs=1, inputs=0, name="lag")
    >>> readiness(SimulationOptions(), FlatDiagram(lag), {}, (), None).compilable
    False
    """
    why = _not_compilable(options, inputs)
    if why is not None:
        return Readiness(False, False, why)
    from ..core.kernels import kernel_cache_dir
    from .compiled.fuse import NotCompilable, plan_fuse
    from .compiled.ledger import compile_estimate, is_compiled

    try:
        plan = plan_fuse(diagram, params, events)
    except NotCompilable as exc:
        return Readiness(False, False, str(exc))
    cache = str(kernel_cache_dir())
    if is_compiled(plan.name):
        return Readiness(True, True, "", plan.name, cache=cache, plan=plan)
    estimate, basis = compile_estimate(diagram.nx)
    return Readiness(True, False, "", plan.name, estimate, basis, cache, plan)


def compiled_integrator(
    options: SimulationOptions, diagram: FlatDiagram, params: Mapping[str, Any], events: Sequence[Any], inputs: Any,
    plan: Any = None,
) -> tuple[Integrator | None, str]:
    """CVODE on the fused diagram, or (None, why not); ``plan``: :func:`readiness`'s, if the caller has it."""
    why = _not_compilable(options, inputs)
    if why is not None:
        return None, why
    from .compiled.cvode_integrator import CvodeIntegrator, runs_points
    from .compiled.fuse import NotCompilable, fuse

    try:
        fused = fuse(diagram, params, events, plan)
    except NotCompilable as exc:
        return None, str(exc)
    integrator = CvodeIntegrator(fused, options)
    reason = f"every block has a compiled kernel ({integrator.name})"
    if runs_points(fused, options):
        reason += (f"; the communication points of {fused.sampled_leaf.path!r} run in compiled code "
                   "(DOPRI5 between them)")
    return integrator, reason
