"""The BaLSI identifier as a block: running moments, a held estimate and its events."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ..control.certainty_equivalence import estimate_names
from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector, indices_of, reject_unknown
from ..core.errors import InvalidArgumentError, ParameterSetError, WrongTypeError
from ..core.events import StateEvent, TimedEvent
from .moments import RunningMoments
from .parameter_sets import ParameterSet, WholeSpace
from .regression import RegressionModel
from .resolution import MomentError, Resolution, run_resolution
from .trigger import RegulationTrigger, TriggerRule
from .update import ExactUpdate, RelaxedUpdate, UpdateSolver

__all__ = ["BaLSIIdentifier"]


@dataclass(frozen=True)
class _Arguments:
    names: tuple[str, ...]
    theta0: np.ndarray
    unknown: tuple[int, ...]
    parameter_set: ParameterSet
    period: float | None


def _checked(regression: Any, theta0: Any, unknown: Any, parameter_set: Any, period: Any) -> _Arguments:
    """The constructor's arguments, checked and normalised."""
    if not isinstance(regression, RegressionModel):
        raise WrongTypeError(f"regression must be a RegressionModel, got {type(regression).__name__}")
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
    if period is not None:
        if isinstance(period, bool) or not isinstance(period, (int, float, np.integer, np.floating)):
            raise InvalidArgumentError(f"period: expected a positive number of seconds or None, got {period!r}")
        period = float(period)
        if not period > 0.0 or math.isnan(period):
            raise InvalidArgumentError(f"period must be positive (or None), got {period!r}")
        if math.isinf(period):
            period = None
    return _Arguments(names, theta0, unk, parameter_set, period)


def _signal_map(signals: Any, measured: tuple[str, ...], inputs: list[str]) -> dict[str, str]:
    """``signals`` checked: keys among the measured signals, values new and distinct names."""
    if signals is None:
        return {}
    if not isinstance(signals, Mapping):
        raise InvalidArgumentError(f"signals: expected a mapping of regression signal names to input names, "
                                   f"got {type(signals).__name__}")
    out = dict(signals)
    for key, value in out.items():
        if key not in measured:
            raise InvalidArgumentError(f"signals: expected keys among the measured signals {list(measured)}, "
                                       f"got {key!r}")
        if not isinstance(value, str) or not value:
            raise InvalidArgumentError(f"signals.{key}: expected a non-empty signal name, got {value!r}")
    labels = [out.get(s, s) for s in inputs]
    dup = sorted({n for n in labels if labels.count(n) > 1})
    if dup:
        raise InvalidArgumentError(f"signals: expected distinct input names, got {dup} more than once")
    return out


def _trigger_rule(trigger: Any, lyapunov: Any, margin: Any) -> tuple[TriggerRule, bool]:
    """The rule and whether its event is armed: a TriggerRule as given, a bool with V and a(e)."""
    if isinstance(trigger, TriggerRule):
        if lyapunov is not None or margin is not None:
            raise InvalidArgumentError("lyapunov and margin belong to the trigger rule when trigger is a TriggerRule")
        return trigger, True
    if not isinstance(trigger, (bool, np.bool_)):
        raise InvalidArgumentError(f"trigger: expected True, False or a TriggerRule, got {type(trigger).__name__}")
    return RegulationTrigger(lyapunov, margin), bool(trigger)


class _ResolutionSlot:
    """The resolution given, and the one in force for the current run.

    One object shared by the block and its copies: python-control may copy a block into a
    diagram (a shallow copy, :meth:`HybridIOSystem.__deepcopy__`), while the events' resets
    keep the block they were made by, so what the simulator tells a copy must reach them.
    """

    __slots__ = ("given", "current")

    def __init__(self, given: Resolution | None) -> None:
        self.given = given
        self.current = given


@dataclass(frozen=True)
class _Layout:
    """Indices into the identifier's inputs and states, and per-signal noise levels."""

    inputs: list[str]
    ns: int
    m: int
    p: int
    unknown: np.ndarray
    known: np.ndarray
    nc: int
    theta: slice
    i_thr: int
    i_tau: int
    i_t0: int
    nx: int
    held_names: list[str]
    trig: np.ndarray
    scale: np.ndarray
    noise_signals: np.ndarray
    noise_trigger: np.ndarray


