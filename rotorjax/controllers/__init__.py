"""Controllers acting on a plant: ADR, fixed-gain state feedback, combinators."""

from ._base import AbstractController, NoControl, Parallel
from .adr import ADR, ADRState, phi_d
from .fixed_gain import StateFeedback, mirror_design, mirror_unstable_poles, place_poles

__all__ = [
    "ADR",
    "ADRState",
    "AbstractController",
    "NoControl",
    "Parallel",
    "StateFeedback",
    "mirror_design",
    "mirror_unstable_poles",
    "phi_d",
    "place_poles",
]
