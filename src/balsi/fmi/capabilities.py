"""Capability flags of an FMU interface, read from ``modelDescription.xml`` directly.

fmpy 0.3.32 reads some flags for FMI 2.0 only: for FMI 3.0 it leaves
``providesDirectionalDerivatives`` and ``needsCompletedIntegratorStep`` at False.
This module reads both standards' spellings itself:

========================  =========================================  =======================================
flag                      FMI 2.0                                    FMI 3.0
========================  =========================================  =======================================
directional derivatives   ``providesDirectionalDerivative``          ``providesDirectionalDerivatives``
completed step needed     ``completedIntegratorStepNotNeeded="false"`` ``needsCompletedIntegratorStep="true"``
                          (the default)                              (default false)
========================  =========================================  =======================================
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import FMUError, InvalidArgumentError

__all__ = ["Capabilities", "read_capabilities"]

_TRUE = {"true", "1"}


@dataclass(frozen=True)
class Capabilities:
    """What one interface of an FMU declares.

    Parameters
    ----------
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    interface : str
        ``"me"`` or ``"cs"``.
    provides_directional_derivatives : bool
        The FMU computes directional derivatives (``fmi{2,3}GetDirectionalDerivative``).
    needs_completed_integrator_step : bool
        The importer must call completedIntegratorStep after every accepted step (Model Exchange).

    Examples
    --------
    >>> Capabilities("3.0", "me", True, False).provides_directional_derivatives
    True
    """

    fmi_version: str
    interface: str
    provides_directional_derivatives: bool
    needs_completed_integrator_step: bool


def read_capabilities(model_description: str | os.PathLike[str], interface: str) -> Capabilities:
    """Read the flags of one interface from an extracted ``modelDescription.xml``.

    Parameters
    ----------
    model_description : path-like
        The ``modelDescription.xml`` file (of an extracted FMU).
    interface : {"me", "cs"}
        The interface whose element is read.

    Returns
    -------
    Capabilities

    Raises
    ------
    FMUError
        If the file is not a model description or lacks the interface.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "modelDescription.xml"
    >>> _ = p.write_text('<fmiModelDescription fmiVersion="3.0"><ModelExchange modelIdentifier="m" '
    ...                  'providesDirectionalDerivatives="true"/></fmiModelDescription>')
    >>> read_capabilities(p, "me")
    Capabilities(fmi_version='3.0', interface='me', provides_directional_derivatives=True,
                 needs_completed_integrator_step=False)
    """
    if interface not in ("me", "cs"):
        raise InvalidArgumentError(f"interface must be 'me' or 'cs', got {interface!r}")
    path = Path(model_description)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise FMUError(f"{path}: cannot read the model description: {exc}") from exc
    version = str(root.get("fmiVersion", ""))
    tag = "ModelExchange" if interface == "me" else "CoSimulation"
    element = root.find(tag)
    if root.tag != "fmiModelDescription" or element is None:
        raise FMUError(f"{path}: no <{tag}> element in an fmiModelDescription")
    if version.startswith("3"):
        dd = element.get("providesDirectionalDerivatives", "false") in _TRUE
        needs = interface == "me" and element.get("needsCompletedIntegratorStep", "false") in _TRUE
    else:
        dd = element.get("providesDirectionalDerivative", "false") in _TRUE
        needs = interface == "me" and element.get("completedIntegratorStepNotNeeded", "false") not in _TRUE
    return Capabilities("3.0" if version.startswith("3") else version, interface, dd, needs)
