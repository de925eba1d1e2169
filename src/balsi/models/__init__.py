"""Models: Euler–Lagrange plants and their momentum-form regressors.

:class:`RigidBodyModel` (any URDF robot) needs pinocchio: ``pip install balsi[robots]``.
"""

from . import robots
from .euler_lagrange import EulerLagrangeModel, signal_names
from .rigid_body import Payload, RigidBodyModel
from .two_link import TwoLinkArm

__all__ = ["EulerLagrangeModel", "TwoLinkArm", "RigidBodyModel", "Payload", "robots", "signal_names"]
