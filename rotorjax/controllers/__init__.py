"""Controllers acting on a plant: ADR, fixed-gain state feedback, synchronous baselines, LQG, H-infinity, combinators."""

from ._base import AbstractController, NoControl, Parallel
from .adr import ADR, AbstractGuard, ADRState, Projection, SigmaModification, phi_d
from .observer import ObservedADR, ObservedADRState, ReducedOrderObserver, printed_observer
from ._synchronous import (AbstractSynchronousRejection, CurrentNotch, SynchronousState, UnbalanceCompensation,
                           UnbalanceForceRejection, make_baseline)
from ._hinf import HInf, hinf
from ._linear import AbstractLinearController
from ._lqg import LQG, lqg
from .fixed_gain import StateFeedback, min_energy_mirror_design, mirror_design, mirror_unstable_poles, place_poles

__all__ = [
    "ADR",
    "AbstractSynchronousRejection",
    "CurrentNotch",
    "SynchronousState",
    "UnbalanceCompensation",
    "UnbalanceForceRejection",
    "make_baseline",
    "LQG",
    "lqg",
    "HInf",
    "hinf",
    "AbstractLinearController",
    "AbstractGuard",
    "ObservedADR",
    "ObservedADRState",
    "Projection",
    "ReducedOrderObserver",
    "SigmaModification",
    "printed_observer",
    "ADRState",
    "AbstractController",
    "NoControl",
    "Parallel",
    "StateFeedback",
    "min_energy_mirror_design",
    "mirror_design",
    "mirror_unstable_poles",
    "phi_d",
    "place_poles",
]
