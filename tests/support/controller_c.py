"""The controller FMU's generated C (law, V, margin, references, moments, their error), called by ctypes.

The files are the ones a controller export writes (``balsi.fmi.model_c.model_sources`` and
``balsi.fmi.controller_c.controller_equations``) plus a few ``ext_*`` wrappers; the
identifier's moment flow is translated for the identifier's own sizes.
"""

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from balsi.core.equations import parse_all
from balsi.core.equations_c import c_source
from balsi.fmi.controller_c import controller_equations
from balsi.fmi.model_c import model_sources
from balsi.identify.moment_equations import MOMENT_FUNCTIONS

_ARRAY = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wshadow", "-Wconversion", "-fPIC", "-shared"]

_LAW = """\
#include "balsi_model.h"
#include "balsi_control_equations.h"
#define N BALSI_N_DOF

/* y = [tau, e]: the FMU's model_evaluate without the sampling around it */
void ext_law(const double *q, const double *qd, const double *q_des, const double *qd_des, const double *qdd_des,
             const double *theta, const double *alpha, const double *beta, double *y) {
    double K[2 * N * N], M[N * N] = {0.0}, b[N] = {0.0}, v[N], tau[N], e[2 * N];
    int i;
    balsi_ce_gains(alpha, beta, K);
    balsi_ce_output(q, qd, q_des, qd_des, qdd_des, theta, BALSI_CONSTANTS, K, tau, e, v, M, b);
    for (i = 0; i < N; i++) y[i] = tau[i];
    for (i = 0; i < 2 * N; i++) y[N + i] = e[i];
}

double ext_tracking(const double *e, const double *w) { return balsi_tracking_lyapunov(e, e, w); }
double ext_backstepping(const double *e, const double *p) { return balsi_backstepping_lyapunov(e, e, p); }
double ext_margin(const double *e, const double *c) { return balsi_quadratic_margin(e, c); }
/* the reference generators as reference.c calls them: 0 set-point (a = q_des), 1 sinusoid (a, b, c, d =
 * amplitude, frequency, phase, offset), 2 minimum-jerk move (a, b = the ends, c = [duration], d = [t_start]) */
void ext_reference(int kind, double t, const double *a, const double *b, const double *c, const double *d,
                   double *y) {
    if (kind == 0)
        balsi_set_point(a, y);
    else if (kind == 1)
        balsi_sinusoid(&t, a, b, c, d, y);
    else
        balsi_minimum_jerk(&t, a, b, c, d, y);
}

double ext_combination_error(const double *Q, const double *S, const double *a, const double *b, const double *tol) {
    double parts[10] = {0.0};
    return balsi_combination_error(Q, S, a, b, tol, parts);
}
"""

_FLOW = """\
#include "balsi_model.h"
#include "moment_flow.h"

/* the moments' derivative for the signals s = [q, qd, tau]: W from the model's C, then the flow */
void ext_flow(const double *s, const double *theta, const double *J, double *W, double *gram) {
    double A[2 * BALSI_N_DOF * (BALSI_N_THETA + 1)] = {0.0};
    balsi_momentum_equation(s, s + BALSI_N_DOF, s + 2 * BALSI_N_DOF, BALSI_CONSTANTS, A);
    flow_moment_flow(A, theta, J, W, gram);
}
"""


class ControllerC:
    """``law(q, qd, q_des, qd_des, qdd_des, theta, alpha, beta)`` → [τ, e], the levels, and
    ``flow(signals, theta, J)`` → (W, gram) for the parameters ``unknown`` (indices; default all)."""

    def __init__(self, model, tmp_path, unknown=None):
        if shutil.which("gcc") is None:
            pytest.skip("gcc is not installed")
        n, p = model.n_dof, model.n_params
        unknown = tuple(range(p)) if unknown is None else tuple(int(k) for k in unknown)
        self.n, self.p, self.pu = n, p, len(unknown)
        files = {**model_sources(model), **controller_equations(n, p), "law.c": _LAW, "flow.c": _FLOW}
        dims = {"M": n, "P": p, "PU": self.pu, "UNKNOWN": unknown,
                "KNOWN": tuple(k for k in range(p) if k not in unknown)}
        files["moment_flow.h"] = c_source(parse_all(MOMENT_FUNCTIONS, dims), "flow_")
        for name, text in files.items():
            (tmp_path / name).write_text(text)
        lib = tmp_path / "libcontroller.so"
        c_files = [str(tmp_path / f) for f in sorted(files) if f.endswith(".c")]
        subprocess.run(["gcc", *_FLAGS, *c_files, "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
        self.lib = ctypes.CDLL(str(lib))
        self.lib.ext_law.argtypes = [_ARRAY] * 9
        self.lib.ext_flow.argtypes = [_ARRAY] * 5
        for name in ("ext_tracking", "ext_backstepping", "ext_margin"):
            getattr(self.lib, name).argtypes = [_ARRAY] * 2
            getattr(self.lib, name).restype = ctypes.c_double
        self.lib.ext_reference.argtypes = [ctypes.c_int, ctypes.c_double] + [_ARRAY] * 5
        self.lib.ext_combination_error.argtypes = [_ARRAY] * 5
        self.lib.ext_combination_error.restype = ctypes.c_double

    @staticmethod
    def _f(x):
        return np.ascontiguousarray(x, dtype=np.float64)

    def law(self, q, qd, q_des, qd_des, qdd_des, theta, alpha, beta):
        y = np.zeros(3 * self.n)
        self.lib.ext_law(*(self._f(a) for a in (q, qd, q_des, qd_des, qdd_des, theta, alpha, beta)), y)
        return y

    def level(self, which, e, p):
        return getattr(self.lib, f"ext_{which}")(self._f(e), self._f(p))

    def reference(self, kind, t, *arrays):
        """y = [r, ṙ, r̈] of generator ``kind`` ("constant", "sinusoid", "minimum_jerk") at t.

        Its arguments as the statement's, after t: ``(q_des,)``, ``(amplitude, frequency, phase,
        offset)`` or ``(q_start, q_end, [duration], [t_start])``; y starts as NaN, so an entry
        the C leaves unwritten shows."""
        code = {"constant": 0, "sinusoid": 1, "minimum_jerk": 2}[kind]
        args = [self._f(a) for a in arrays] + [self._f([0.0])] * (4 - len(arrays))
        y = np.full(3 * self.n, np.nan)
        self.lib.ext_reference(code, float(t), *args, y)
        return y

    def flow(self, signals, theta, J):
        q = self.pu + 1
        W, gram = np.zeros(2 * self.n * q), np.zeros(q * (q + 1) // 2)
        self.lib.ext_flow(*(self._f(a) for a in (signals, theta, J)), W, gram)
        return W, gram

    def combination_error(self, Q, S, a, b, tol):
        """The moments' integration error along a, b (columns: the parameters, then the torque sources)."""
        return self.lib.ext_combination_error(*(self._f(x) for x in (Q, S, a, b, tol)))
