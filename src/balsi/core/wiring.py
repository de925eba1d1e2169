"""Closing a loop of python-control blocks by signal name, without re-parsing the names."""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import control as ct

__all__ = ["connect_by_name"]

# A plain signal or system name: python-control's parser takes it literally (no slice, no vector base
# name, no sign, no dotted path), so connecting it by index is the same as connecting it by name.
_PLAIN = re.compile(r"[A-Za-z_]\w*")


def _plain(names: Any) -> bool:
    return all(isinstance(s, str) and _PLAIN.fullmatch(s) is not None for s in names)


def connect_by_name(systems: Sequence[Any], outputs: Sequence[str], *, name: str | None = None) -> Any:
    """Interconnect blocks by signal name, as ``control.interconnect`` does with no connection list.

    Every block input is wired to each block output of the same name; the closed loop has no
    inputs and the ``outputs`` named (each the sum of the block outputs of that name). The result
    is the system ``control.interconnect(systems, inputs=[], outputs=outputs, name=name,
    check_unused=False)`` returns (same signals, states, parameters and maps). When every name is
    plain (a Python identifier), the connections are handed to python-control as indices, which
    skips its signal-name parsing (most of the cost of building a loop); any other name goes
    through ``control.interconnect`` itself, with its own errors.

    Parameters
    ----------
    systems : sequence of control.InputOutputSystem
        The blocks, in the order of the closed loop's state vector.
    outputs : sequence of str
        Block output names that the closed loop exposes, in order.
    name : str, optional
        The closed loop's name.

    Returns
    -------
    control.InterconnectedSystem

    Examples
    --------
    >>> import control as ct
    >>> lag = ct.nlsys(lambda t, x, u, p: -x + u, lambda t, x, u, p: x, inputs=["u"], outputs=["x"],
    ...                states=1, name="lag")
    >>> gain = ct.nlsys(None, lambda t, x, u, p: -2 * u, inputs=["x"], outputs=["u"], name="gain")
    >>> loop = connect_by_name([lag, gain], ["x", "u"], name="loop")
    >>> loop.output_labels, loop.connect_map.tolist()
    (['x', 'u'], [[0.0, 1.0], [1.0, 0.0]])
    """
    systems, outputs = list(systems), list(outputs)
    sys_names = [s.name for s in systems]
    fast = (
        _plain(sys_names)
        and len(set(sys_names)) == len(sys_names)
        and _plain(outputs)
        and not set(outputs) & set(sys_names)
        and all(_plain(s.input_labels) and _plain(s.output_labels) for s in systems)
    )
    out_index = [s.output_index for s in systems]
    sources = [[(k, idx[y]) for k, idx in enumerate(out_index) if y in idx] for y in outputs] if fast else []
    if not fast or not all(sources):  # not plain, or an output no block gives: python-control's own path and errors
        return ct.interconnect(systems, inputs=[], outputs=outputs, name=name, check_unused=False)
    system = ct.InterconnectedSystem(systems, connections=[], inplist=[], outlist=[], inputs=[], outputs=outputs,
                                     name=name)
    # The maps control.interconnect builds, filled in directly: block input u <- every block output named u
    # (the implicit wiring), closed-loop output y <- every block output named y.
    offset = system.output_offset
    for i, s in enumerate(systems):
        for j, u in enumerate(s.input_labels):
            for k, idx in enumerate(out_index):
                if u in idx:
                    system.connect_map[system.input_offset[i] + j, offset[k] + idx[u]] += 1
    for row, found in enumerate(sources):
        for k, m in found:
            system.output_map[row, offset[k] + m] += 1
    if all(isinstance(s, ct.StateSpace) for s in system.syslist):
        system = ct.LinearICSystem(system, None)
    system.connection_type = "implicit"  # as control.interconnect records it (check_unused_signals reads it)
    return system
