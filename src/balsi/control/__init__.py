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
]
