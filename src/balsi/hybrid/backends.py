"""Which integrator runs a simulation: the backend option, and why a diagram runs where it does."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from .integrator import Integrator
from .options import SimulationOptions
from .routing import FlatDiagram
from .scipy_integrator import ScipyIntegrator

__all__ = ["choose_integrator", "compiled_integrator"]


def choose_integrator(
    options: SimulationOptions, diagram: FlatDiagram, params: Mapping[str, Any], events: Sequence[Any], inputs: Any,
) -> tuple[Integrator, str, str]:
    """The integrator of a run: (integrator, backend used, the reason).

    ``backend="python"`` takes scipy; ``"compiled"`` CVODE on the fused diagram (an
    :class:`~balsi.core.InvalidArgumentError` saying why when it cannot); ``"auto"``
    CVODE where it can, else scipy.

    Examples
    --------
    >>> import control as ct
    >>> lag = ct.nlsys(lambda t, x, u, p: -x, None, states=1, outputs=1, inputs=0, name="lag")
    >>> choose_integrator(SimulationOptions(), FlatDiagram(lag), {}, (), None)[1:]
    ('python', "backend='python' asked for")
    """
    if options.backend == "python":
        return ScipyIntegrator(options), "python", "backend='python' asked for"
    compiled, reason = compiled_integrator(options, diagram, params, events, inputs)
    if compiled is None:
        if options.backend == "compiled":
            raise InvalidArgumentError(f"backend='compiled' cannot run this diagram: {reason}")
        return ScipyIntegrator(options), "python", reason
    return compiled, "compiled", reason


def compiled_integrator(
    options: SimulationOptions, diagram: FlatDiagram, params: Mapping[str, Any], events: Sequence[Any], inputs: Any,
) -> tuple[Integrator | None, str]:
    """CVODE on the fused diagram, or (None, why not)."""
    from ..core.kernels import numba_available

    if not numba_available():
        return None, "numba is not installed"
    if callable(inputs):
        return None, "the external inputs are a function of time (only constant inputs are compiled)"
    if np.ndim(options.rtol) != 0:
        return None, "rtol is a vector"
    from .compiled.cvode_integrator import CvodeIntegrator, runs_points
    from .compiled.fuse import NotCompilable, fuse

    try:
        fused = fuse(diagram, params, events)
    except NotCompilable as exc:
        return None, str(exc)
    integrator = CvodeIntegrator(fused, options)
    reason = f"every block has a compiled kernel ({integrator.name})"
    if runs_points(fused, options):
        reason += (f"; the communication points of {fused.sampled_leaf.path!r} run in compiled code "
                   "(DOPRI5 between them)")
    return integrator, reason
