"""Models: Euler–Lagrange plants and their momentum-form regressors.

:class:`RigidBodyModel` (any URDF robot) needs pinocchio: ``pip install balsi[robots]``;
:mod:`balsi.models.robots` finds the URDF files of ready-made robots.
"""

from .described import DescribedModel
from .euler_lagrange import EulerLagrangeModel, signal_names
from .noise import BandLimitedNoise, noisy_plant
from .pendulum import Pendulum
from .rigid_body import Payload, RigidBodyModel
from .two_link import TwoLinkArm

__all__ = [
    "EulerLagrangeModel", "DescribedModel", "TwoLinkArm", "Pendulum", "RigidBodyModel", "Payload", "BandLimitedNoise",
    "noisy_plant", "signal_names",
]
