"""The controller FMU's own reference generator: which of a case's references it can generate.

The FMU evaluates the scenario's reference itself (``fmus/models/BaLSIController/reference.c``)
when its parameter ``reference_source`` is 1, so a host with only the plant and the controller
runs a moving reference; with 0 it reads the inputs ``q{i}_des``, ``qd{i}_des``, ``qdd{i}_des``.
The kinds are those a scenario can name (:mod:`balsi.control.references`): a constant
set-point, a sinusoid and a minimum-jerk move. A user's own reference (another
:class:`balsi.control.Reference` subclass, a :class:`balsi.control.TrajectoryReference`) has
no C form: such an export reads the inputs only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control.references import ConstantReference, MinimumJerkReference, Reference, SinusoidalReference
from ..core.errors import InvalidArgumentError

__all__ = ["ReferenceGenerator", "generator_of", "REFERENCE_KINDS", "REFERENCE_SOURCES"]

#: The ``reference_kind`` parameter: -1 none (the inputs only), then the scenario's kinds.
REFERENCE_KINDS = {None: -1, "constant": 0, "sinusoid": 1, "minimum_jerk": 2}
#: The ``reference_source`` parameter: 0 the inputs, 1 the FMU's generator.
REFERENCE_SOURCES = (0, 1)


def _zeros() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class ReferenceGenerator:
    """What the FMU's generator computes (its parameters ``ref_*``), and where the law reads from.

    Attributes
    ----------
    kind : {"constant", "sinusoid", "minimum_jerk"} or None
        None: the case's reference has no C form (the inputs only).
    amplitude, frequency, phase, offset : ndarray
        The sinusoid offset + amplitude · sin(frequency · t + phase) per joint; a constant
        set-point is the offset with amplitude 0.
    q_start, q_end : ndarray
        The minimum-jerk move's ends per joint.
    duration, t_start : float
        The move's length and start time.
    source : int
        The default of ``reference_source``: 1 (the generator) for a reference that moves,
        0 (the inputs, which start at the set-point) for a constant one, so that a host may
        still move the set-point through the inputs.
    """

    kind: str | None = None
    amplitude: np.ndarray = field(default_factory=_zeros)
    frequency: np.ndarray = field(default_factory=_zeros)
    phase: np.ndarray = field(default_factory=_zeros)
    offset: np.ndarray = field(default_factory=_zeros)
    q_start: np.ndarray = field(default_factory=_zeros)
    q_end: np.ndarray = field(default_factory=_zeros)
    duration: float = 1.0
    t_start: float = 0.0
    source: int = 0

    def per_joint(self, n: int) -> dict[str, np.ndarray]:
        """The per-joint parameter groups, each of length ``n`` (zeros where the kind has none)."""
        out = {}
        for name in ("amplitude", "frequency", "phase", "offset", "q_start", "q_end"):
            v = np.asarray(getattr(self, name), dtype=float)
            out[name] = v if v.size == n else np.zeros(n)
        return out


def generator_of(reference: Any, n: int, source: int | None = None) -> ReferenceGenerator:
    """The generator for a case's reference block.

    Parameters
    ----------
    reference : balsi.control.Reference
        The case's reference block.
    n : int
        The number of joints.
    source : {0, 1} or None
        Force ``reference_source`` (None: 1 for a moving reference, 0 for a set-point).

    Raises
    ------
    InvalidArgumentError
        For ``source = 1`` with a reference the FMU cannot generate, or another ``source``.

    Examples
    --------
    >>> from balsi.control import SinusoidalReference
    >>> g = generator_of(SinusoidalReference([0.5, 0.2], 1.0), 2)
    >>> g.kind, g.source, g.amplitude.tolist()
    ('sinusoid', 1, [0.5, 0.2])
    """
    if source is not None and (isinstance(source, bool) or source not in REFERENCE_SOURCES):
        raise InvalidArgumentError(f"reference_source: expected 0 (the inputs) or 1 (the generator), got {source!r}")
    own = isinstance(reference, Reference) and type(reference)._evaluate in (
        ConstantReference._evaluate, SinusoidalReference._evaluate, MinimumJerkReference._evaluate)
    gen = ReferenceGenerator()
    if own and isinstance(reference, ConstantReference):
        gen = ReferenceGenerator("constant", amplitude=np.zeros(n), frequency=np.zeros(n), phase=np.zeros(n),
                                 offset=np.array(reference.q_des, dtype=float), source=0)
    elif own and isinstance(reference, SinusoidalReference):
        gen = ReferenceGenerator("sinusoid", amplitude=np.array(reference.amplitude, dtype=float),
                                 frequency=np.array(reference.frequency, dtype=float),
                                 phase=np.array(reference.phase, dtype=float),
                                 offset=np.array(reference.offset, dtype=float), source=1)
    elif own and isinstance(reference, MinimumJerkReference):
        gen = ReferenceGenerator("minimum_jerk", q_start=np.array(reference.q_start, dtype=float),
                                 q_end=np.array(reference.q_end, dtype=float), duration=float(reference.duration),
                                 t_start=float(reference.t_start), source=1)
    if source is None:
        return gen
    if source == 1 and gen.kind is None:
        raise InvalidArgumentError(f"reference_source: the FMU cannot generate a {type(reference).__name__} "
                                   "(only the constant, sinusoid and minimum-jerk references); expected 0 (the "
                                   "inputs), got 1")
    return dataclasses.replace(gen, source=int(source))
