"""The certainty-equivalence law, the Slotine–Li law and the trigger's V and a, stated once.

Plain Python in balsi's scalar subset (:mod:`balsi.core.equations`), generic in the number
of joints n: the Python path runs these functions interpreted, the compiled path under
numba (:mod:`balsi.control.kernels`), and the controller FMU compiles their C
(``balsi_control_equations.h``, written by :func:`balsi.fmi.model_c.controller_sources`).
The model enters only through the external ``mass_and_bias(q, qd, theta, c, M, b)`` each
backend binds to its own form of the model (:mod:`balsi.models.kernels`). With
e1 = q − q_des, e2 = q̇ − q̇_des and the gains K1 = I + βα, K2 = α + β:

    v = q̈_des − K1 e1 − K2 e2,        τ = M(q, θ̂) v + C(q, q̇, θ̂) q̇ + G(q, θ̂).

Sizes: functions that loop to ``len`` of an argument follow the arrays they are given;
``N`` (the joints) is a dimension the caller gives where it is named. Gains and matrices
are flat, row-major: ``K = [K1, K2]`` is n × 2n.

For example:

>>> from balsi.core.equations import interpreted
>>> K = [0.0] * 4
>>> interpreted([ce_gains], {"N": 1})["ce_gains"]([2.0], [3.0], K)
>>> K[:2]  # K1 = 1 + βα, K2 = α + β
[7.0, 5.0]
"""

# ruff: noqa: F821 - N and mass_and_bias are declared below, not defined: the backends bind them
from collections.abc import Callable

from ..core.equations import equation

__all__ = ["EXTERNALS", "LAW_FUNCTIONS", "LEVEL_FUNCTIONS", "SLOTINE_LI_FUNCTIONS", "tracking_errors", "ce_gains",
           "ce_command", "ce_output", "slotine_li_signals", "slotine_li_torque", "slotine_li_adaptation",
           "tracking_lyapunov", "backstepping_lyapunov", "quadratic_margin"]

#: The functions the law calls that the model provides (each backend binds its own form).
EXTERNALS = ("mass_and_bias",)
# The joints: a dimension the caller gives where a function names it (constants={"N": n}).
N: int
# The model's mass_and_bias(q, qd, theta, c, M, b): the external (declared, never defined here).
mass_and_bias: Callable[..., None]


@equation(inputs={"alpha": ("N * N",), "beta": ("N * N",)}, K=("2 * N * N",))
def ce_gains(alpha, beta, K):
    """K = [I + βα, α + β] (n × 2n, row-major) from α and β (n × n, row-major)."""
    for i in range(N):
        for j in range(N):
            s = 0.0
            for k in range(N):
                s += beta[i * N + k] * alpha[k * N + j]
            K[2 * N * i + j] = (1.0 if i == j else 0.0) + s
            K[2 * N * i + N + j] = alpha[i * N + j] + beta[i * N + j]


@equation(inputs={"q": ("N",)}, e=("2 * N",))
def tracking_errors(q, qd, q_des, qd_des, e):
    """The tracking errors e = [e1, e2] = [q − q_des, q̇ − q̇_des], which every law starts from."""
    n = len(q)
    for i in range(n):
        e[i] = q[i] - q_des[i]
        e[n + i] = qd[i] - qd_des[i]


@equation(inputs={"q": ("N",)}, e=("2 * N",), v=("N",))
def ce_command(q, qd, q_des, qd_des, qdd_des, K, e, v):
    """The errors e = [e1, e2] and the commanded acceleration v = q̈_des − K1 e1 − K2 e2."""
    n = len(q)
    tracking_errors(q, qd, q_des, qd_des, e)
    for i in range(n):
        acc = 0.0
        for j in range(2 * n):
            acc += K[2 * n * i + j] * e[j]
        v[i] = qdd_des[i] - acc


@equation(inputs={"q": ("N",)}, tau=("N",), e=("2 * N",), v=("N",), M=("N", "N"), b=("N",))
def ce_output(q, qd, q_des, qd_des, qdd_des, theta, c, K, tau, e, v, M, b):
    """τ = M(q, θ̂) v + C q̇ + G and the errors e (v, M and b: scratch); ``c``: the model's constants.

    M M⁻¹ of the paper's eq. (42) cancels, so the law needs no inverse of M(q, θ̂) and
    stays defined when a poor estimate makes it singular.
    """
    n = len(q)
    ce_command(q, qd, q_des, qd_des, qdd_des, K, e, v)
    mass_and_bias(q, qd, theta, c, M, b)  # the external: the model's
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * v[j]
        tau[i] = acc + b[i]


