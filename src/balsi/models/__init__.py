"""Models: Euler–Lagrange plants and their momentum-form regressors."""

from .euler_lagrange import EulerLagrangeModel, signal_names
from .pendulum import Pendulum
from .two_link import TwoLinkArm

__all__ = ["EulerLagrangeModel", "TwoLinkArm", "Pendulum", "signal_names"]
