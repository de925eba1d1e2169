"""A constant estimate: the block that replaces the identifier when adaptation is off."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..control.certainty_equivalence import estimate_names
from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector
from ..core.kernels import BlockKernel

__all__ = ["FixedEstimate"]


class FixedEstimate(HybridIOSystem):
    """Outputs a constant θ̂ as ``{p}_hat`` signals (no state, no events).

    Parameters
    ----------
    theta : array_like
        The estimate.
    parameter_names : sequence of str
        Names of its entries.
    name : str
        Block name.

    Examples
    --------
    >>> FixedEstimate([1.0, 2.0], ["a", "b"]).output_labels
    ['a_hat', 'b_hat']
    """

    def __init__(self, theta: Any, parameter_names: Sequence[str], name: str = "estimate") -> None:
        names = tuple(parameter_names)
        value = as_vector(theta, "theta", len(names))
        self.theta = value
        self.parameter_names = names

        def outfcn(t: float, x: Any, u: Any, params: Any) -> np.ndarray:
            return value

        super().__init__(None, outfcn, inputs=[], outputs=estimate_names(names), name=name, feedthrough=False)

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The compiled output: the constant θ̂ (:func:`balsi.control.kernels.constant_output`).

        None for a subclass that builds its own output function (its ``__init__`` differs),
        which then runs in Python.

        Parameters
        ----------
        params : mapping
            The block's parameters (unused).

        Examples
        --------
        >>> FixedEstimate([1.0, 2.0], ["a", "b"]).compiled_kernel({}).params
        array([1., 2.])
        """
        if type(self).__init__ is not FixedEstimate.__init__:
            return None
        return BlockKernel(output="balsi.control.kernels:constant_output", params=self.theta)
