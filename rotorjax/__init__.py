"""rotorjax: rotors on active magnetic bearings with Adaptive Disturbance Rejection, in JAX.

Float64 is switched on at import (see :mod:`rotorjax._config`).
"""

from . import _config  # noqa: F401  (float64 on)
from . import scenarios
from .amb import MU0, AMBCoil, amb_force, linear_force, linearise
from .analysis import (
    OnsetResult,
    SPRReport,
    closed_loop_matrices,
    eigenvalues,
    max_real_part,
    onset_speeds,
    spr_check,
    transmission_zeros,
)
from .controllers import (
    ADR,
    ADRState,
    AbstractController,
    AbstractGuard,
    NoControl,
    ObservedADR,
    Parallel,
    Projection,
    ReducedOrderObserver,
    SigmaModification,
    StateFeedback,
    mirror_design,
    mirror_unstable_poles,
    phi_d,
    place_poles,
)
from .loop import ClosedLoop
from .metrics import (AMPLITUDE_FLOOR, GROWTH_TOL, Metrics, SteadySettling, compute_metrics, smooth_growth_rate,
                      steady_state_settling)
from .models import MODELS, ModelSpec, Preset, Scenario, fe_rotor_model, get_model, model_names, register_model, unregister_model
from .params import get_param, parameter_names, set_params
from .plants import AbstractPlant, FlexHubPlant, FlexShaftPlant, JeffcottPlant, ParamSpec
from .simulate import SimulationResult, SolverSettings, default_initial_state, simulate
from ._solution import AbstractIntegrator, Solution
from .etd import ETDRK4, ETDResult
from .sampled import Sampled
from .interop import to_statespace
from .sweep import grid_points, run_points, sweep
from . import reproduce, tuning  # noqa: E402  (submodules: rotorjax.tuning.tune, rotorjax.reproduce.reproduce)
from .tuning import sensitivity, tune

__version__ = "0.1.0"
