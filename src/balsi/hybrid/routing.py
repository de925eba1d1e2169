"""Flatten a python-control diagram into a precomputed evaluation order (the Python path).

python-control's ``InterconnectedSystem`` recomputes every block output several
times per right-hand side (it iterates until the inputs settle). Here the diagram is
flattened once: every leaf block's input is a fixed linear map (usually a plain
gather) of the vector V = [all leaf outputs, external inputs]; blocks without direct
feedthrough are evaluated first, then the feedthrough blocks in dependency order, so
each output function runs once per evaluation. Feedthrough cycles are evaluated by
fixed-point iteration (as python-control does) and raise
:class:`~balsi.AlgebraicLoopError` if they do not settle.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

import control as ct
import numpy as np
import scipy.sparse as sp

from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector
from ..core.errors import AlgebraicLoopError, BalsiError, CallbackError, InvalidArgumentError

__all__ = ["FlatDiagram", "Leaf", "initial_state"]


class Leaf:
    """One leaf block of a flattened diagram (internal record, public for introspection)."""

    __slots__ = (
        "sys", "path", "x0", "x1", "y0", "y1", "nu", "idx", "W", "u", "u_zero",
        "upd", "out", "params", "feedthrough", "direct",
    )
    # Set by FlatDiagram when it lays out the state and signal vectors.
    x0: int
    x1: int
    y0: int
    y1: int
    upd: Callable[..., Any]
    out: Callable[..., Any]
    params: dict[str, Any]

    def __init__(self, sys: ct.InputOutputSystem, path: str) -> None:
        self.sys, self.path = sys, path
        self.nu = sys.ninputs
        self.u_zero = np.zeros(self.nu)
        self.u = self.u_zero
        self.idx: np.ndarray | None = None
        self.W: np.ndarray | None = None
        self.feedthrough = True
        # balsi blocks return 1-D float arrays: call their functions directly.
        self.direct = isinstance(sys, HybridIOSystem)

    def bind(self) -> None:
        sys = self.sys
        self.params = getattr(sys, "_current_params", {})
        if self.direct:
            self.upd = sys.updfcn
            if sys.outfcn is None:
                self.out = lambda t, x, u, p: x
            else:
                self.out = sys.outfcn
        else:
            self.upd = lambda t, x, u, p, _s=sys: _s._rhs(t, x, u)
            self.out = lambda t, x, u, p, _s=sys: _s._out(t, x, u)

    def gather(self, V: np.ndarray) -> np.ndarray:
        return V[self.idx] if self.W is None else self.W @ V


def _widen(A: np.ndarray, n: int, extra: np.ndarray | None = None) -> np.ndarray:
    """``[A, 0]`` with n columns in all, then ``extra``'s columns (np.pad and hstack without their overhead)."""
    k = 0 if extra is None else extra.shape[1]
    if k == 0 and A.shape[1] == n:
        return A
    W = np.zeros((A.shape[0], n + k), dtype=np.result_type(A, extra) if k else A.dtype)
    W[:, : A.shape[1]] = A
    if k:
        W[:, n:] = extra
    return W


#: Above this many multiply-adds a product of two maps is formed sparse: the maps are gathers
#: and gains, and a dense product of that size starts BLAS threads (at six joints, ~15 ms a
#: product on a loaded machine, against microseconds for the sparse one).
_DENSE_WORK = 50_000


