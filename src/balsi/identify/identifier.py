"""The BaLSI identifier as a block: running moments, a held estimate and its events."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np

from ..control.certainty_equivalence import estimate_names
from ..control.lyapunov import QuadraticMargin, TrackingLyapunov
from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector, indices_of, reject_unknown
from ..core.errors import InvalidArgumentError, ParameterSetError
from ..core.events import StateEvent, TimedEvent
from .moments import RunningMoments
from .parameter_sets import ParameterSet, WholeSpace
from .regression import RegressionModel
from .update import ExactUpdate, RelaxedUpdate, UpdateSolver

__all__ = ["BaLSIIdentifier"]


class BaLSIIdentifier(HybridIOSystem):
    """Batch least-squares identifier with regulation-triggered updates.

    Continuous states are the running moments of Φ and P (:class:`RunningMoments`),
    integrated with the plant. Held states are the estimate θ̂ (all parameters; the
    known ones never change), the trigger threshold V(θ̂(τ_i), e(τ_i)) + a(e(τ_i)), the
    last event time τ_i and the start time t0. Events:

    - ``trigger`` (kind "trigger"): V(θ̂(τ_i), e(t)) rises through the threshold, eq. (11);
    - ``period`` (kind "period"): t = τ_i + T, eq. (9).

    Both apply the same reset: compute G and Z over [t0, t], update θ̂ with the law over
    Θ, set the new threshold and τ_i = t, and recentre the moments. The event log gets
    the rank of G, θ̂ before and after, V, the threshold and the fit residual
    h(θ̂⁺) = ∫∫|p − qθ̂⁺|² (zero for noise-free data and the true θ). At the start of a
    simulation the initializer zeroes the moments, centres them at Φ(t0) and P(t0), sets
    t0 = τ_0 and the first threshold from the error at t0, and checks θ̂(t0) ∈ Θ.

    Inputs: the regression's measured signals, then the trigger's error signals (for
    :class:`MomentumRegression`: ``q, qd, tau`` and ``e_q, e_qd``). Outputs: ``{p}_hat``.

    Parameters
    ----------
    regression : RegressionModel
        The identification equation.
    theta0 : array_like
        Initial estimate of the full parameter vector; known entries are the true values.
    unknown : sequence of str or int, optional
        Which parameters to estimate (default all).
    parameter_set : ParameterSet, optional
        Θ (default the whole space).
    update : ExactUpdate or RelaxedUpdate, optional
        The update law (default exact).
    lyapunov : callable, optional
        V(θ̂, e) (default :class:`TrackingLyapunov`, the paper's).
    margin : callable, optional
        a(e) (default :class:`QuadraticMargin`, the paper's).
    period : float or None
        T; None disables the periodic update.
    trigger : bool
        Whether the regulation trigger is active.
    trigger_signals : sequence of str, optional
        Names of the error signals (default: the regression's).
    method : {"auto", "closed-form", "cvxpy"}
        How the update is solved (see :class:`UpdateSolver`).
    name : str
        Block name.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> from balsi.identify import MomentumRegression
    >>> arm = TwoLinkArm()
    >>> ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters(), unknown=["a1", "a2"])
    >>> ident.output_labels[:2], [ev.kind for ev in ident.events]
    (['a1_hat', 'a2_hat'], ['trigger', 'period'])
    """

    def __init__(
        self,
        regression: RegressionModel,
        theta0: Any,
        *,
        unknown: Sequence[str | int] | None = None,
        parameter_set: ParameterSet | None = None,
        update: ExactUpdate | RelaxedUpdate | None = None,
        lyapunov: Callable[[np.ndarray, np.ndarray], float] | None = None,
        margin: Callable[[np.ndarray], float] | None = None,
        period: float | None = 5.0,
        trigger: bool = True,
        trigger_signals: Sequence[str] | None = None,
        method: Literal["auto", "closed-form", "cvxpy"] = "auto",
        name: str = "identifier",
        **kwargs: Any,
    ) -> None:
        reject_unknown(kwargs, "BaLSIIdentifier")
        if not isinstance(regression, RegressionModel):
            raise TypeError(f"regression must be a RegressionModel, got {type(regression).__name__}")
        names = tuple(regression.parameter_names)
        p = len(names)
        theta0 = as_vector(theta0, "theta0", p)
        unk = indices_of(names if unknown is None else unknown, names, "unknown")
        if not unk:
            raise InvalidArgumentError("unknown must name at least one parameter")
        parameter_set = WholeSpace() if parameter_set is None else parameter_set
        if not isinstance(parameter_set, ParameterSet):
            raise InvalidArgumentError(f"parameter_set must be a ParameterSet, got {type(parameter_set).__name__}")
        parameter_set.check_dimension(p)
        if not parameter_set.contains(theta0):
            raise ParameterSetError(
                f"theta0 = {theta0.tolist()} lies outside the parameter set {type(parameter_set).__name__}"
            )
        update = ExactUpdate() if update is None else update
        solver = UpdateSolver(update, parameter_set, p, unk, method)
        lyapunov = TrackingLyapunov() if lyapunov is None else lyapunov
        margin = QuadraticMargin() if margin is None else margin
        if not callable(lyapunov) or not callable(margin):
            raise InvalidArgumentError("lyapunov and margin must be callables V(theta_hat, e) and a(e)")
        if period is not None:
            period = float(period)
            if not period > 0.0 or math.isnan(period):
                raise InvalidArgumentError(f"period must be positive (or None), got {period!r}")
            if math.isinf(period):
                period = None
        trig = tuple(regression.trigger_signals if trigger_signals is None else trigger_signals)
        if trigger and not trig:
            raise InvalidArgumentError("the regulation trigger needs trigger_signals (the error signals it reads)")

        sig = tuple(regression.signal_names)
        inputs = list(sig) + [s for s in trig if s not in sig]
        trig_idx = np.array([inputs.index(s) for s in trig], dtype=int)
        ns = len(sig)
        known = np.array([i for i in range(p) if i not in unk], dtype=int)
        unk_arr = np.array(unk, dtype=int)
        m, pu = regression.n_equations, unk_arr.size
        moments = RunningMoments(m, pu)
        nc = moments.size
        theta_sl = slice(nc, nc + p)
        i_thr, i_tau, i_t0 = nc + p, nc + p + 1, nc + p + 2
        nx = i_t0 + 1
        held_names = [f"theta[{n}]" for n in names] + ["threshold", "tau_last", "t_start"]
        state_names = moments.state_names() + held_names

        self.regression, self.parameter_set, self.update_law = regression, parameter_set, update
        self.solver, self.moments = solver, moments
        self.lyapunov, self.margin, self.period = lyapunov, margin, period
        self.theta0 = theta0
        self.parameter_names = names
        self.unknown = tuple(names[i] for i in unk)
        self.trigger_signals = trig
        self._theta_slice, self._i_threshold, self._i_tau, self._i_t0 = theta_sl, i_thr, i_tau, i_t0
        self._n_moments = nc

        augmented = regression.augmented_terms
        # [[Φ, P]] reduced to the unknowns is one product with B = [[S_u, −S_k θ_k], [0, 1]]:
        # the known parameters move to the right-hand side. B is rebuilt when θ̂ changes.
        B = np.zeros((p + 1, pu + 1))
        B[unk_arr, np.arange(pu)] = 1.0
        B[p, pu] = 1.0
        cache: list[Any] = [None]

        def reduced_terms(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            key = x[theta_sl].tobytes()
            if key != cache[0]:
                B[known, pu] = -x[theta_sl][known]
                cache[0] = key
            return augmented(t, u[:ns]).dot(B)  # .dot: cheaper than @ for tiny matrices

        # RunningMoments.derivative, inlined: this is the hot path of every simulation.
        i_int, i_gram, iu_flat, n_sj, q = moments.i_int, moments.i_gram, moments._iu_flat, moments.i_int.stop, pu + 1

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            W = reduced_terms(t, x, u)
            W[:m] += x[i_int].reshape(m, q)  # the deviation Ψ − C
            dev = W[:m]
            dx = np.zeros(nx)
            dx[:n_sj] = W.ravel()
            dx[i_gram] = dev.T.dot(dev).take(iu_flat)
            return dx

        def outfcn(t: float, x: np.ndarray, u: Any, params: Any) -> np.ndarray:
            return x[theta_sl]

        def guard(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> float:
            return lyapunov(x[theta_sl], u[trig_idx]) - x[i_thr]

        def next_update(t: float, x: np.ndarray, u: Any, params: Any) -> float:
            return x[i_tau] + period

        def make_reset(kind: str) -> Callable[..., tuple[np.ndarray, dict]]:
            def reset(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> tuple[np.ndarray, dict]:
                x = np.array(x, dtype=float)
                length = t - x[i_t0]
                big = moments.window_gram(x, length)  # once: G, Z and the residual all come from it
                G, Z = moments.split(big)
                before = x[theta_sl].copy()
                result = solver.solve(G, Z, before)
                e = u[trig_idx]
                info = {
                    "kind": kind,
                    "rank": result.rank,
                    "changed": result.changed,
                    "theta_before": before,
                    "theta_after": result.theta.copy(),
                    "V": float(lyapunov(before, e)),
                    "threshold": float(x[i_thr]),
                    "residual": moments.residual_of(big, result.theta[unk_arr]),
                }
                x[theta_sl] = result.theta
                x[i_thr] = lyapunov(result.theta, e) + margin(e)
                x[i_tau] = t
                moments.recentre(x, length)
                return x, info

            return reset

        def initializer(t0: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            x = np.array(x, dtype=float)
            theta = x[theta_sl]
            if not np.all(np.isfinite(theta)):
                raise InvalidArgumentError(f"{self.name}: the initial estimate is not finite: {theta.tolist()}")
            if not parameter_set.contains(theta):
                raise ParameterSetError(
                    f"{self.name}: the initial estimate {theta.tolist()} lies outside the parameter set"
                )
            # Centre the moments at Ψ(t0) = [Φ | P](t0): offsets never enter the integrands.
            moments.start(x, reduced_terms(t0, x, u)[:m])
            e = u[trig_idx]
            x[i_thr] = lyapunov(theta, e) + margin(e)
            x[i_tau] = t0
            x[i_t0] = t0
            return x

        events: list[StateEvent | TimedEvent] = []
        if trigger:
            events.append(StateEvent("trigger", guard, make_reset("trigger"), direction=1, priority=0, kind="trigger"))
        if period is not None:
            events.append(TimedEvent("period", next_update, make_reset("period"), priority=1, kind="period"))

        x0 = np.zeros(nx)
        x0[theta_sl] = theta0
        super().__init__(
            updfcn,
            outfcn,
            inputs=inputs,
            outputs=estimate_names(names),
            states=state_names,
            name=name,
            events=events,
            held_states=held_names,
            feedthrough=False,
            initializer=initializer,
            default_state=x0,
        )

    def compiled_kernel(self, params: Any) -> Any:
        """The compiled kernel (None when the regression or V has none); see :mod:`balsi.core.kernels`.

        Parameters
        ----------
        params : mapping
            The block's parameters (the identifier has none).

        Examples
        --------
        >>> from balsi.identify import StateSpaceRegression
        >>> reg = StateSpaceRegression(lambda t, x, u: -x, lambda t, x, u: [[u[0]]], ["x"], ["u"], ["b"])
        >>> BaLSIIdentifier(reg, [1.0]).compiled_kernel({}) is None
        True
        """
        from .kernels import identifier_kernel

        return identifier_kernel(self)

    # -- reading a block state -------------------------------------------------------

    def _block_state(self, x: Any) -> np.ndarray:
        return as_vector(x, "x", self.nstates, finite=False)

    def estimate(self, x: Any) -> np.ndarray:
        """θ̂ from a state vector of this block."""
        return self._block_state(x)[self._theta_slice].copy()

    def gram(self, x: Any, t: float) -> tuple[np.ndarray, np.ndarray]:
        """G and Z (for the unknowns) over [t0, t] from a state vector of this block.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> from balsi.identify import MomentumRegression
        >>> arm = TwoLinkArm()
        >>> ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters())
        >>> G, Z = ident.gram(ident.default_state, 0.0)
        >>> G.shape, float(abs(G).max())
        ((7, 7), 0.0)
        """
        x = self._block_state(x)
        return self.moments.gram(x, float(t) - x[self._i_t0])

    def threshold(self, x: Any) -> float:
        """The active trigger threshold from a state vector of this block."""
        return float(self._block_state(x)[self._i_threshold])
