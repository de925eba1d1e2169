"""Linearise a balsi diagram between events, with the held states as parameters.

Between two events a regulation-triggered loop is an ordinary ODE: the held states
(θ̂, the trigger's threshold, τ_i, t0) are constant there, so they
are *parameters* of the flow, not states. :func:`freeze_held_states` builds that flow as
a :class:`control.NonlinearIOSystem` over the remaining states, with the held values
taken from a full diagram state; python-control's ``find_operating_point`` and
``linearize`` then apply as to any other system.

The identifier's running moments of Φ and P are continuous states, but they are
integrators of data: they never feed back into the loop between events (the
identifier's output is the held θ̂). Keeping them would add one zero eigenvalue per
moment and make the spectral abscissa zero for every gain. They are therefore dropped
as *sinks*: states from which no path in the block's dependency graph reaches the
block's outputs. The graph is found by probing each block's update and output
functions (finite differences at the operating point and at a few seeded random
points), so it works for any block, not only the identifier. Dropping a sink is exact:
the Jacobian is block-triangular, ``[[A_loop, 0], [A_sink_loop, A_sink]]``, and
``A_loop`` is the loop's linearisation. Pass ``keep=`` to retain a state anyway and
``freeze=`` to treat further states (for example a continuously adapted θ̂) as
parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..core.checks import as_vector, reject_unknown
from ..core.errors import InvalidArgumentError, SimulationError
from ..hybrid.routing import FlatDiagram, initial_state
from ..identify.identifier import BaLSIIdentifier
from .composed import composed_jacobians, has_own_jacobian

__all__ = [
    "FrozenLoop",
    "freeze_held_states",
    "Linearisation",
    "linearise",
    "linearise_loop",
    "set_estimate",
    "spectral_abscissa",
    "damping_ratio",
    "eigenvalue_distance",
    "backstepping_error_matrix",
    "set_point_state",
    "linearise_at_set_point",
    "OPERATING_POINTS",
]

#: Where :func:`linearise_at_set_point` holds θ̂: the true θ (the loop after
#: identification) or the initial estimate θ̂0 (the loop before the first update).
OPERATING_POINTS = ("theta", "theta_hat0")

#: Step of the central differences, relative to max(1, |x|): ~ eps^(1/3), which balances
#: truncation (O(h²)) against round-off (O(eps/h)).
_CENTRAL_STEP = 6e-6


def _split_case(system: Any, x: Any, params: Any) -> tuple[ct.InputOutputSystem, Any, Any]:
    """Accept a Case (``.system``, ``.x0``, ``.params``) where a system is expected."""
    if isinstance(system, ct.InputOutputSystem):
        return system, x, params
    if hasattr(system, "system") and hasattr(system, "x0"):
        return (system.system, system.x0 if x is None else x,
                getattr(system, "params", None) if params is None else params)
    raise InvalidArgumentError(f"system must be a python-control I/O system or a case, got {type(system).__name__}")


def _check_plant_flows(case: Any) -> None:
    """Refuse a case whose plant has no continuous states (a sampled, co-simulation block).

    Its held outputs would be frozen like θ̂, and the "linearised loop" would have no plant.
    """
    plant = getattr(case, "plant_block", None)
    if plant is None or not plant.nstates:
        return
    held = set(getattr(plant, "held_state_indices", ()))
    if len(held) == plant.nstates:
        raise InvalidArgumentError(
            f"the plant {plant.name!r} has no continuous states (a sampled block, such as a co-simulation FMU): its "
            "flow between events cannot be linearised; use its model-exchange interface"
        )


def _labels_to_indices(labels: Sequence[str], universe: list[str], what: str) -> list[int]:
    if isinstance(labels, str):
        labels = [labels]
    out = []
    for lab in labels:
        if lab not in universe:
            raise InvalidArgumentError(f"{what}: {lab!r} is not a state of the diagram; states are {universe}")
        out.append(universe.index(lab))
    return out


def _sinks(diagram: FlatDiagram, X: np.ndarray, U: np.ndarray, t: float,
           frozen: set[int], rng: np.random.Generator, n_points: int) -> set[int]:
    """Global indices of the non-frozen states that cannot reach any block output."""
    diagram.evaluate(t, X, U)
    sinks: set[int] = set()
    for lf in diagram.leaves:
        n = lf.sys.nstates
        if n == 0:
            continue
        free = [j for j in range(n) if lf.x0 + j not in frozen]
        if not free:
            continue
        x_op, u_op = X[lf.x0 : lf.x1].copy(), np.array(lf.u, dtype=float)
        points = [(x_op, u_op)]
        for _ in range(n_points):
            xp = x_op.copy()
            xp[free] += 0.3 * rng.standard_normal(len(free)) * np.maximum(1.0, np.abs(x_op[free]))
            points.append((xp, u_op + 0.3 * rng.standard_normal(u_op.size) * np.maximum(1.0, np.abs(u_op))))
        dep = np.zeros((n, n), dtype=bool)  # dep[i, j]: d x_i/dt depends on x_j
        to_out = np.zeros(n, dtype=bool)
        for xb, ub in points:
            try:
                f0 = np.asarray(lf.upd(t, xb, ub, lf.params), dtype=float).reshape(-1)
                g0 = np.asarray(lf.out(t, xb, ub, lf.params), dtype=float).reshape(-1)
            except Exception:  # noqa: BLE001 - a block that fails at a probe keeps all its states
                to_out[free] = True
                break
            tol_f = 1e-10 * max(1.0, float(np.max(np.abs(f0), initial=0.0)))
            tol_g = 1e-10 * max(1.0, float(np.max(np.abs(g0), initial=0.0)))
            for j in free:
                xp = xb.copy()
                xp[j] += 1e-4 * max(1.0, abs(xb[j]))
                try:
                    df = np.asarray(lf.upd(t, xp, ub, lf.params), dtype=float).reshape(-1) - f0
                    dg = np.asarray(lf.out(t, xp, ub, lf.params), dtype=float).reshape(-1) - g0
                except Exception:  # noqa: BLE001
                    to_out[j] = True
                    continue
                dep[:, j] |= np.abs(df) > tol_f
                to_out[j] |= bool(np.any(np.abs(dg) > tol_g))
        reach = set(j for j in free if to_out[j])
        grew = True
        while grew:  # j reaches the outputs if it drives a state that does
            grew = False
            for j in free:
                if j not in reach and any(dep[i, j] for i in reach):
                    reach.add(j)
                    grew = True
        sinks.update(lf.x0 + j for j in free if j not in reach)
    return sinks


class FrozenLoop(ct.NonlinearIOSystem):
    """The flow of a diagram between events, over its non-held states.

    Built by :func:`freeze_held_states`. The held states (and any ``frozen`` ones) keep
    the values of :attr:`full_state0`; sinks (data integrators) are dropped. Its
    :meth:`linearize` uses central differences (python-control's default is a forward
    difference), which keeps eigenvalues accurate to about 1e-9.

    Parameters
    ----------
    diagram : FlatDiagram
        The compiled full diagram.
    X : ndarray
        The full state the frozen values come from (stored as ``full_state0``).
    kept, frozen, sinks : sequence of int
        Indices into the diagram state: the states of this system, the ones treated as
        parameters, and the dropped data integrators (stored as tuples of labels).
    name : str
        System name.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> loop = freeze_held_states(load_scenario("paper").build())
    >>> loop.state_labels
    ['plant_q1', 'plant_q2', 'plant_qd1', 'plant_qd2']
    """

    def __init__(self, diagram: FlatDiagram, X: np.ndarray, kept: Sequence[int] | np.ndarray,
                 frozen: Sequence[int], sinks: Sequence[int], name: str) -> None:
        labels = diagram.state_labels
        self.diagram = diagram
        self.full_state0 = np.array(X, dtype=float)
        self._kept = np.asarray(kept, dtype=int)
        self.kept = tuple(labels[k] for k in kept)
        self.frozen = tuple(labels[k] for k in frozen)
        self.sinks = tuple(labels[k] for k in sinks)
        base, idx = self.full_state0, self._kept

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            full = base.copy()
            full[idx] = x
            return diagram.derivative(t, full, np.asarray(u, dtype=float).reshape(-1))[idx]

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            full = base.copy()
            full[idx] = x
            return diagram.outputs(t, full, np.asarray(u, dtype=float).reshape(-1)).copy()

        super().__init__(
            updfcn, outfcn, inputs=list(diagram.input_labels), outputs=list(diagram.output_labels),
            states=list(self.kept), name=name,
        )

    def at(self, x: Any) -> FrozenLoop:
        """The same loop (same kept, frozen and dropped states) with held values from ``x``.

        Cheap: the diagram is neither recompiled nor probed again, so use it to scan
        held values (for example θ̂ over a grid).

        Examples
        --------
        >>> from balsi.scenario import load_scenario
        >>> loop = freeze_held_states(load_scenario("paper").build())
        >>> loop.at(loop.full_state0).kept == loop.kept
        True
        """
        X = as_vector(x, "x", self.diagram.nx)
        labels = self.diagram.state_labels
        index = {lab: i for i, lab in enumerate(labels)}
        return FrozenLoop(self.diagram, X, self._kept, [index[s] for s in self.frozen],
                          [index[s] for s in self.sinks], self.name)

    def full_state(self, x: Any) -> np.ndarray:
        """The full diagram state for a state ``x`` of this system.

        Examples
        --------
        >>> from balsi.scenario import load_scenario
        >>> case = load_scenario("paper").build()
        >>> loop = freeze_held_states(case)
        >>> loop.full_state([0.0, 0.0, 0.0, 0.0]).size == case.system.nstates
        True
        """
        full = self.full_state0.copy()
        full[self._kept] = as_vector(x, "x", self._kept.size)
        return full

    def linearize(self, x0: Any, u0: Any = None, t: float = 0.0, params: Any = None, eps: float | None = None,
                  copy_names: bool = False, **kwargs: Any) -> ct.StateSpace:
        """Central-difference linearisation (same signature as python-control's).

        A diagram with a Model Exchange FMU block is linearised from its blocks' own
        Jacobians instead (:mod:`balsi.analysis.composed`), so the FMU's directional
        derivatives are used where it provides them.

        Examples
        --------
        >>> from balsi.scenario import load_scenario
        >>> loop = freeze_held_states(load_scenario("paper").build())
        >>> lin = loop.linearize([-1.5707963267948966, 0.0, 0.0, 0.0])
        >>> lin.nstates
        4
        """
        if isinstance(x0, ct.OperatingPoint):
            u0 = x0.inputs if u0 is None else u0
            x0 = x0.states
        nx, nu = self.nstates, self.ninputs
        x0 = as_vector(x0, "x0", nx)
        u0 = np.zeros(nu) if u0 is None or (np.isscalar(u0) and u0 == 0) else as_vector(u0, "u0", nu)
        rel = _CENTRAL_STEP if eps is None else float(eps)
        if not rel > 0.0:
            raise InvalidArgumentError(f"eps must be positive, got {eps!r}")

        def diff(fun: Any, z0: np.ndarray, nz: int) -> np.ndarray:
            cols = []
            for i in range(nz):
                h = rel * max(1.0, abs(z0[i]))
                zp, zm = z0.copy(), z0.copy()
                zp[i] += h
                zm[i] -= h
                cols.append((fun(zp) - fun(zm)) / (zp[i] - zm[i]))
            return np.array(cols).T if cols else np.zeros((0, 0))

        ny = self.noutputs
        if ny == 1 and nu == 0:
            raise InvalidArgumentError(
                "python-control's StateSpace cannot hold one output and no inputs (it turns the 1x0 matrix D "
                "into 0x0); give the diagram a second output or an input"
            )
        if any(has_own_jacobian(lf) for lf in self.diagram.leaves):
            # A block with exact derivatives (an FMU's directional derivatives): compose the
            # blocks' Jacobians rather than differencing through it.
            Af, Bf, Cf, D = composed_jacobians(self.diagram, t, self.full_state(x0), u0, rel)
            idx = self._kept
            A, B, C = Af[np.ix_(idx, idx)], Bf[idx], Cf[:, idx]
        else:
            A = diff(lambda z: self._rhs(t, z, u0), x0, nx).reshape(nx, nx)
            B = diff(lambda z: self._rhs(t, x0, z), u0, nu).reshape(nx, nu)
            C = diff(lambda z: self._out(t, z, u0), x0, nx).reshape(ny, nx)
            D = diff(lambda z: self._out(t, x0, z), u0, nu).reshape(ny, nu)
        lin = ct.StateSpace(A, B, C, D, remove_useless_states=False)
        names = {"states": list(self.state_labels), "inputs": list(self.input_labels),
                 "outputs": list(self.output_labels), "name": f"{self.name}$linearized"}
        names.update(kwargs)
        return ct.StateSpace(lin, **names)


def freeze_held_states(
    system: Any,
    x: Any = None,
    *,
    params: Mapping[str, Any] | None = None,
    t: float = 0.0,
    freeze: Sequence[str] = (),
    keep: Sequence[str] = (),
    drop_sinks: bool = True,
    probe_points: int = 3,
    seed: int = 0,
) -> FrozenLoop:
    """The flow of a diagram between events, with the held states as parameters.

    Parameters
    ----------
    system : control.InputOutputSystem or Case
        Any balsi diagram (or a case, whose ``x0`` and ``params`` are the defaults).
    x : array_like, optional
        Full diagram state the held values are taken from (default the case's or the
        blocks' initial state).
    params : dict, optional
        Block parameters.
    t : float
        Time at which the blocks are probed.
    freeze : sequence of str
        Further diagram state labels to treat as parameters.
    keep : sequence of str
        State labels to keep even if they are sinks.
    drop_sinks : bool
        Drop the states that never reach a block output (the identifier's moments).
    probe_points : int
        Random points (besides ``x``) at which the dependency graph is probed.
    seed : int
        Seed of those points.

    Returns
    -------
    FrozenLoop

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("paper").build()
    >>> loop = freeze_held_states(case)
    >>> loop.kept, len(loop.frozen) == len(case.estimator_block.held_states)
    (('plant_q1', 'plant_q2', 'plant_qd1', 'plant_qd2'), True)
    """
    system, x, params = _split_case(system, x, params)
    diagram = FlatDiagram(system, params, t)
    labels = diagram.state_labels
    X = initial_state(system) if x is None else as_vector(x, "x", diagram.nx).copy()
    frozen = set(_labels_to_indices(freeze, labels, "freeze"))
    for lf in diagram.leaves:
        for i in getattr(lf.sys, "held_state_indices", ()):
            frozen.add(lf.x0 + i)
    keep_idx = set(_labels_to_indices(keep, labels, "keep"))
    clash = keep_idx & frozen
    if clash:
        raise InvalidArgumentError(f"keep: {[labels[i] for i in sorted(clash)]} are held or frozen states")
    if not isinstance(probe_points, int) or probe_points < 0:
        raise InvalidArgumentError(f"probe_points must be a non-negative int, got {probe_points!r}")
    U = np.zeros(diagram.nu)
    sinks = _sinks(diagram, X, U, float(t), frozen, np.random.default_rng(seed), probe_points) if drop_sinks else set()
    sinks -= keep_idx
    kept = [i for i in range(diagram.nx) if i not in frozen and i not in sinks]
    return FrozenLoop(diagram, X, kept, sorted(frozen), sorted(sinks), name=f"{system.name}_frozen")


def set_estimate(system: Any, x: Any, theta_hat: Any) -> np.ndarray:
    """A copy of the full state ``x`` with every BaLSI identifier's θ̂ set to ``theta_hat``.

    Parameters
    ----------
    system : control.InputOutputSystem or Case
        A diagram containing at least one :class:`~balsi.identify.BaLSIIdentifier`.
    x : array_like or None
        Full diagram state (None: the case's or blocks' initial state).
    theta_hat : array_like
        The full parameter vector to hold.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("paper").build()
    >>> x = set_estimate(case, None, case.theta_true)
    >>> leaf = FlatDiagram(case.system).leaf(case.estimator_block.name)
    >>> bool(np.allclose(case.estimator_block.estimate(x[leaf.x0 : leaf.x1]), case.theta_true))
    True
    """
    system, x, _ = _split_case(system, x, None)
    diagram = FlatDiagram(system)
    X = initial_state(system) if x is None else as_vector(x, "x", diagram.nx).copy()
    found = False
    for lf in diagram.leaves:
        if isinstance(lf.sys, BaLSIIdentifier):
            names = lf.sys.parameter_names
            value = as_vector(theta_hat, "theta_hat", len(names))
            for p, v in zip(names, value):  # the estimate's states are named theta[p]
                X[lf.x0 + lf.sys.state_index[f"theta[{p}]"]] = v
            found = True
    if not found:
        raise InvalidArgumentError("theta_hat: the diagram has no BaLSIIdentifier block whose estimate could be set")
    return X


def spectral_abscissa(eigenvalues: Any) -> float:
    """The largest real part of the eigenvalues (−inf for none).

    Parameters
    ----------
    eigenvalues : array_like
        A spectrum.

    Examples
    --------
    >>> spectral_abscissa([-1 + 2j, -0.5, -3])
    -0.5
    """
    ev = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    return float(np.max(ev.real)) if ev.size else -math.inf


def damping_ratio(eigenvalues: Any) -> float:
    """The smallest damping ratio ζ = −Re λ / |λ| over the nonzero eigenvalues.

    1 for real stable poles, 0 on the imaginary axis, negative when unstable.

    Parameters
    ----------
    eigenvalues : array_like
        A spectrum.

    Examples
    --------
    >>> round(damping_ratio([-1 + 1j, -1 - 1j]), 4)
    0.7071
    """
    ev = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    ev = ev[np.abs(ev) > 0.0]
    return float(np.min(-ev.real / np.abs(ev))) if ev.size else 1.0


def eigenvalue_distance(a: Any, b: Any) -> float:
    """The largest |a_i − b_π(i)| over the best pairing π of two spectra of equal size.

    Parameters
    ----------
    a, b : array_like
        Two spectra (the pairing is an optimal assignment, so repeated eigenvalues are
        matched correctly).

    Examples
    --------
    >>> eigenvalue_distance([-1 + 1j, -1 - 1j], [-1 - 1j, -1 + 1.000001j]) < 2e-6
    True
    """
    a = np.asarray(a, dtype=complex).reshape(-1)
    b = np.asarray(b, dtype=complex).reshape(-1)
    if a.size != b.size:
        raise InvalidArgumentError(f"spectra of different sizes: {a.size} and {b.size}")
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max()) if a.size else 0.0


def backstepping_error_matrix(alpha: Any, beta: Any) -> np.ndarray:
    """The matrix of the backstepping error dynamics ė1 = −α e1 + z, ż = −e1 − β z.

    Parameters
    ----------
    alpha, beta : array_like
        n x n gain matrices.

    Examples
    --------
    >>> backstepping_error_matrix(np.eye(1), 2 * np.eye(1))
    array([[-1.,  1.],
           [-1., -2.]])
    """
    a = np.atleast_2d(np.asarray(alpha, dtype=float))
    b = np.atleast_2d(np.asarray(beta, dtype=float))
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n, n):
        raise InvalidArgumentError(f"alpha and beta must be square of one size, got {a.shape} and {b.shape}")
    eye = np.eye(n)
    return np.block([[-a, eye], [-eye, -b]])


@dataclass(frozen=True)
class Linearisation:
    """A linearised loop at an operating point.

    Parameters
    ----------
    linsys : control.StateSpace
        The linearisation (states: :attr:`FrozenLoop.kept`).
    loop : FrozenLoop
        The frozen flow it was taken from.
    x : ndarray
        Operating point in the loop's states.
    u : ndarray
        Inputs at the operating point.
    residual : float
        max |dx/dt| at the operating point (0 at an exact equilibrium).
    eigenvalues : ndarray
        Eigenvalues of A.
    spectral_abscissa : float
        max Re λ (< 0: locally exponentially stable).
    damping : float
        Smallest damping ratio of the eigenvalues.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> lin = linearise(load_scenario("paper").build(), theta_hat=load_scenario("paper").build().theta_true)
    >>> lin.stable, lin.linsys.nstates, round(lin.damping, 4)
    (True, 4, 0.7071)
    """

    linsys: ct.StateSpace
    loop: FrozenLoop
    x: np.ndarray
    u: np.ndarray
    residual: float
    eigenvalues: np.ndarray
    spectral_abscissa: float
    damping: float

    @property
    def stable(self) -> bool:
        """Whether the linearised loop is exponentially stable."""
        return self.spectral_abscissa < 0.0

    @property
    def full_state(self) -> np.ndarray:
        """The operating point as a full diagram state."""
        return self.loop.full_state(self.x)


def linearise(
    system: Any,
    x: Any = None,
    u: Any = None,
    *,
    t: float = 0.0,
    params: Mapping[str, Any] | None = None,
    theta_hat: Any = None,
    held: Mapping[str, float] | None = None,
    trim: bool = True,
    freeze: Sequence[str] = (),
    keep: Sequence[str] = (),
    eps: float | None = None,
    root_kwargs: Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> Linearisation:
    """Linearise a diagram's flow between events at an operating point.

    The held states (and ``freeze``) are parameters with the values in ``x`` (modified
    by ``theta_hat`` and ``held``); data integrators are dropped (module docstring).
    With ``trim`` the operating point is found by ``control.find_operating_point``
    starting from ``x``; then ``control.linearize`` gives the state-space model.

    Parameters
    ----------
    system : control.InputOutputSystem or Case
        The diagram.
    x : array_like, optional
        Full diagram state: held values and the starting guess of the trim.
    u : array_like, optional
        External inputs (default zero).
    t : float
        Time of the operating point.
    params : dict, optional
        Block parameters.
    theta_hat : array_like, optional
        Estimate to hold in every BaLSI identifier (see :func:`set_estimate`).
    held : mapping of str to float, optional
        Values of individual held states, by diagram state label.
    trim : bool
        Find an equilibrium near ``x`` (True) or linearise at ``x`` as given.
    freeze, keep : sequence of str
        See :func:`freeze_held_states`.
    eps : float, optional
        Relative step of the central differences.
    root_kwargs : dict, optional
        Passed to ``scipy.optimize.root`` through ``find_operating_point``.

    Returns
    -------
    Linearisation

    Raises
    ------
    SimulationError
        If ``trim`` finds no operating point.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("paper").replace({"controller.alpha": 2.0, "controller.beta": 3.0}).build()
    >>> lin = linearise(case, theta_hat=case.theta_true)  # trims from q(0) to the set-point
    >>> round(lin.spectral_abscissa, 6)  # ė1 = −2 e1 + z, ż = −e1 − 3 z: λ = −2.5 ± 0.87j
    -2.5
    """
    reject_unknown(kwargs, "linearise")
    _check_plant_flows(system)
    system, x, params = _split_case(system, x, params)
    X = initial_state(system) if x is None else as_vector(x, "x", system.nstates).copy()
    if theta_hat is not None:
        X = set_estimate(system, X, theta_hat)
    labels = list(system.state_labels)
    if held:
        if not isinstance(held, Mapping):
            raise InvalidArgumentError("held must map diagram state labels to values")
        for lab, val in held.items():
            X[_labels_to_indices([lab], labels, "held")[0]] = float(val)
    loop = freeze_held_states(system, X, params=params, t=t, freeze=freeze, keep=keep)
    held_set = set(loop.frozen)
    for lab in held or {}:
        if lab not in held_set:
            raise InvalidArgumentError(f"held: {lab!r} is not a held or frozen state")
    return linearise_loop(loop, u, t=t, trim=trim, eps=eps, root_kwargs=root_kwargs)


def linearise_loop(
    loop: FrozenLoop,
    u: Any = None,
    *,
    t: float = 0.0,
    trim: bool = True,
    eps: float | None = None,
    root_kwargs: Mapping[str, Any] | None = None,
) -> Linearisation:
    """Linearise a :class:`FrozenLoop` at (or, with ``trim``, near) its stored state.

    Parameters
    ----------
    loop : FrozenLoop
        The frozen flow; its ``full_state0`` is the starting point.
    u, t, trim, eps, root_kwargs
        As for :func:`linearise`.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("paper").build()
    >>> x = set_estimate(case, None, case.theta_true)
    >>> x[:4] = [-np.pi / 2, 0.0, 0.0, 0.0]
    >>> round(linearise_loop(freeze_held_states(case, x), trim=False).damping, 4)
    0.7071
    """
    if not isinstance(loop, FrozenLoop):
        raise InvalidArgumentError(f"loop must be a FrozenLoop, got {type(loop).__name__}")
    u0 = np.zeros(loop.ninputs) if u is None else as_vector(u, "u", loop.ninputs)
    xr = loop.full_state0[loop._kept]
    if trim:
        op = ct.find_operating_point(loop, xr, u0, t=t, root_kwargs=dict(root_kwargs or {}), return_result=True)
        res = op.result
        if not res.success or op.states is None or not np.all(np.isfinite(op.states)):
            raise SimulationError(f"find_operating_point found no operating point near the given state: {res.message}")
        xr = np.asarray(op.states, dtype=float)
    lin = ct.linearize(loop, xr, u0, t=t, eps=eps)
    ev = np.linalg.eigvals(lin.A) if lin.nstates else np.zeros(0, dtype=complex)
    residual = float(np.max(np.abs(loop._rhs(t, xr, u0)), initial=0.0))
    return Linearisation(lin, loop, xr, u0, residual, ev, spectral_abscissa(ev), damping_ratio(ev))


def set_point_state(case: Any) -> np.ndarray:
    """The case's initial state with the plant at rest at the set-point ``case.q_des``.

    Parameters
    ----------
    case : Case
        A case whose ``plant_block`` has the states (q, q̇).

    Raises
    ------
    InvalidArgumentError
        If the plant block's states are not (q, q̇) (a co-simulation FMU holds sampled
        outputs instead).

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("pendulum").build()
    >>> bool(np.allclose(set_point_state(case)[:2], [case.q_des[0], 0.0]))
    True
    """
    q_des = np.asarray(case.q_des, dtype=float)
    plant = case.plant_block
    X = np.array(case.x0, dtype=float)
    leaf = FlatDiagram(case.system).leaf(plant.name)
    if leaf.x1 - leaf.x0 != 2 * q_des.size:
        raise InvalidArgumentError(
            f"the plant {plant.name!r} does not have the continuous states (q, qd) "
            f"(states: {list(plant.state_labels)}); "
            "a co-simulation FMU cannot be linearised: use its model-exchange interface"
        )
    X[leaf.x0 : leaf.x1] = np.concatenate([q_des, np.zeros_like(q_des)])
    return X


def linearise_at_set_point(case: Any, at: str = "theta", **kwargs: Any) -> Linearisation:
    """Linearise a case's closed loop at its set-point with θ̂ held at θ or at θ̂0.

    The plant starts at rest at ``case.q_des``, every BaLSI identifier holds the
    chosen estimate, and the trim (:func:`linearise`) finds the equilibrium from there.
    The Jacobians are central differences of the diagram's compiled right-hand side, so
    this works for any block; a Model Exchange FMU plant contributes its directional
    derivatives when it provides them (differences of its own otherwise).

    Parameters
    ----------
    case : Case
        Any case built with the identifier (``scenario.build()``).
    at : {"theta", "theta_hat0"}
        Hold θ̂ = θ (the true parameters; they must be known) or θ̂ = θ̂0.
    **kwargs
        Passed to :func:`linearise` (``trim``, ``eps``, ``root_kwargs``, ...).

    Returns
    -------
    Linearisation

    Raises
    ------
    InvalidArgumentError
        For another ``at``, or ``at="theta"`` when the case's true parameters are
        unknown.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> lin = linearise_at_set_point(load_scenario("pendulum").build())
    >>> lin.stable
    True
    """
    if at not in OPERATING_POINTS:
        raise InvalidArgumentError(f"at must be one of {OPERATING_POINTS}, got {at!r}")
    if at == "theta":
        if case.theta_true is None:
            raise InvalidArgumentError(
                "at: the true parameters of this case are unknown (e.g. an FMU plant); linearise at theta_hat0 instead"
            )
        theta = case.theta_true
    else:
        theta = case.theta_hat0
    return linearise(case, set_point_state(case), theta_hat=theta, **kwargs)
