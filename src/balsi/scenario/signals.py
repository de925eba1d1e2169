"""``[plant] signals``: balsi's signal names mapped onto a plant's own variable names.

A plant FMU exported by a modelling tool names its torque input and its angle and rate
outputs as its author chose (``M_A``, ``phiA``, ``wA``); the diagram connects blocks by
balsi's names (``tau1``, ``q1``, ``qd1``). ``signals = { tau1 = "M_A", q1 = "phiA",
qd1 = "wA" }`` maps one onto the other: every balsi signal the model needs is either
mapped or exists under its own name, a torque maps to an input and an angle or rate to an
output. The checks here run on the plant's declared variables, before an FMU's binary is
loaded, and each error names the scenario key and lists the variables of the right
causality.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..core.errors import ScenarioError

__all__ = ["plant_rename", "rename_block_signals", "KEY"]

#: The scenario key of the map.
KEY = "plant.signals"


def _listing(names: Sequence[str]) -> str:
    return ", ".join(names) if names else "none"


def plant_rename(
    signals: Mapping[str, str],
    model_signals: Mapping[str, Sequence[str]],
    inputs: Sequence[str],
    outputs: Sequence[str],
    plant: str,
    others: Sequence[str] = (),
) -> dict[str, str]:
    """Check a signal map against a plant's variables; ``{plant variable: balsi signal}``.

    Parameters
    ----------
    signals : mapping
        ``{balsi signal: plant variable}`` (``plant.signals``).
    model_signals : mapping
        The identification model's signal names (``tau``, ``q``, ``qd``).
    inputs, outputs : sequence of str
        The plant's input and output names, as it declares them.
    plant : str
        What the plant is, for messages (an FMU's file name).
    others : sequence of str
        The plant's other variable names (parameters, locals), for messages.

    Returns
    -------
    dict
        The rename map, plant variable → balsi signal (what :func:`balsi.fmi.load` takes).

    Raises
    ------
    ScenarioError
        A key that is not one of the model's signals, a variable the plant does not have
        (or of the wrong causality), or a needed signal neither mapped nor present.

    Examples
    --------
    >>> sig = {"tau": ["tau1"], "q": ["q1"], "qd": ["qd1"]}
    >>> plant_rename({"tau1": "M_A", "q1": "phiA", "qd1": "wA"}, sig, ["M_A", "M_B"], ["phiA", "wA"], "drive.fmu")
    {'M_A': 'tau1', 'phiA': 'q1', 'wA': 'qd1'}
    >>> plant_rename({"tau1": "M_C"}, sig, ["M_A", "M_B"], ["q1", "qd1"], "drive.fmu")
    Traceback (most recent call last):
    ...
    balsi.core.errors.ScenarioError: plant.signals.tau1: expected an input of drive.fmu (M_A, M_B), got "M_C"
    """
    wanted = {s: "input" for s in model_signals["tau"]}
    wanted.update({s: "output" for s in list(model_signals["q"]) + list(model_signals["qd"])})
    by_causality = {"input": list(inputs), "output": list(outputs)}
    for name, target in signals.items():
        if name not in wanted:
            raise ScenarioError(f"{KEY}.{name}: unknown balsi signal; expected one of {_listing(list(wanted))} "
                                "(the identification model's torques, angles and rates)")
        causality = wanted[name]
        if target not in by_causality[causality]:
            found = ""
            if target in by_causality["output" if causality == "input" else "input"] or target in others:
                found = f" ({target!r} is not an {causality} of it)"
            raise ScenarioError(f"{KEY}.{name}: expected an {causality} of {plant} "
                                f"({_listing(by_causality[causality])}), got \"{target}\"{found}")
    rename = {target: name for name, target in signals.items()}
    for name, causality in wanted.items():
        if name in signals:
            clash = name in by_causality[causality] and name not in rename
            if clash:
                raise ScenarioError(f"{KEY}.{name}: {plant} has an {causality} named {name} too; map that one "
                                    "to another name, or leave this signal unmapped")
            continue
        if name not in by_causality[causality] or name in rename:
            raise ScenarioError(f"{KEY}.{name}: missing; {plant} has no {causality} named {name}: map it to "
                                f"one of its {causality}s ({_listing(by_causality[causality])})")
    return rename


def rename_block_signals(block: Any, signals: Mapping[str, str], model_signals: Mapping[str, Sequence[str]]) -> Any:
    """A factory's block with its inputs and outputs renamed by ``plant.signals`` (in place).

    Parameters
    ----------
    block : control.InputOutputSystem
        The block a plant factory returned (made for this build).
    signals : mapping
        ``{balsi signal: block signal}``.
    model_signals : mapping
        The identification model's signal names.

    Returns
    -------
    control.InputOutputSystem
        ``block``, its signal names changed.

    Examples
    --------
    >>> import control as ct
    >>> b = ct.nlsys(lambda t, x, u, p: u, lambda t, x, u, p: x, inputs=["F"], outputs=["x"], states=1)
    >>> rename_block_signals(b, {"tau1": "F", "q1": "x"}, {"tau": ["tau1"], "q": ["q1"], "qd": []}).input_labels
    ['tau1']
    """
    rename = plant_rename(signals, model_signals, list(block.input_labels), list(block.output_labels),
                          f"the block {block.name!r}")
    block.set_inputs([rename.get(n, n) for n in block.input_labels])
    block.set_outputs([rename.get(n, n) for n in block.output_labels])
    return block