@equation(inputs={"e": ("2 * N",)})
def tracking_lyapunov(theta, e, w):
    """V = ½ (w_p |e1|² + w_v |e2|²), ``w = [w_p, w_v]`` (θ̂ unused)."""
    n = len(e) // 2
    s1 = 0.0
    s2 = 0.0
    for i in range(n):
        s1 += e[i] * e[i]
        s2 += e[n + i] * e[n + i]
    return 0.5 * (w[0] * s1 + w[1] * s2)


@equation(inputs={"e": ("2 * N",)})
def backstepping_lyapunov(theta, e, p):
    """V = ½ |e1|² + ½ |e2 + α e1|²: ``p = [0, α]`` for a scalar α, else ``[n, α (n × n)]``."""
    n = len(e) // 2
    total = 0.0
    for i in range(n):
        if p[0] == 0.0:
            ae = p[1] * e[i]
        else:
            ae = 0.0
            for j in range(n):
                ae += p[1 + i * n + j] * e[j]
        z = e[n + i] + ae
        total += e[i] * e[i] + z * z
    return 0.5 * total


@equation(inputs={"e": ("2 * N",)})
def quadratic_margin(e, p):
    """a = c |e|², ``p = [c]``."""
    s = 0.0
    for i in range(len(e)):
        s += e[i] * e[i]
    return p[0] * s


@equation(inputs={"q": ("N",)}, e=("2 * N",), s=("N",), v=("N",), a=("N",))
def slotine_li_signals(q, qd, q_des, qd_des, qdd_des, lam, e, s, v, a):
    """Slotine–Li: e = [e1, e2], s = e2 + Λ e1 and the reference v = q̇_des − Λ e1, a = q̈_des − Λ e2."""
    n = len(q)
    tracking_errors(q, qd, q_des, qd_des, e)
    for i in range(n):
        l1 = 0.0
        l2 = 0.0
        for j in range(n):
            l1 += lam[i * n + j] * e[j]
            l2 += lam[i * n + j] * e[n + j]
        v[i] = qd_des[i] - l1
        a[i] = qdd_des[i] - l2
        s[i] = e[n + i] + l1


@equation(inputs={"Y": ("N", "P")}, tau=("N",))
def slotine_li_torque(Y, s, theta_u, unknown, known, theta0, kd, tau):
    """Slotine–Li: τ = Y_u θ̂_u + Y_k θ_k − K_D s (``unknown``, ``known``: column indices as floats)."""
    n = len(s)
    for i in range(n):
        acc = 0.0
        for j in range(len(unknown)):
            acc += Y[i, int(unknown[j])] * theta_u[j]
        damp = 0.0
        for j in range(n):
            damp += kd[i * n + j] * s[j]
        t = acc - damp
        if len(known) > 0:
            part = 0.0
            for j in range(len(known)):
                k = int(known[j])
                part += Y[i, k] * theta0[k]
            t = t + part
        tau[i] = t


@equation(inputs={"Y": ("N", "P")}, w=("PU",), dx=("PU",))
def slotine_li_adaptation(Y, s, unknown, gamma, w, dx):
    """Slotine–Li: dθ̂_u/dt = −Γ Y_uᵀ s (w: scratch, Y_uᵀ s)."""
    pu = len(unknown)
    for j in range(pu):
        k = int(unknown[j])
        acc = 0.0
        for i in range(len(s)):
            acc += Y[i, k] * s[i]
        w[j] = acc
    for i in range(pu):
        acc = 0.0
        for j in range(pu):
            acc += gamma[i * pu + j] * w[j]
        dx[i] = -acc


#: The law's functions (with the external ``mass_and_bias``).
LAW_FUNCTIONS = (ce_gains, tracking_errors, ce_command, ce_output)
#: The Slotine–Li controller's functions (the model's regressor is called between them).
SLOTINE_LI_FUNCTIONS = (tracking_errors, slotine_li_signals, slotine_li_torque, slotine_li_adaptation)
#: The trigger's level and margin.
LEVEL_FUNCTIONS = (tracking_lyapunov, backstepping_lyapunov, quadratic_margin)
