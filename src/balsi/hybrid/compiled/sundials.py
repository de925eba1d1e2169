"""CVODE (SUNDIALS) through ctypes, from the libraries that ship inside fmpy's wheels.

Only what the compiled backend calls is bound. Every function takes plain ``c_void_p``
pointers, so numba-compiled code can call the same ctypes objects (passed to it as
arguments: numba cannot cache code that holds ctypes functions as globals). The
integrator object :class:`Cvode` owns the SUNDIALS context, the state vector and the
solver memory, and frees them when it is collected.
"""

from __future__ import annotations

import ctypes
import functools
import math
from ctypes import POINTER, byref, c_double, c_int, c_int64, c_long, c_void_p
from typing import Any

import numpy as np

from ...core.errors import MissingDependencyError

__all__ = ["Cvode", "CvodeLibrary", "library", "CV_SUCCESS", "CV_TSTOP_RETURN", "CV_ROOT_RETURN"]

CV_ADAMS, CV_BDF = 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2
CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 0, 1, 2
#: CVODE's failure flags, as its documentation names them.
FLAG_NAMES = {
    -1: "CV_TOO_MUCH_WORK", -2: "CV_TOO_MUCH_ACC", -3: "CV_ERR_FAILURE", -4: "CV_CONV_FAILURE",
    -5: "CV_LINIT_FAIL", -6: "CV_LSETUP_FAIL", -7: "CV_LSOLVE_FAIL", -8: "CV_RHSFUNC_FAIL",
    -9: "CV_FIRST_RHSFUNC_ERR", -10: "CV_REPTD_RHSFUNC_ERR", -11: "CV_UNREC_RHSFUNC_ERR",
    -12: "CV_RTFUNC_FAIL", -22: "CV_ILL_INPUT", -27: "CV_TOO_CLOSE",
}
_ERR_HANDLER = ctypes.CFUNCTYPE(None, c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, c_int,
                                c_void_p, c_void_p)


