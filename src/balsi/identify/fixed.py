"""A constant estimate: the block that replaces the identifier when adaptation is off."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..control.certainty_equivalence import estimate_names
from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector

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