class BaLSIIdentifier(HybridIOSystem):
    """Batch least-squares identifier with regulation-triggered updates.

    Continuous states are the running moments of Φ and P (:class:`RunningMoments`),
    integrated with the plant. Held states are the estimate θ̂ (all parameters; the
    known ones never change), the trigger threshold V(θ̂(τ_i), e(τ_i)) + a(e(τ_i)), the
    last event time τ_i and the start time t0. Events:

    - ``trigger`` (kind "trigger"): V(θ̂(τ_i), e(t)) rises through the threshold, eq. (11);
    - ``period`` (kind "period"): t = τ_i + T, eq. (9).

    Both apply the same reset: compute G and Z over [t0, t] and a bound on their error
    (:class:`Resolution`), update θ̂ with the law over Θ, set the new threshold (never
    below the floor the data resolve) and τ_i = t, and recentre the moments. The event log
    gets the rank of G, θ̂ before and after, V, the threshold and the fit residual
    h(θ̂⁺) = ∫∫|p − qθ̂⁺|² (zero for noise-free data and the true θ), the threshold
    floor, and the update's conditioning (:meth:`UpdateResult.record`: ``cond``,
    ``lambda_min``, ``sensitivity``, ``deferred``, ``misfit``,
    ``fallback``, ``excitation``). At the start of a
    simulation the initializer zeroes the moments, centres them at Φ(t0) and P(t0), sets
    t0 = τ_0 and the first threshold from the error at t0, and checks θ̂(t0) ∈ Θ.

    Inputs: the regression's measured signals, then the trigger's error signals (for
    :class:`MomentumRegression`: ``q, qd, tau`` and ``e_q, e_qd``). Outputs: ``{p}_hat``.

    The attribute :attr:`resolution` says which :class:`Resolution` applies: the one given,
    else the one of the run the block is in (or last ran in; None before its first run).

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
        V(θ̂, e) of the paper's trigger (default :class:`~balsi.control.TrackingLyapunov`).
    margin : callable, optional
        a(e) of the paper's trigger (default :class:`~balsi.control.QuadraticMargin`).
    period : float or None
        T; None disables the periodic update.
    trigger : bool or TriggerRule
        Whether the paper's regulation trigger (:class:`RegulationTrigger` with
        ``lyapunov`` and ``margin``) is active, or another trigger rule.
    trigger_signals : sequence of str, optional
        Names of the error signals (default: the regression's).
    method : {"auto", "closed-form", "cvxpy"}
        How the update is solved (see :class:`UpdateSolver`).
    signals : mapping, optional
        ``{regression signal: block input name}``: read a measured signal from a differently
        named signal of the diagram (other signals keep their names). With a co-simulation
        plant, ``{"tau1": "tau1_held", "q1": "q1_hermite", ...}`` makes the identifier integrate
        the torque the plant held and the motion between its communication points
        (docs/method.md, "A co-simulation plant").
    resolution : Resolution, optional
        The accuracy of the data (solver tolerances, noise) behind the threshold floor and
        the update's acceptance test. By default each run of :func:`balsi.simulate` sets it
        from that run's ``rtol`` and ``atol`` (:func:`~balsi.identify.run_resolution`,
        the rule a scenario applies to its ``[simulation]`` section; no noise), so the
        trigger does not fire on integration error once the loop has converged. Given, it
        is used as it is in every run: :class:`Resolution` () means exact integration (only
        round-off is resolved away, the paper's semantics), and one with noise but no
        tolerances assumes the integration exact. Scenarios pass their solver tolerances
        and noise.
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
        trigger: bool | TriggerRule = True,
        trigger_signals: Sequence[str] | None = None,
        method: Literal["auto", "closed-form", "cvxpy"] = "auto",
        signals: Mapping[str, str] | None = None,
        resolution: Resolution | None = None,
        name: str = "identifier",
        **kwargs: Any,
    ) -> None:
        reject_unknown(kwargs, "BaLSIIdentifier")
        args = _checked(regression, theta0, unknown, parameter_set, period)
        self.regression, self.parameter_set = regression, args.parameter_set
        self.theta0, self.period = args.theta0, args.period
        self.parameter_names = args.names
        self.unknown = tuple(args.names[i] for i in args.unknown)
        self.update_law = ExactUpdate() if update is None else update
        self.solver = UpdateSolver(self.update_law, args.parameter_set, len(args.names), args.unknown, method)
        self.rule, armed = _trigger_rule(trigger, lyapunov, margin)
        self.lyapunov = getattr(self.rule, "lyapunov", None)
        self.margin = getattr(self.rule, "margin", None)
        if resolution is not None and not isinstance(resolution, Resolution):
            raise InvalidArgumentError(f"resolution: expected a Resolution or None (the run's tolerances), "
                                       f"got {type(resolution).__name__}")
        self._resolution = _ResolutionSlot(resolution)
        self.trigger_signals = tuple(regression.trigger_signals if trigger_signals is None else trigger_signals)
        if armed and not self.trigger_signals:
            raise InvalidArgumentError("the regulation trigger needs trigger_signals (the error signals it reads)")
        lay = self._layout(trigger_signals is None)
        self.signal_map = _signal_map(signals, tuple(regression.signal_names), lay.inputs)
        updfcn, reduced_terms = self._flow(lay)
        events: list[StateEvent | TimedEvent] = []
        if armed:
            events.append(StateEvent("trigger", self._guard(lay), self._reset("trigger", lay, reduced_terms),
                                     direction=1, priority=0, kind="trigger"))
        if self.period is not None:
            events.append(TimedEvent("period", self._next_period(lay, self.period),
                                     self._reset("period", lay, reduced_terms),
                                     priority=1, kind="period"))
        x0 = np.zeros(lay.nx)
        x0[lay.theta] = self.theta0
        theta_sl = lay.theta
        super().__init__(
            updfcn,
            lambda t, x, u, params: x[theta_sl],
            inputs=[self.signal_map.get(s, s) for s in lay.inputs],
            outputs=estimate_names(args.names),
            states=self.moments.state_names() + lay.held_names,
            name=name,
            events=events,
            held_states=lay.held_names,
            # G and Z combine the moments; an ill-conditioned batch amplifies their errors.
            precise_states=self.moments.state_names(),
            feedthrough=False,
            initializer=self._initializer(lay, reduced_terms),
            default_state=x0,
        )

    # -- the data's resolution ---------------------------------------------------------

    @property
    def resolution(self) -> Resolution | None:
        """The :class:`Resolution` that applies: the one given at construction, else the one
        of the run this block is in, or last ran in (None before the first run)."""
        return self._resolution.current

    def resolution_at(self, rtol: Any, atol: Any) -> Resolution:
        """The resolution a run at tolerances ``rtol``, ``atol`` uses: the one given, else
        :func:`~balsi.identify.run_resolution` of them.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> from balsi.identify import MomentumRegression
        >>> arm = TwoLinkArm()
        >>> ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters())
        >>> ident.resolution is None, ident.resolution_at(1e-6, 1e-8).rtol
        (True, 1e-06)
        """
        given = self._resolution.given
        return given if given is not None else run_resolution(rtol, atol)

    def set_run_tolerances(self, rtol: float | tuple[float, ...], atol: float | tuple[float, ...]) -> None:
        """Take the run's tolerances as the data's resolution, unless one was given.

        Called by :func:`balsi.simulate` before each run (see
        :meth:`~balsi.core.HybridIOSystem.set_run_tolerances`); a per-state tolerance is
        taken at its largest entry (:func:`~balsi.identify.run_resolution`).
        """
        self._resolution.current = self.resolution_at(rtol, atol)

    def _in_force(self) -> Resolution:
        current = self._resolution.current
        if current is None:  # only balsi.simulate runs the initializer and the resets, and it sets one
            raise InvalidArgumentError(f"{self.name}: resolution: expected the run's tolerances "
                                       "(set_run_tolerances) before the block runs, got none")
        return current

    # -- the steps of the construction ---------------------------------------------------

    def _layout(self, default_signals: bool) -> _Layout:
        """Where everything sits in the block's input and state vectors."""
        reg, names = self.regression, self.parameter_names
        p = len(names)
        sig = tuple(reg.signal_names)
        inputs = list(sig) + [s for s in self.trigger_signals if s not in sig]
        unk = np.array([names.index(n) for n in self.unknown], dtype=int)
        self.moments = RunningMoments(reg.n_equations, unk.size)
        nc = self.moments.size
        self._theta_slice, self._i_threshold = slice(nc, nc + p), nc + p
        self._i_tau, self._i_t0 = nc + p + 1, nc + p + 2
        # The states behind the trigger's errors set their resolution (the errors themselves
        # when the regression names none, or the caller chose other trigger signals).
        scales = tuple(reg.trigger_scales) if default_signals else ()
        usable = len(scales) == len(self.trigger_signals) and all(s in sig for s in scales)
        scale_idx = [sig.index(s) for s in scales] if usable else []
        trig_idx = np.array([inputs.index(s) for s in self.trigger_signals], dtype=int)
        noise = self._resolution.given or Resolution()
        return _Layout(
            inputs=inputs, ns=len(sig), m=reg.n_equations, p=p, unknown=unk,
            known=np.array([i for i in range(p) if i not in unk], dtype=int),
            nc=nc, theta=self._theta_slice, i_thr=nc + p, i_tau=nc + p + 1, i_t0=nc + p + 2, nx=nc + p + 3,
            held_names=[f"theta[{n}]" for n in names] + ["threshold", "tau_last", "t_start"],
            trig=trig_idx, scale=np.array(scale_idx, dtype=int) if scale_idx else trig_idx,
            # the run's own resolution has no noise: only a given one can name noisy signals
            noise_signals=noise.noise_of(sig), noise_trigger=noise.noise_of(self.trigger_signals),
        )

    def _flow(self, lay: _Layout) -> tuple[Callable[..., np.ndarray], Callable[..., np.ndarray]]:
        """The moments' derivative and the reduced terms [[Φ, P]] it integrates."""
        augmented, moments = self.regression.augmented_terms, self.moments
        theta_sl, known, m, ns, pu = lay.theta, lay.known, lay.m, lay.ns, lay.unknown.size
        # [[Φ, P]] reduced to the unknowns is one product with B = [[S_u, −S_k θ_k], [0, 1]]:
        # the known parameters move to the right-hand side. B is rebuilt when θ̂ changes.
        B = np.zeros((lay.p + 1, pu + 1))
        B[lay.unknown, np.arange(pu)] = 1.0
        B[lay.p, pu] = 1.0
        cache: list[Any] = [None]

        def reduced_terms(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            key = x[theta_sl].tobytes()
            if key != cache[0]:
                B[known, pu] = -x[theta_sl][known]
                cache[0] = key
            return augmented(t, u[:ns]).dot(B)  # .dot: cheaper than @ for tiny matrices

        # RunningMoments.derivative, inlined: this is the hot path of every simulation.
        i_int, i_gram, iu_flat, n_sj, q, nx = (moments.i_int, moments.i_gram, moments._iu_flat,
                                               moments.i_int.stop, pu + 1, lay.nx)

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            W = reduced_terms(t, x, u)
            W[:m] += x[i_int].reshape(m, q)  # the deviation Ψ − C
            dev = W[:m]
            dx = np.zeros(nx)
            dx[:n_sj] = W.ravel()
            dx[i_gram] = dev.T.dot(dev).take(iu_flat)
            return dx

        return updfcn, reduced_terms

    def _guard(self, lay: _Layout) -> Callable[..., float]:
        level, theta_sl, trig, i_thr = self.rule.level, lay.theta, lay.trig, lay.i_thr

        def guard(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> float:
            return level(x[theta_sl], u[trig]) - x[i_thr]

        return guard

    def _threshold(self, lay: _Layout, theta: np.ndarray, u: np.ndarray) -> tuple[float, float]:
        """The threshold to hold from estimate ``theta`` at inputs ``u``, and its floor."""
        e = u[lay.trig]
        floor = self.rule.floor(theta, self._in_force().signal_error(u[lay.scale], lay.noise_trigger))
        return float(self.rule.threshold(theta, e, floor)), floor

    def _data_error(self, lay: _Layout, t: float, x: np.ndarray, u: np.ndarray, big: np.ndarray,
                    length: float, reduced_terms: Callable[..., np.ndarray]) -> MomentError:
        """Error bounds of the window matrix (:meth:`Resolution.moment_error`)."""
        sums, gram = self.moments.parts(x)
        noisy = np.flatnonzero(lay.noise_signals)
        shifts = None
        if noisy.size:
            # How far Ψ moves when each measured signal moves by its RMS noise, at this instant.
            base = reduced_terms(t, x, u)
            shifts = np.empty((noisy.size,) + base.shape)
            for j, k in enumerate(noisy):
                moved = np.array(u, dtype=float)
                moved[k] += lay.noise_signals[k]
                shifts[j] = reduced_terms(t, x, moved) - base
        return self._in_force().moment_error(big, sums, gram, length, shifts)

    def _reset(self, kind: str, lay: _Layout, reduced_terms: Callable[..., np.ndarray]) -> Callable[..., Any]:
        moments, solver, rule = self.moments, self.solver, self.rule

        def reset(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> tuple[np.ndarray, dict]:
            x = np.array(x, dtype=float)
            length = t - x[lay.i_t0]
            big = moments.window_gram(x, length)  # once: G, Z, the error and the residual all come from it
            G, Z = moments.split(big)
            before = x[lay.theta].copy()
            result = solver.solve(G, Z, before, self._data_error(lay, t, x, u, big, length, reduced_terms))
            threshold, floor = self._threshold(lay, result.theta, u)
            info = {
                "kind": kind,
                "rank": result.rank,
                "changed": result.changed,
                "theta_before": before,
                "theta_after": result.theta.copy(),
                "V": rule.level(before, u[lay.trig]),
                "threshold": float(x[lay.i_thr]),
                "residual": moments.residual_of(big, result.theta[lay.unknown]),
                "floor": floor,
                **result.record(),
            }
            x[lay.theta] = result.theta
            x[lay.i_thr] = threshold
            x[lay.i_tau] = t
            moments.recentre(x, length)
            return x, info

        return reset

    def _next_period(self, lay: _Layout, period: float) -> Callable[..., float]:
        """τ_i + T; an error where T is below the resolution of floating-point time at τ_i."""

        def next_time(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> float:
            tau = float(x[lay.i_tau])
            if not tau + period > tau:  # τ + T rounds to τ: the periodic update could never happen
                raise InvalidArgumentError(
                    f"{self.name}: period: expected a positive number that time can resolve at t = {tau:.6g} s "
                    f"(at least {math.ulp(tau):.3g} s there), got {period:g}"
                )
            return tau + period

        return next_time

    def _initializer(self, lay: _Layout, reduced_terms: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
        moments, parameter_set = self.moments, self.parameter_set
        checked = self.theta0.tobytes()  # the constructor found θ̂0 in Θ: not asked again at every run

        def initializer(t0: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            x = np.array(x, dtype=float)
            theta = x[lay.theta]
            if not np.all(np.isfinite(theta)):
                raise InvalidArgumentError(f"{self.name}: the initial estimate is not finite: {theta.tolist()}")
            if theta.tobytes() != checked and not parameter_set.contains(theta):
                raise ParameterSetError(
                    f"{self.name}: the initial estimate {theta.tolist()} lies outside the parameter set"
                )
            # Centre the moments at Ψ(t0) = [Φ | P](t0): offsets never enter the integrands.
            moments.start(x, reduced_terms(t0, x, u)[: lay.m])
            x[lay.i_thr] = self._threshold(lay, theta, u)[0]
            x[lay.i_tau] = t0
            x[lay.i_t0] = t0
            return x

        return initializer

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
