"""The block base class: a python-control system that can declare events and held states."""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import control as ct
import numpy as np

from .errors import InvalidArgumentError
from .events import StateEvent, TimedEvent
from .kernels import BlockKernel

__all__ = ["HybridIOSystem"]

Initializer = Callable[[float, np.ndarray, np.ndarray, Mapping[str, Any]], np.ndarray]


class HybridIOSystem(ct.NonlinearIOSystem):
    """A :class:`control.NonlinearIOSystem` that also carries hybrid information.

    It behaves exactly like a ``NonlinearIOSystem`` inside ``control.interconnect``
    and ``control.input_output_response``. The extra attributes are read by
    :func:`balsi.simulate` (and by the analysis tools); before each run the simulator
    also tells every block the run's solver tolerances (:meth:`set_run_tolerances`).

    Parameters
    ----------
    updfcn, outfcn : callable or None
        As for ``control.NonlinearIOSystem``.
    events : sequence of StateEvent or TimedEvent, optional
        Events in terms of this block's own state and input vectors.
    held_states : sequence of str, optional
        Names of states that change only at events (their derivative is zero).
    precise_states : sequence of str, optional
        Names of states the block needs integrated more tightly than the solver tolerance,
        because it amplifies their errors (the identifier's moments, whose combinations an
        ill-conditioned batch magnifies): the simulator integrates them at a fixed fraction
        of ``rtol`` and ``atol`` (:mod:`balsi.hybrid.tolerances`).
    feedthrough : bool, optional
        Whether the outputs depend directly on the inputs. None lets the simulator
        find out by probing the output function.
    initializer : callable, optional
        ``initializer(t0, x, u, params) -> x`` applied once before integration, after
        the diagram's inputs are known (as in an FMU's initialisation mode).
    default_state : array_like, optional
        The block's initial state used when the caller does not give one.
    kernel : BlockKernel or callable, optional
        The block's compiled form for the compiled backend of :func:`balsi.simulate`
        (see :mod:`balsi.core.kernels`): a :class:`~balsi.core.kernels.BlockKernel`, or
        ``kernel(params) -> BlockKernel | None``. Without one the block runs in Python.
    **kwargs
        Passed to ``control.NonlinearIOSystem`` (inputs, outputs, states, name, ...).

    Examples
    --------
    >>> import numpy as np
    >>> blk = HybridIOSystem(lambda t, x, u, p: -x + u, None, inputs=["u"], states=["x"],
    ...                      outputs=["x"], feedthrough=False, name="lag")
    >>> blk.nstates, blk.feedthrough
    (1, False)
    """

    def __init__(
        self,
        updfcn: Any,
        outfcn: Any = None,
        *,
        events: Sequence[StateEvent | TimedEvent] = (),
        held_states: Sequence[str] = (),
        precise_states: Sequence[str] = (),
        feedthrough: bool | None = None,
        initializer: Initializer | None = None,
        default_state: Any = None,
        kernel: BlockKernel | Callable[[Mapping[str, Any]], BlockKernel | None] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(updfcn, outfcn, **kwargs)
        events = tuple(events)
        for ev in events:
            if not isinstance(ev, (StateEvent, TimedEvent)):
                raise InvalidArgumentError(
                    f"{self.name}: events must be StateEvent or TimedEvent, got {type(ev).__name__}"
                )
        names = [ev.name for ev in events]
        if len(set(names)) != len(names):
            raise InvalidArgumentError(f"{self.name}: event names must be unique, got {names}")
        declared: dict[str, Sequence[str]] = {"held_states": held_states, "precise_states": precise_states}
        for key, listed in declared.items():
            unknown = [s for s in listed if s not in self.state_index]
            if unknown:
                raise InvalidArgumentError(f"{self.name}: {key} {unknown} are not states of the block")
        self.events = events
        self.held_states = tuple(held_states)
        self.precise_states = tuple(precise_states)
        self.feedthrough = feedthrough
        self.initializer = initializer
        if kernel is not None and not (isinstance(kernel, BlockKernel) or callable(kernel)):
            raise InvalidArgumentError(
                f"{self.name}: kernel must be a BlockKernel or a callable, got {type(kernel).__name__}"
            )
        self._kernel = kernel
        if default_state is None:
            self.default_state = np.zeros(self.nstates)
        else:
            x = np.asarray(default_state, dtype=float).reshape(-1)
            if x.size != self.nstates:
                raise InvalidArgumentError(
                    f"{self.name}: default_state has length {x.size}, expected {self.nstates}"
                )
            self.default_state = x

    def __deepcopy__(self, memo: dict) -> HybridIOSystem:
        # python-control deep-copies duplicated blocks; share the (possibly heavy)
        # callables and solver objects, copy only the bookkeeping that names change.
        new = copy.copy(self)
        for attr in ("input_index", "output_index", "state_index", "params", "_current_params"):
            if hasattr(self, attr):
                setattr(new, attr, copy.deepcopy(getattr(self, attr), memo))
        new.default_state = self.default_state.copy()
        return new

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The block's compiled kernel for ``params`` (None: the block runs in Python).

        Subclasses override this to give their kernels; see :mod:`balsi.core.kernels`.

        Parameters
        ----------
        params : mapping
            The block's current parameters.

        Examples
        --------
        >>> blk = HybridIOSystem(lambda t, x, u, p: -x, None, inputs=0, states=1, outputs=1)
        >>> blk.compiled_kernel({}) is None
        True
        """
        if self._kernel is None or isinstance(self._kernel, BlockKernel):
            return self._kernel
        return self._kernel(params)

    def set_run_tolerances(self, rtol: float | tuple[float, ...], atol: float | tuple[float, ...]) -> None:
        """Hear the solver tolerances of the run about to start (the default ignores them).

        :func:`balsi.simulate` calls this on every block of the diagram once per run, after
        it has resolved its options and before the initializers, so a block whose own
        numerics depend on how accurately its inputs and states are integrated (the BaLSI
        identifier's threshold floor and acceptance test) can follow each run's tolerances.
        A block must not keep anything from one run that the next one's call does not set.

        Parameters
        ----------
        rtol, atol : float or tuple of float
            The run's ``rtol`` and ``atol`` (:class:`balsi.hybrid.SimulationOptions`), as
            given: a number, or one per state of the whole diagram in its state order.

        Examples
        --------
        >>> blk = HybridIOSystem(lambda t, x, u, p: -x, None, inputs=0, states=1, outputs=1)
        >>> blk.set_run_tolerances(1e-9, 1e-11) is None
        True
        """

    @property
    def held_state_indices(self) -> tuple[int, ...]:
        """Indices of the held states in this block's state vector."""
        return tuple(self.state_index[s] for s in self.held_states)

    @property
    def precise_state_indices(self) -> tuple[int, ...]:
        """Indices of the precise states in this block's state vector."""
        return tuple(self.state_index[s] for s in self.precise_states)
