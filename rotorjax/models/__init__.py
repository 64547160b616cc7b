"""Models: one module per model (plant class, presets, controller factories, scenarios).

- :mod:`rotorjax.models.jeffcott`: the Jeffcott rotor of Section 5.1.
- :mod:`rotorjax.models.flexhub`: the rigid shaft with a rim on a flexible hub of Section 5.2.
- :mod:`rotorjax.models.flexshaft`: the flexible shaft on FE modes of Section 5.3.
- :mod:`rotorjax.models.fe_rotor`: :func:`fe_rotor_model`, a model from any FE rotor on two AMBs.
- :func:`load_system`: your own rotor system (rotor, AMBs, sensors, imbalances, damping,
  levitation, ADR, run) from one TOML file, :func:`save_system` to write one.

Users add their own with :func:`register_model` or a ``rotorjax.models`` entry
point (see :mod:`rotorjax.models._registry`).
"""

from types import MappingProxyType

from ._registry import (
    ENTRY_POINT_GROUP,
    _MODELS,
    all_scenarios,
    get_model,
    model_names,
    register_model,
    unregister_model,
)
from ._causes import (
    AdaptationTooSlow,
    CauseCheck,
    Check,
    GapBeforeControl,
    IllConditionedObserver,
    ImbalanceBiasedObserver,
    OnsetMovedByParameters,
    Subcritical,
)
from ._scenario import Disagreement, Intervention, OnsetDisagreement, OnsetScenario, Scenario
from ._spec import ModelSpec, Preset
from .flexhub import FLEXHUB
from .fe_rotor import FERotorSpec, fe_rotor_model
from ._system import RotorSystem, SystemModel, load_system, save_system, system_from_dict, system_to_toml
from .flexshaft import FLEXSHAFT
from .jeffcott import JEFFCOTT

for _spec in (JEFFCOTT, FLEXHUB, FLEXSHAFT):
    register_model(_spec)

MODELS = MappingProxyType(_MODELS)
"""Read-only view ``{name: ModelSpec}`` of the registered models (plugins appear after
their first lookup; :func:`model_names` loads them)."""

__all__ = [
    "AdaptationTooSlow",
    "CauseCheck",
    "Check",
    "Disagreement",
    "Intervention",
    "GapBeforeControl",
    "IllConditionedObserver",
    "ImbalanceBiasedObserver",
    "OnsetDisagreement",
    "OnsetMovedByParameters",
    "OnsetScenario",
    "Subcritical",
    "ENTRY_POINT_GROUP",
    "FLEXHUB",
    "FERotorSpec",
    "FLEXSHAFT",
    "JEFFCOTT",
    "MODELS",
    "ModelSpec",
    "Preset",
    "RotorSystem",
    "Scenario",
    "SystemModel",
    "all_scenarios",
    "fe_rotor_model",
    "get_model",
    "load_system",
    "model_names",
    "register_model",
    "save_system",
    "system_from_dict",
    "system_to_toml",
    "unregister_model",
]
