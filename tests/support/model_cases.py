"""Models and random states shared by the kernel tests of several layers."""

import numpy as np

from balsi.models import EulerLagrangeModel, TwoLinkArm

N_POINTS = 1000
RTOL = 1e-14


def close(actual, expected, rtol=RTOL):
    """Relative agreement, measured against the size of the expected values."""
    expected = np.asarray(expected, dtype=float)
    scale = max(float(np.abs(expected).max()), 1.0)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def random_states(rng, n_dof, n=N_POINTS):
    q = rng.uniform(-1.5 * np.pi, 1.5 * np.pi, (n, n_dof))
    qd = rng.normal(0.0, 2.0, (n, n_dof))
    tau = rng.normal(0.0, 20.0, (n, n_dof))
    return q, qd, tau


def random_arms(rng, count):
    """Physical parameter sets (so M is positive definite), both gravity signs."""
    arms = []
    for k in range(count):
        arms.append(
            TwoLinkArm(
                m1=rng.uniform(0.2, 3.0), l1=rng.uniform(0.3, 2.0), lc1=rng.uniform(0.0, 1.0),
                I1=rng.uniform(0.0, 0.5), me=rng.uniform(0.2, 3.0), lce=rng.uniform(0.0, 1.0),
                Ie=rng.uniform(0.01, 0.5), delta_e=rng.uniform(-np.pi, np.pi), g=rng.uniform(0.0, 12.0),
                gravity_sign=(-1, 1)[k % 2],
            )
        )
    return arms


class UserPendulum(EulerLagrangeModel):
    n_dof, parameter_names = 1, ("J", "mgl")

    def base_parameters(self):
        return np.array([0.5, 2.0])

    def _mass_matrix(self, q, th):
        return np.array([[th[0]]])

    def _coriolis_matrix(self, q, qd, th):
        return np.zeros((1, 1))

    def _gravity(self, q, th):
        return np.array([th[1] * np.sin(q[0])])

    def _momentum_regressor(self, q, qd):
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q, qd):
        return np.array([[0.0, -np.sin(q[0])]])
