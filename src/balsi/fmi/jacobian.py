"""The Jacobian of a Model Exchange FMU block: directional derivatives, or central differences.

For a :class:`~balsi.fmi.ModelExchangeBlock` with states x, real inputs u and outputs y,
:func:`fmu_jacobian` returns A = ∂ẋ/∂x, B = ∂ẋ/∂u, C = ∂y/∂x, D = ∂y/∂u at (t, x, u):

- ``method="directional"``: one ``fmi{2,3}GetDirectionalDerivative`` call per known
  (state or input) with a unit seed: exact to rounding. Needs the FMU's
  ``providesDirectionalDerivative`` (FMI 2.0) / ``providesDirectionalDerivatives``
  (FMI 3.0) flag, read from the XML (fmpy does not read FMI 3.0's);
- ``method="fd"``: central differences of ``getDerivatives`` and the outputs, step
  ``eps·max(1, |x_j|)`` (default eps = ε^(1/3) ≈ 6e-6, error O(eps²));
- ``method="auto"`` (default): directional derivatives when the FMU provides them.

The instance is left at (t, x, u).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import FMUError, InvalidArgumentError
from .instance import FMUInstance

__all__ = ["FMUJacobian", "fmu_jacobian", "DEFAULT_FD_STEP"]

#: Relative step of the central differences (cube root of the machine epsilon).
DEFAULT_FD_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)


@dataclass(frozen=True)
class FMUJacobian:
    """The linearisation ẋ ≈ A dx + B du, y ≈ C dx + D du of an FMU block.

    Parameters
    ----------
    A, B, C, D : ndarray
        Shapes (nx, nx), (nx, nu), (ny, nx), (ny, nu).
    method : str
        ``"directional"`` or ``"fd"``: how it was computed.

    Examples
    --------
    >>> J = FMUJacobian(np.zeros((1, 1)), np.ones((1, 1)), np.eye(1), np.zeros((1, 1)), "fd")
    >>> J.B[0, 0], J.method
    (np.float64(1.0), 'fd')
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    method: str


def _set_point(block: Any, t: float, x: np.ndarray, u: np.ndarray) -> None:
    inst = block.instance
    inst.set_time(t)
    if inst.nx:
        inst.set_states(x)
    if u.size:
        block._inputs.set(u)
    block._invalidate()


def _evaluate(block: Any, t: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    _set_point(block, t, x, u)
    inst = block.instance
    dx = inst.get_derivatives().copy() if inst.nx else np.zeros(0)
    return dx, np.array(block._outputs.get(), dtype=float)


def fmu_jacobian(block: Any, t: float, x: Any, u: Any = None, *, method: str = "auto",
                 eps: float | None = None) -> FMUJacobian:
    """A, B, C, D of a Model Exchange FMU block at (t, x, u) (see the module docstring).

    Parameters
    ----------
    block : ModelExchangeBlock
        A loaded FMU (``load(path, "me")``).
    t : float
        Time.
    x : array_like
        The block's states.
    u : array_like, optional
        Its real inputs (default zero).
    method : {"auto", "directional", "fd"}
        How to compute it.
    eps : float, optional
        Relative step of the central differences (default :data:`DEFAULT_FD_STEP`).

    Returns
    -------
    FMUJacobian

    Raises
    ------
    InvalidArgumentError
        For a block that is not a Model Exchange FMU, bad sizes, or ``"directional"``
        on an FMU that does not provide directional derivatives.

    Examples
    --------
    >>> with load("TwoLinkArm-fmi3.fmu", "me") as arm:  # doctest: +SKIP
    ...     J = fmu_jacobian(arm, 0.0, [-1.57, 0.0, 0.0, 0.0], [0.0, 0.0])
    >>> J.method  # doctest: +SKIP
    'directional'
    """
    # The block is recognised by its instance: this module sits below blocks.py, which calls it.
    if not (isinstance(getattr(block, "instance", None), FMUInstance) and block.instance.me):
        raise InvalidArgumentError(f"block must be a Model Exchange FMU block, got {type(block).__name__}")
    if method not in ("auto", "directional", "fd"):
        raise InvalidArgumentError(f"method must be 'auto', 'directional' or 'fd', got {method!r}")
    inst = block.instance
    nx, nu = inst.nx, block.ninputs
    x = as_vector(x, "x", nx) if nx else np.zeros(0)
    u = np.zeros(nu) if u is None else as_vector(u, "u", nu)
    provides = inst.capabilities.provides_directional_derivatives
    if method == "directional" and not provides:
        raise InvalidArgumentError(f"{block.path.name} does not provide directional derivatives; use method='fd'")
    use_dd = method == "directional" or (method == "auto" and provides)
    if use_dd:
        A, B, C, D = _directional(block, t, x, u)
        kind = "directional"
    else:
        A, B, C, D = _central(block, t, x, u, DEFAULT_FD_STEP if eps is None else float(eps))
        kind = "fd"
    _set_point(block, t, x, u)
    return FMUJacobian(A, B, C, D, kind)


def _directional(block: Any, t: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    inst = block.instance
    md = inst.md
    states = [d.variable.derivative.valueReference for d in md.derivatives]
    derivs = [d.variable.valueReference for d in md.derivatives]
    inputs = [inst.variables[n].valueReference for n in block._inputs.names]
    outputs = [inst.variables[n].valueReference for n in block._outputs.names]
    unknowns, knowns = derivs + outputs, states + inputs
    _set_point(block, t, x, u)
    J = np.zeros((len(unknowns), len(knowns)))
    fmu = inst.raw
    with inst.calling("getDirectionalDerivative"):
        for j, k in enumerate(knowns):
            col = fmu.getDirectionalDerivative(unknowns, [k], [1.0])
            J[:, j] = np.asarray(col, dtype=float)
    if not np.all(np.isfinite(J)):
        raise FMUError(f"{block.path.name}: getDirectionalDerivative returned non-finite values")
    nx = len(states)
    return J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]


def _central(block: Any, t: float, x: np.ndarray, u: np.ndarray, eps: float) -> tuple[np.ndarray, ...]:
    if not (eps > 0.0 and np.isfinite(eps)):
        raise InvalidArgumentError(f"eps must be positive and finite, got {eps!r}")
    nx, nu = x.size, u.size
    dx0, y0 = _evaluate(block, t, x, u)
    cols_f, cols_y = [], []
    z = np.concatenate([x, u])
    for j in range(nx + nu):
        h = eps * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        fp, yp = _evaluate(block, t, zp[:nx], zp[nx:])
        fm, ym = _evaluate(block, t, zm[:nx], zm[nx:])
        cols_f.append((fp - fm) / (2.0 * h))
        cols_y.append((yp - ym) / (2.0 * h))
    Jf = np.array(cols_f).T.reshape(dx0.size, nx + nu)
    Jy = np.array(cols_y).T.reshape(y0.size, nx + nu)
    return Jf[:, :nx], Jf[:, nx:], Jy[:, :nx], Jy[:, nx:]