class CvodeLibrary:
    """The bound CVODE, N_Vector and solver functions (one instance per process)."""

    def __init__(self) -> None:
        try:
            from fmpy.sundials import libraries
        except (ImportError, OSError) as exc:  # pragma: no cover - fmpy is a dependency
            raise MissingDependencyError(f"fmpy's SUNDIALS libraries cannot be loaded: {exc}") from exc
        core, nvec, cvode = libraries.sundials_core, libraries.sundials_nvecserial, libraries.sundials_cvode
        dense_m, dense_ls = libraries.sundials_sunmatrixdense, libraries.sundials_sunlinsoldense

        def bind(lib: Any, name: str, restype: Any, *argtypes: Any) -> Any:
            # lib[name] is a new function object: getattr's is shared with fmpy, which sets its own types
            fn = lib[name]
            fn.restype, fn.argtypes = restype, list(argtypes)
            return fn

        v, d, i = c_void_p, c_double, c_int
        self.SUNContext_Create = bind(core, "SUNContext_Create", i, i, v)
        self.SUNContext_Free = bind(core, "SUNContext_Free", i, v)
        self.SUNContext_ClearErrHandlers = bind(core, "SUNContext_ClearErrHandlers", i, v)
        self.SUNContext_PushErrHandler = bind(core, "SUNContext_PushErrHandler", i, v, _ERR_HANDLER, v)
        self.N_VNew_Serial = bind(nvec, "N_VNew_Serial", v, c_int64, v)
        self.N_VDestroy = bind(nvec, "N_VDestroy_Serial", None, v)
        self.N_VGetArrayPointer = bind(nvec, "N_VGetArrayPointer_Serial", POINTER(d), v)
        self.N_VEnableFusedOps = bind(nvec, "N_VEnableFusedOps_Serial", i, v, i)
        self.SUNDenseMatrix = bind(dense_m, "SUNDenseMatrix", v, c_int64, c_int64, v)
        self.SUNMatDestroy = bind(dense_m, "SUNMatDestroy_Dense", None, v)
        self.SUNLinSol_Dense = bind(dense_ls, "SUNLinSol_Dense", v, v, v, v)
        self.SUNLinSolFree = bind(dense_ls, "SUNLinSolFree_Dense", i, v)
        self.SUNNonlinSol_FixedPoint = bind(cvode, "SUNNonlinSol_FixedPoint", v, v, i, v)
        self.SUNNonlinSolFree = bind(cvode, "SUNNonlinSolFree_FixedPoint", i, v)
        self.CVodeCreate = bind(cvode, "CVodeCreate", v, i, v)
        self.CVodeFree = bind(cvode, "CVodeFree", None, v)
        self.CVodeInit = bind(cvode, "CVodeInit", i, v, v, d, v)
        self.CVodeReInit = bind(cvode, "CVodeReInit", i, v, d, v)
        self.CVodeSStolerances = bind(cvode, "CVodeSStolerances", i, v, d, d)
        self.CVodeSVtolerances = bind(cvode, "CVodeSVtolerances", i, v, d, v)
        self.CVodeSetUserData = bind(cvode, "CVodeSetUserData", i, v, v)
        self.CVodeSetMaxNumSteps = bind(cvode, "CVodeSetMaxNumSteps", i, v, c_long)
        self.CVodeSetMaxStep = bind(cvode, "CVodeSetMaxStep", i, v, d)
        self.CVodeSetInitStep = bind(cvode, "CVodeSetInitStep", i, v, d)
        self.CVodeSetMaxHnilWarns = bind(cvode, "CVodeSetMaxHnilWarns", i, v, i)
        self.CVodeSetStopTime = bind(cvode, "CVodeSetStopTime", i, v, d)
        self.CVodeSetNonlinearSolver = bind(cvode, "CVodeSetNonlinearSolver", i, v, v)
        self.CVodeSetLinearSolver = bind(cvode, "CVodeSetLinearSolver", i, v, v, v)
        self.CVodeRootInit = bind(cvode, "CVodeRootInit", i, v, i, v)
        self.CVodeSetRootDirection = bind(cvode, "CVodeSetRootDirection", i, v, v)
        self.CVodeSetNoInactiveRootWarn = bind(cvode, "CVodeSetNoInactiveRootWarn", i, v)
        self.CVodeGetRootInfo = bind(cvode, "CVodeGetRootInfo", i, v, v)
        self.CVodeGetNumSteps = bind(cvode, "CVodeGetNumSteps", i, v, v)
        self.CVodeGetNumRhsEvals = bind(cvode, "CVodeGetNumRhsEvals", i, v, v)
        self.CVodeGetCurrentStep = bind(cvode, "CVodeGetCurrentStep", i, v, v)
        self.CVodeGetCurrentTime = bind(cvode, "CVodeGetCurrentTime", i, v, v)
        # Called from compiled code, many times per segment.
        self.CVode = bind(cvode, "CVode", i, v, d, v, v, i)
        self.CVodeGetDky = bind(cvode, "CVodeGetDky", i, v, d, i, v)
        #: Addresses of the functions compiled code calls (see pointers.c_caller).
        self.addresses = {
            name: int(ctypes.cast(getattr(self, name), c_void_p).value or 0)
            for name in ("CVode", "CVodeGetDky", "CVodeReInit", "CVodeSetStopTime", "CVodeGetNumSteps",
                         "CVodeGetNumRhsEvals")
        }


@functools.cache
def library() -> CvodeLibrary:
    """The process's :class:`CvodeLibrary` (loaded on first use).

    Examples
    --------
    >>> library() is library()
    True
    """
    return CvodeLibrary()


def _silent(code: int, line: bytes, func: bytes, file: bytes, msg: int, err_user: Any, ctx: Any) -> None:
    """SUNDIALS' error handler: failures reach the caller as return flags instead."""


_SILENT = _ERR_HANDLER(_silent)


