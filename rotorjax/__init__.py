"""rotorjax: rotors on active magnetic bearings with Adaptive Disturbance Rejection, in JAX.

Float64 is switched on at import (see :mod:`rotorjax._config`). The public names below are
imported on first use (:mod:`rotorjax._lazy`): ``import rotorjax`` imports no JAX.
"""

import importlib
import sys
import types

from . import _config  # noqa: F401  (float64 on; imports no JAX)
from ._lazy import attach

_EXPORTS = {
    # submodule: the public names it gives the package namespace
    "amb": ("MU0", "AMBCoil", "amb_force", "linear_force", "linearise"),
    "analysis": ("OnsetResult", "SPRReport", "closed_loop_matrices", "eigenvalues", "max_real_part", "onset_speeds",
                 "spr_check", "transmission_zeros"),
    "campbell": ("CAMPBELL_CASES", "closed_loop_campbell", "frozen_gain_feedback"),
    "floquet": ("floquet_exponents", "floquet_growth_rate", "floquet_multipliers", "monodromy_matrices"),
    "controllers": ("ADR", "ADRState", "AbstractController", "AbstractGuard", "NoControl", "ObservedADR", "Parallel",
                    "Projection", "ReducedOrderObserver", "SigmaModification", "StateFeedback",
                    "min_energy_mirror_design", "mirror_design", "mirror_unstable_poles", "phi_d", "place_poles",
                    "AbstractSynchronousRejection", "CurrentNotch", "UnbalanceCompensation", "UnbalanceForceRejection",
                    "LQG", "lqg", "HInf", "hinf", "AbstractLinearController"),
    "loop": ("ClosedLoop",),
    "metrics": ("AMPLITUDE_FLOOR", "GROWTH_TOL", "Metrics", "SteadySettling", "compute_metrics", "smooth_growth_rate",
                "steady_state_settling", "synchronous_amplitude"),
    "models": ("MODELS", "ModelSpec", "Preset", "RotorSystem", "Scenario", "fe_rotor_model", "get_model",
               "load_system", "model_names", "register_model", "save_system", "unregister_model"),
    "params": ("get_param", "parameter_names", "set_params"),
    "plants": ("AbstractPlant", "AbstractSpeedProfile", "FlexHubPlant", "FlexShaftPlant", "JeffcottPlant", "ParamSpec",
               "RunUp", "SpeedRamp", "SpeedTable"),
    "simulate": ("SimulationResult", "SolverSettings", "default_initial_state", "simulate"),
    "_solution": ("AbstractIntegrator", "Solution"),
    "etd": ("ETDRK4", "ETDResult"),
    "sampled": ("Sampled",),
    "interop": ("to_statespace",),
    "sweep": ("grid_points", "run_points", "sweep"),
    "tuning": ("sensitivity", "tune"),
    "plants._retainer": ("Retainer",),
    "plants._harmonic": ("HarmonicForce",),
    "plants._capabilities": ("CAPABILITIES", "HasCoils", "HasImbalance", "HasLevitationCommand", "HasRetainerStations",
                             "HasLevitationLoop", "HasNegativeStiffness", "HasSpeedProfile", "HasStateGuess", "HasTouchdownBearing", "capabilities"),
    "touchdown": ("TouchdownReport", "touchdown_from_solution", "touchdown_report"),
    "response": ("UnbalanceResponse", "critical_speeds", "unbalance_response"),
    "margins": ("SensitivityMargins", "sensitivity_margins"),
    "identification": ("IdentificationResult", "Records", "identify", "load_records"),
}
__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS, submodules=("scenarios", "reproduce", "tuning"))


class _Package(types.ModuleType):
    """The package's module type. Importing a submodule sets the package attribute of its name
    to the submodule; ``rotorjax.simulate`` and ``rotorjax.sweep`` are functions, and these
    properties keep them so, whatever imported the submodule first."""


def _function_of_its_submodule(name: str) -> property:
    assigned = {}  # what a user (or a test's monkeypatch) assigned

    def get(module):
        if name in assigned:
            return assigned[name]
        return getattr(importlib.import_module(f"{__name__}.{name}"), name)

    def set_(module, value):
        if not isinstance(value, types.ModuleType):  # the import system attaching the submodule: ignored
            assigned[name] = value

    return property(get, set_, doc=f"rotorjax.{name}.{name}")


for _name in ("simulate", "sweep"):
    setattr(_Package, _name, _function_of_its_submodule(_name))
sys.modules[__name__].__class__ = _Package

__version__ = "0.1.0"
