"""What the compiled backend needs to step a co-simulation FMU at its communication points.

A co-simulation block's communication points are instants of two timed events
(``publish`` the FMU's outputs, then ``step`` it with the diagram's inputs). On the
Python path each is an event iteration and a solver restart. The compiled backend
instead runs them inside its driver, calling the FMU's own C functions, so a
communication point costs one ``doStep`` and the blocks' work. It hands an instant back
to Python whenever something else happens there (another block's event, a guard that
the published outputs make cross, a failing step), so the semantics stay the Python
path's; the event log and the x⁻/x⁺ samples of every communication point are the same.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["SampledFMU"]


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
    n_outputs, i_t0, i_count : int
        Outputs held in the first states; positions of ``comm_t0`` and ``comm_count``.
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
    i_t0: int
    i_count: int
    step_failed: Any
    io_failed: Any
