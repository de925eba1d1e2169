"""Control: the certainty-equivalence controller, reference generators and the trigger's V and a."""

from .certainty_equivalence import CertaintyEquivalenceController, estimate_names
from .lyapunov import BacksteppingLyapunov, QuadraticMargin, TrackingLyapunov
from .references import (
    ConstantReference,
    MinimumJerkReference,
    Reference,
    SinusoidalReference,
    TrajectoryReference,
)
from .slotine_li import SlotineLiController, inverse_dynamics_regressor

__all__ = [
    "CertaintyEquivalenceController",
    "estimate_names",
    "TrackingLyapunov",
    "BacksteppingLyapunov",
    "QuadraticMargin",
    "Reference",
    "ConstantReference",
    "SinusoidalReference",
    "MinimumJerkReference",
    "TrajectoryReference",
    "SlotineLiController",
    "inverse_dynamics_regressor",
]