def _mul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` of two maps, dense for small ones, sparse otherwise (equal: it skips only zeros)."""
    if A.shape[0] * A.shape[1] * B.shape[1] <= _DENSE_WORK:
        return A @ B
    return np.asarray(sp.csr_array(A) @ B)


def _inverse_times(C: np.ndarray, Q_all: np.ndarray, rhs: np.ndarray, name: str) -> np.ndarray:
    """(1 − C Q_all)⁻¹ rhs, solved on the coupled part only.

    B = C Q_all is non-zero only in the columns of the inputs that a nested diagram passes
    straight to its outputs (a leaf's own feedthrough runs through its functions, not these
    maps). With S those columns, 1 − B = 1 − B_S E_Sᵀ and (1 − B)⁻¹ = 1 + B_S (1 − B_SS)⁻¹ E_Sᵀ:
    one |S| × |S| solve, and none for a diagram of leaves (at six joints a dense inverse of all
    112 inputs took ~100 ms under threaded BLAS).
    """
    B = _mul(C, Q_all)
    coupled = np.flatnonzero(np.any(B != 0.0, axis=0))
    if coupled.size == 0:
        return rhs
    B_S = B[:, coupled]
    try:
        X = np.linalg.solve(np.eye(coupled.size) - B_S[coupled], rhs[coupled])
    except np.linalg.LinAlgError as exc:
        raise AlgebraicLoopError(f"{name}: a static loop of gains has no solution") from exc
    return rhs + _mul(B_S, X)


def _children(sys: ct.InterconnectedSystem) -> list[tuple[str, ct.InputOutputSystem]]:
    """The blocks of an interconnection, with the names it knows them by."""
    # python-control renames duplicated blocks in syslist_index only (the same object
    # may sit in syslist twice): take the names from there.
    names = {k: name for name, k in sys.syslist_index.items()}
    return [(names.get(k, sub.name or f"sys{k}"), sub) for k, sub in enumerate(sys.syslist)]


def _new_leaf(sys: ct.InputOutputSystem, path: str, leaves: list[Leaf]) -> Leaf:
    if not isinstance(sys, ct.InputOutputSystem) or sys.ninputs is None or sys.noutputs is None:
        raise InvalidArgumentError(f"cannot simulate {sys!r}: not a python-control I/O system with known sizes")
    if sys.isdtime(strict=True):
        raise InvalidArgumentError(f"{sys.name}: discrete-time blocks are not supported; use events instead")
    leaf = Leaf(sys, path)
    leaves.append(leaf)
    return leaf


def _leaves(sys: ct.InputOutputSystem, prefix: str, leaves: list[Leaf], name: str | None = None) -> None:
    """Append the leaf blocks of ``sys`` to ``leaves`` in :func:`_leaves_and_maps`'s order, without the maps."""
    if not isinstance(sys, ct.InterconnectedSystem):
        _new_leaf(sys, prefix + (name or sys.name or "sys"), leaves)
        return
    for sub_name, sub in _children(sys):
        if isinstance(sub, ct.InterconnectedSystem):
            _leaves(sub, prefix + sub_name + ".", leaves)
        else:
            _leaves(sub, prefix, leaves, sub_name)


def _leaves_and_maps(
    sys: ct.InputOutputSystem, prefix: str, leaves: list[Leaf], name: str | None = None
) -> tuple[list, np.ndarray, np.ndarray]:
    """Return ([(leaf, L, M)], P, Q) for ``sys``.

    Leaf inputs are L @ Y + M @ u_sys and the outputs of ``sys`` are P @ Y + Q @ u_sys,
    where Y is the (global, growing) vector of all leaf outputs. Columns of L and P are
    padded later to the final size of Y.
    """
    if not isinstance(sys, ct.InterconnectedSystem):
        offset = sum(lf.sys.noutputs for lf in leaves)
        leaf = _new_leaf(sys, prefix + (name or sys.name or "sys"), leaves)
        P = np.zeros((sys.noutputs, offset + sys.noutputs))
        P[:, offset:] = np.eye(sys.noutputs)
        feed = np.zeros((sys.noutputs, sys.ninputs))
        return [(leaf, np.zeros((sys.ninputs, offset + sys.noutputs)), np.eye(sys.ninputs))], P, feed
    subs = []
    for sub_name, sub in _children(sys):
        if isinstance(sub, ct.InterconnectedSystem):
            subs.append(_leaves_and_maps(sub, prefix + sub_name + ".", leaves))
        else:
            subs.append(_leaves_and_maps(sub, prefix, leaves, sub_name))
    ny = sum(lf.sys.noutputs for lf in leaves)
    P_all = np.vstack([_widen(s[1], ny) for s in subs]) if subs else np.zeros((0, ny))
    nin = [s[2].shape[1] for s in subs]
    n_sub_in = sum(nin)
    Q_all = np.zeros((P_all.shape[0], n_sub_in))
    r = c = 0
    for s, k in zip(subs, nin):
        Q_all[r : r + s[2].shape[0], c : c + k] = s[2]
        r, c = r + s[2].shape[0], c + k
    C, Imap = sys.connect_map, sys.input_map
    # u_subs = C (P_all Y + Q_all u_subs) + Imap u_sys
    U = _inverse_times(C, Q_all, np.hstack([_mul(C, P_all), Imap]), sys.name)
    Uy, Uu = U[:, :ny], U[:, ny:]
    out_leaves = []
    c = 0
    for s, k in zip(subs, nin):
        Ly, Lu = Uy[c : c + k], Uu[c : c + k]
        for leaf, L, M in s[0]:
            out_leaves.append((leaf, _widen(L, ny) + _mul(M, Ly), _mul(M, Lu)))
        c += k
    n_sub_out = P_all.shape[0]
    Om_y, Om_u = sys.output_map[:, :n_sub_out], sys.output_map[:, n_sub_out:]
    P = _mul(Om_y, P_all + _mul(Q_all, Uy)) + _mul(Om_u, Uy)
    Q = _mul(Om_y, _mul(Q_all, Uu)) + _mul(Om_u, Uu)
    return out_leaves, P, Q


def _probe_feedthrough(leaf: Leaf, t0: float) -> bool:
    sys = leaf.sys
    if leaf.nu == 0:
        return False
    if isinstance(sys, HybridIOSystem) and sys.feedthrough is not None:
        return bool(sys.feedthrough)
    if isinstance(sys, ct.StateSpace):
        return bool(np.any(sys.D != 0))
    if isinstance(sys, ct.NonlinearIOSystem) and sys.outfcn is None:
        return False
    rng = np.random.default_rng(1234)
    x = np.asarray(getattr(sys, "default_state", np.zeros(sys.nstates)), dtype=float)
    try:
        # Probe inputs are arbitrary: silence what they may provoke (a division by zero, ...).
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            y0 = np.array(leaf.out(t0, x, np.zeros(leaf.nu), leaf.params), dtype=float)
            for _ in range(2):
                y1 = np.array(leaf.out(t0, x, rng.standard_normal(leaf.nu), leaf.params), dtype=float)
                if not np.array_equal(y0, y1, equal_nan=True):
                    return True
    except Exception:  # noqa: BLE001 - an output that fails on a probe is treated as feedthrough
        return True
    return False


class FlatDiagram:
    """A python-control system flattened for fast evaluation.

    Parameters
    ----------
    system : control.InputOutputSystem
        A ``NonlinearIOSystem``, ``StateSpace`` or (nested) ``InterconnectedSystem``.
    params : dict, optional
        Parameters passed to the blocks, as in ``control.input_output_response``.
    t0 : float
        Time used to probe blocks whose feedthrough is unknown.

    Examples
    --------
    >>> import control as ct
    >>> lag = ct.nlsys(lambda t, x, u, p: -x + u, None, inputs=["u"], states=["x"], outputs=["x"], name="lag")
    >>> gain = ct.nlsys(None, lambda t, x, u, p: -2 * u, inputs=["x"], outputs=["u"], name="k")
    >>> d = FlatDiagram(ct.interconnect([lag, gain], inputs=[], outputs=["x"]))
    >>> d.derivative(0.0, np.array([1.0]), np.zeros(0))
    array([-3.])
    """

    def __init__(self, system: ct.InputOutputSystem, params: Mapping[str, Any] | None = None, t0: float = 0.0) -> None:
        if not isinstance(system, ct.InputOutputSystem):
            raise InvalidArgumentError(f"system must be a python-control I/O system, got {type(system).__name__}")
        self.system = system
        system._update_params(dict(params) if params else {})
        leaves: list[Leaf] = []
        entries, P, Q = _leaves_and_maps(system, "", leaves)
        self.leaves = leaves
        self.ny = ny = sum(lf.sys.noutputs for lf in leaves)
        self.nu = nu = system.ninputs
        self.nx = 0
        y = 0
        for leaf, L, M in entries:
            leaf.bind()
            leaf.x0, leaf.x1 = self.nx, self.nx + leaf.sys.nstates
            leaf.y0, leaf.y1 = y, y + leaf.sys.noutputs
            self.nx, y = leaf.x1, leaf.y1
            W = _widen(L, ny, M)
            rows_unit = np.all((W == 0) | (W == 1), axis=1) & (np.sum(W != 0, axis=1) == 1)
            if W.shape[0] == 0 or np.all(rows_unit):
                leaf.idx = np.argmax(W, axis=1) if W.shape[0] else np.zeros(0, dtype=int)
            else:
                leaf.W = W
        if self.nx != system.nstates:
            raise InvalidArgumentError(
                f"internal: flattened {self.nx} states but the system has {system.nstates}"
            )
        self.out_map = _widen(P, ny, Q)
        self.V = np.zeros(ny + nu)
        for leaf in leaves:
            leaf.feedthrough = _probe_feedthrough(leaf, t0)
        self._order(entries)
        self.stateful = [lf for lf in leaves if lf.sys.nstates > 0]
        self.state_labels = list(system.state_labels)
        self.output_labels = list(system.output_labels)
        self.input_labels = list(system.input_labels)
        self.by_path = {lf.path: lf for lf in leaves}
        if not self.loop:
            # Straight-line code, generated on first use (the compiled backend may never need it).
            self.derivative = self._lazy("derivative")  # type: ignore[method-assign]
            self.outputs = self._lazy("outputs")  # type: ignore[method-assign]

    def _lazy(self, name: str) -> Any:
        def first_call(*args: Any, **kwargs: Any) -> Any:
            self.derivative, self.outputs = self._generate()  # type: ignore[method-assign]
            return getattr(self, name)(*args, **kwargs)

        return first_call

    def _generate(self) -> tuple[Any, Any]:
        """Straight-line Python for :meth:`derivative` and :meth:`outputs`.

        Every slice, block function and parameter dict is bound as a constant, so an
        evaluation is a fixed sequence of calls with no loops or attribute lookups.
        Diagrams with a feedthrough loop keep the generic methods.
        """
        env: dict[str, Any] = {
            "V": self.V, "out_map": self.out_map, "dot": np.dot, "empty": np.empty, "blame": self.blame,
        }
        index = {id(lf): k for k, lf in enumerate(self.leaves)}
        for k, lf in enumerate(self.leaves):
            env[f"o{k}"], env[f"f{k}"], env[f"p{k}"], env[f"z{k}"] = lf.out, lf.upd, lf.params, lf.u_zero
            env[f"g{k}"] = lf.idx if lf.W is None else lf.W
        gather = lambda lf: f"V[g{index[id(lf)]}]" if lf.W is None else f"g{index[id(lf)]} @ V"  # noqa: E731
        body = [f"V[{self.ny}:] = U"] if self.nu else []
        for lf in self.static_first:
            k = index[id(lf)]
            body.append(f"V[{lf.y0}:{lf.y1}] = o{k}(t, X[{lf.x0}:{lf.x1}], z{k}, p{k})")
        for lf in self.ordered:
            k = index[id(lf)]
            body.append(f"u{k} = {gather(lf)}")
            body.append(f"V[{lf.y0}:{lf.y1}] = o{k}(t, X[{lf.x0}:{lf.x1}], u{k}, p{k})")
        deriv = list(body) + [f"dX = empty({self.nx})"]
        for lf in self.stateful:
            k = index[id(lf)]
            u = f"u{k}" if lf.feedthrough else gather(lf)
            deriv.append(f"dX[{lf.x0}:{lf.x1}] = f{k}(t, X[{lf.x0}:{lf.x1}], {u}, p{k})")
        deriv.append("return dX")
        outs = body + ["return dot(out_map, V, out=out)"]
        # A block that raises is named by blame (a try costs nothing until something raises).
        catch = "\n    except Exception as exc:\n        blame(t, X, U, exc)\n        raise\n"
        src = (
            "def derivative(t, X, U):\n    try:\n        " + "\n        ".join(deriv) + catch
            + "def outputs(t, X, U, out=None):\n    try:\n        " + "\n        ".join(outs) + catch
        )
        exec(compile(src, f"<balsi routing of {self.system.name}>", "exec"), env)  # noqa: S102 - generated above
        self.source = src
        return env["derivative"], env["outputs"]

    def _order(self, entries: list) -> None:
        ft = [lf for lf in self.leaves if lf.feedthrough]
        self.static_first = [lf for lf in self.leaves if not lf.feedthrough]
        deps: dict[int, set[int]] = {}
        for lf in ft:
            # The columns of V the leaf reads (a gather reads exactly its indices).
            cols = np.unique(lf.idx) if lf.idx is not None else np.flatnonzero(np.any(lf.W != 0, axis=0))
            deps[id(lf)] = {id(o) for o in ft if o is not lf and np.any((cols >= o.y0) & (cols < o.y1))}
            if np.any((cols >= lf.y0) & (cols < lf.y1)):
                deps[id(lf)].add(id(lf))
        order: list[Leaf] = []
        remaining = list(ft)
        done: set[int] = set()
        progress = True
        while remaining and progress:
            progress = False
            for lf in list(remaining):
                if deps[id(lf)] <= done:
                    order.append(lf)
                    done.add(id(lf))
                    remaining.remove(lf)
                    progress = True
        self.ordered = order
        self.loop = remaining  # feedthrough blocks in (or behind) a cycle

    # -- evaluation -------------------------------------------------------------------

    def evaluate(self, t: float, X: np.ndarray, U: np.ndarray, inputs: bool = True) -> np.ndarray:
        """Compute every leaf output (into V) and, unless ``inputs`` is False, every
        leaf's current input (which the derivatives and guards read); return V.

        A block function that raises gives a :class:`~balsi.core.CallbackError` naming
        the block (see :meth:`blame`).
        """
        try:
            return self._evaluate(t, X, U, inputs)
        except Exception as exc:
            self.blame(t, X, U, exc)
            raise

    def _evaluate(self, t: float, X: np.ndarray, U: np.ndarray, inputs: bool) -> np.ndarray:
        V = self.V
        ny = self.ny
        if self.nu:
            V[ny:] = U
        for lf in self.static_first:
            V[lf.y0 : lf.y1] = lf.out(t, X[lf.x0 : lf.x1], lf.u_zero, lf.params)
        for lf in self.ordered:
            u = V[lf.idx] if lf.W is None else lf.W @ V
            lf.u = u
            V[lf.y0 : lf.y1] = lf.out(t, X[lf.x0 : lf.x1], u, lf.params)
        if self.loop:
            self._settle_loop(t, X)
        if inputs:
            for lf in self.static_first:
                lf.u = V[lf.idx] if lf.W is None else lf.W @ V
        return V

    def _settle_loop(self, t: float, X: np.ndarray) -> None:
        V = self.V
        for _ in range(len(self.loop) + 2):
            for lf in self.loop:
                lf.u = lf.gather(V)
                V[lf.y0 : lf.y1] = lf.out(t, X[lf.x0 : lf.x1], lf.u, lf.params)
            if all(np.array_equal(lf.gather(V), lf.u) for lf in self.loop):
                return
        names = [lf.path for lf in self.loop]
        raise AlgebraicLoopError(f"algebraic loop through blocks {names} does not settle")

    def derivative(self, t: float, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """dX/dt of the whole diagram."""
        self.evaluate(t, X, U)
        dX = np.empty(self.nx)
        try:
            for lf in self.stateful:
                dX[lf.x0 : lf.x1] = lf.upd(t, X[lf.x0 : lf.x1], lf.u, lf.params)
        except Exception as exc:
            self.blame(t, X, U, exc)
            raise
        return dX

    def blame(self, t: float, X: np.ndarray, U: np.ndarray, exc: Exception) -> None:
        """Raise a CallbackError naming the block whose function raised ``exc`` at (t, X, U).

        balsi's own errors pass unchanged (they name their cause already). The block
        functions are pure, so calling them one by one at the same point finds the one
        that raised; the error is chained to the original exception.
        """
        if isinstance(exc, BalsiError):
            return
        V = self.V
        if self.nu:
            V[self.ny :] = U
        steps = [(lf, "output", lf.u_zero) for lf in self.static_first] + [(lf, "output", None) for lf in self.ordered]
        steps += [(lf, "output", None) for lf in self.loop]
        steps += [(lf, "update", None) for lf in self.stateful]
        for lf, what, u in steps:
            u = lf.gather(V) if u is None else u
            try:
                if what == "output":
                    V[lf.y0 : lf.y1] = lf.out(t, X[lf.x0 : lf.x1], u, lf.params)
                else:
                    lf.upd(t, X[lf.x0 : lf.x1], u, lf.params)
            except Exception as inner:
                if isinstance(inner, BalsiError):
                    return
                raise CallbackError(
                    f"block {lf.path!r}: its {what} function raised {type(inner).__name__} at t={t:.12g}: {inner}"
                ) from inner
        raise CallbackError(f"evaluating the diagram at t={t:.12g} raised {type(exc).__name__}: {exc}") from exc

    def outputs(self, t: float, X: np.ndarray, U: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The diagram's outputs (written into ``out`` when given)."""
        return np.dot(self.out_map, self.evaluate(t, X, U, inputs=False), out=out)

    def leaf(self, path: str) -> Leaf:
        """The leaf with the given path (block name, ``sub.block`` when nested)."""
        try:
            return self.by_path[path]
        except KeyError:
            raise InvalidArgumentError(f"no block {path!r}; blocks are {list(self.by_path)}") from None


def initial_state(system: ct.InputOutputSystem, overrides: Mapping[str, Any] | None = None) -> np.ndarray:
    """The diagram's initial state from the blocks' defaults and per-block overrides.

    Blocks that define ``default_state`` (the identifier holds θ̂0 there) contribute it;
    other blocks start at zero. ``overrides`` maps block paths (names; ``sub.block``
    when nested) to state vectors.

    Parameters
    ----------
    system : control.InputOutputSystem
        The diagram.
    overrides : mapping, optional
        ``{block_name: state}``.

    Returns
    -------
    ndarray
        The full initial state.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> initial_state(TwoLinkArm().plant(), {"arm": [0, 1, 0, 0]})
    array([0., 1., 0., 0.])
    """
    leaves: list[Leaf] = []
    _leaves(system, "", leaves)
    parts = []
    overrides = dict(overrides or {})
    for lf in leaves:
        n = lf.sys.nstates
        if lf.path in overrides:
            parts.append(as_vector(overrides.pop(lf.path), f"initial state of {lf.path}", n))
        else:
            parts.append(np.asarray(getattr(lf.sys, "default_state", np.zeros(n)), dtype=float).reshape(n))
    if overrides:
        raise InvalidArgumentError(
            f"initial state given for unknown blocks {sorted(overrides)}; blocks are {[lf.path for lf in leaves]}"
        )
    return np.concatenate(parts) if parts else np.zeros(0)
