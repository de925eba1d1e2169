"""Cases: ready-to-run scenarios, the paper's two-link study first."""

from .case import Case
from .paper import PAPER_SEED_THETA_HAT0, paper, paper_theta_hat0

__all__ = ["Case", "paper", "paper_theta_hat0", "PAPER_SEED_THETA_HAT0"]