class Cvode:
    """One CVODE integrator for ``n`` states with ``n_roots`` root functions.

    Parameters
    ----------
    n : int
        Number of states.
    rhs, root : int
        Addresses of the C callbacks ``int f(double t, N_Vector y, N_Vector ydot, void*)``
        and ``int g(double t, N_Vector y, double* gout, void*)``.
    n_roots : int
        Number of root functions (0: none).
    user_data : ndarray
        The float64 array whose address the callbacks receive (kept alive here).
    stiff : bool
        BDF with a dense Newton solver (True) or Adams with fixed-point iteration.
    rtol, atol : float or array
        Tolerances.
    max_step, first_step : float
        Largest step (inf: none) and first step (None: CVODE's estimate).

    Examples
    --------
    >>> Cvode.__name__
    'Cvode'
    """

    def __init__(
        self, n: int, rhs: int, root: int, n_roots: int, user_data: np.ndarray, *, stiff: bool,
        rtol: float, atol: Any, max_step: float, first_step: float | None,
    ) -> None:
        lib = self.lib = library()
        self.n, self.n_roots = n, n_roots
        self.user_data = user_data
        self._owned: list[tuple[Any, Any]] = []
        ctx = c_void_p()
        self._check(lib.SUNContext_Create(0, byref(ctx)), "SUNContext_Create")
        self.ctx = ctx
        lib.SUNContext_ClearErrHandlers(ctx)
        lib.SUNContext_PushErrHandler(ctx, _SILENT, None)
        self.y = lib.N_VNew_Serial(max(n, 1), ctx)
        self._owned.append((lib.N_VDestroy, self.y))
        self.y_array = np.ctypeslib.as_array(lib.N_VGetArrayPointer(self.y), (max(n, 1),))
        # Fused vector operations (one pass for the Nordsieck array's several axpys): CVODE's
        # own work per step, not the right-hand side, dominates a small compiled diagram.
        # CVODE's internal vectors are clones of y and inherit the setting.
        self._check(lib.N_VEnableFusedOps(self.y, 1), "N_VEnableFusedOps_Serial")
        self.yi = lib.N_VNew_Serial(max(n, 1), ctx)  # where CVODE's interpolant is evaluated
        self._owned.append((lib.N_VDestroy, self.yi))
        self.mem = c_void_p(lib.CVodeCreate(CV_BDF if stiff else CV_ADAMS, ctx))
        if not self.mem.value:
            raise MemoryError("CVodeCreate failed")
        self._check(lib.CVodeInit(self.mem, rhs, 0.0, self.y), "CVodeInit")
        atol_arr = np.asarray(atol, dtype=float)
        if atol_arr.ndim == 0:
            self._check(lib.CVodeSStolerances(self.mem, float(rtol), float(atol_arr)), "CVodeSStolerances")
        else:
            av = lib.N_VNew_Serial(n, ctx)
            self._owned.append((lib.N_VDestroy, av))
            np.ctypeslib.as_array(lib.N_VGetArrayPointer(av), (n,))[:] = atol_arr
            self._check(lib.CVodeSVtolerances(self.mem, float(rtol), av), "CVodeSVtolerances")
        self._check(lib.CVodeSetUserData(self.mem, user_data.ctypes.data), "CVodeSetUserData")
        self._check(lib.CVodeSetMaxNumSteps(self.mem, 10**7), "CVodeSetMaxNumSteps")
        self._check(lib.CVodeSetMaxHnilWarns(self.mem, -1), "CVodeSetMaxHnilWarns")
        if math.isfinite(max_step):
            self._check(lib.CVodeSetMaxStep(self.mem, float(max_step)), "CVodeSetMaxStep")
        self.first_step = first_step
        if stiff:
            mat = lib.SUNDenseMatrix(n, n, ctx)
            ls = lib.SUNLinSol_Dense(self.y, mat, ctx)
            self._owned += [(lib.SUNMatDestroy, mat), (lib.SUNLinSolFree, ls)]
            self._check(lib.CVodeSetLinearSolver(self.mem, ls, mat), "CVodeSetLinearSolver")
        else:
            nls = lib.SUNNonlinSol_FixedPoint(self.y, 0, ctx)
            self._owned.append((lib.SUNNonlinSolFree, nls))
            self._check(lib.CVodeSetNonlinearSolver(self.mem, nls), "CVodeSetNonlinearSolver")
        if n_roots:
            self._check(lib.CVodeRootInit(self.mem, n_roots, root), "CVodeRootInit")
            lib.CVodeSetNoInactiveRootWarn(self.mem)
        self.root_info = np.zeros(max(n_roots, 1), dtype=np.intc)
        self.tret = np.zeros(1)
        self._long = c_long()
        self._double = c_double()

    @staticmethod
    def _check(flag: int, what: str) -> None:
        if flag != 0:
            raise RuntimeError(f"{what} failed with flag {flag} ({FLAG_NAMES.get(flag, 'unknown')})")

    def restart(self, t: float, t_stop: float, directions: np.ndarray | None) -> None:
        """Start a new segment at t from the state in :attr:`y_array`, ending at ``t_stop``
        (CVODE's stop time)."""
        lib = self.lib
        self.tret[0] = t
        self._check(lib.CVodeReInit(self.mem, t, self.y), "CVodeReInit")
        self._check(lib.CVodeSetStopTime(self.mem, t_stop), "CVodeSetStopTime")
        if self.first_step is not None:
            self._check(lib.CVodeSetInitStep(self.mem, min(self.first_step, t_stop - t)), "CVodeSetInitStep")
        if self.n_roots and directions is not None:
            dirs = np.ascontiguousarray(directions, dtype=np.intc)
            self._check(lib.CVodeSetRootDirection(self.mem, dirs.ctypes.data), "CVodeSetRootDirection")

    def roots_found(self) -> np.ndarray:
        """Which root functions crossed at the last root return (CVODE's rootsfound)."""
        self._check(self.lib.CVodeGetRootInfo(self.mem, self.root_info.ctypes.data), "CVodeGetRootInfo")
        return self.root_info[: self.n_roots].copy()

    def interpolate(self, t: float) -> np.ndarray:
        """CVODE's interpolant of the integrated states at t, within the last step (a copy)."""
        self._check(self.lib.CVodeGetDky(self.mem, float(t), 0, self.yi), "CVodeGetDky")
        return np.ctypeslib.as_array(self.lib.N_VGetArrayPointer(self.yi), (max(self.n, 1),)).copy()

    def counter(self, name: str) -> int:
        """CVODE's number of steps (``"steps"``) or right-hand-side calls (``"rhs"``)."""
        fn = self.lib.CVodeGetNumSteps if name == "steps" else self.lib.CVodeGetNumRhsEvals
        self._check(fn(self.mem, byref(self._long)), f"CVodeGetNum {name}")
        return int(self._long.value)

    def current_step(self) -> float:
        """The step size CVODE would try next."""
        self.lib.CVodeGetCurrentStep(self.mem, byref(self._double))
        return float(self._double.value)

    def close(self) -> None:
        """Free the SUNDIALS objects (also done when the object is collected)."""
        lib = getattr(self, "lib", None)
        if lib is None:
            return
        mem = getattr(self, "mem", None)
        if mem is not None and mem.value:
            lib.CVodeFree(byref(mem))
        for free, obj in reversed(self._owned):
            free(obj)
        self._owned = []
        ctx = getattr(self, "ctx", None)
        if ctx is not None and ctx.value:
            lib.SUNContext_Free(byref(ctx))  # sets it to NULL
        self.lib = None  # type: ignore[assignment]

    def __del__(self) -> None:
        try:
            self.close()
        except (TypeError, AttributeError):  # interpreter shutdown: the libraries are gone
            pass
