"""A model from any FE rotor: modal AMB plant, ADR on the plant's own outputs, your presets.

:func:`fe_rotor_model` turns a :class:`rotorjax.fem.Rotor` (built in Python or
loaded from TOML with :func:`rotorjax.fem.load_rotor`) with two AMBs, two
sensors and any number of imbalances into a :class:`rotorjax.ModelSpec` that
works wherever a built-in model does once registered
(:func:`rotorjax.register_model`): :func:`rotorjax.simulate`,
:func:`rotorjax.sweep`, the stability tools, :func:`rotorjax.tune` and, for a
model published under a ``rotorjax.models`` entry point, every CLI command.

The plant is :class:`rotorjax.FlexShaftPlant` (modal coordinates of the rotor's
lowest ``n_modes`` modes per plane, linearised AMBs with amplifiers, Eq.
5.76-5.93 of the flexible-shaft model) with its levitation feedback ``KF``
designed at the plant's speed; the ADR uses the plant's ``CG`` (Eq. 5.102) and
``CH`` (Eq. 5.103) and ``nd`` phi_d terms.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._spec import ModelSpec, Preset

if TYPE_CHECKING:
    from ..plants.flexshaft import FlexShaftPlant


@dataclass(frozen=True)
class FERotorSpec(ModelSpec):
    """:class:`ModelSpec` of an FE rotor on two AMBs (see :func:`fe_rotor_model`).

    ``base_plant`` holds the modal data (levitation not designed); presets and
    overrides set its scalar ``PARAMETERS`` (SI units)."""

    base_plant: FlexShaftPlant | None = None

    def __post_init__(self):
        from ..plants.flexshaft import FlexShaftPlant

        super().__post_init__()
        if not isinstance(self.base_plant, FlexShaftPlant):
            raise ValueError(f"model {self.name}: base_plant must be a FlexShaftPlant")

    def make_plant(self, preset=None, overrides=None) -> FlexShaftPlant:
        """The rotor's plant under ``preset`` with ``overrides`` (validated), ``KF`` designed at
        its speed (:func:`levitated_plant`)."""
        return levitated_plant(self.name, self.base_plant, self.preset_values(preset, overrides))

    def adr_outputs(self, preset, plant) -> tuple:
        """The plant's ``CG`` (Eq. 5.102) and ``CH`` (Eq. 5.103)."""
        return plant.CG(), plant.CH()

    def spr_outputs(self, preset, plant) -> dict:
        """``CG`` and ``CH`` of this plant."""
        return {"CG": np.asarray(plant.CG()), "CH": np.asarray(plant.CH())}


def levitated_plant(model: str, base: FlexShaftPlant, values: dict, design_omega: float | None = None) -> FlexShaftPlant:
    """``base`` (a :class:`rotorjax.FlexShaftPlant`, ``KF`` not designed) with ``values`` set
    (``{name: number}`` of its ``PARAMETERS``, SI units, or ``{name: str}`` of its ``OPTIONS``),
    ``KF`` designed at ``design_omega`` (rad/s; None: the plant's own speed;
    :func:`rotorjax.plants.flexshaft.with_levitation`), the plant then at its own speed.

    The one construction of the FE plants of :class:`FERotorSpec`, :class:`~rotorjax.models.SystemModel`
    and the thesis shaft's model. ValueError naming ``model`` for a value that is not a scalar; the
    plant checks the rest (its constraints: finite, positive, a limit that inf switches off).
    """
    from ..plants.flexshaft import FlexShaftPlant, with_levitation

    for name, value in values.items():
        if isinstance(value, str):  # a static option (FlexShaftPlant.OPTIONS), checked by preset_values
            continue
        v = np.asarray(value, dtype=float)
        if v.ndim != 0:
            raise ValueError(f"{model} parameter {name} must be a scalar, got shape {v.shape}")
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    fields.update({k: v if isinstance(v, str) else float(v) for k, v in values.items()})
    if design_omega is None or design_omega == fields["omega"]:
        return with_levitation(FlexShaftPlant(**fields))  # runs __check_init__ on the new values
    designed = with_levitation(FlexShaftPlant(**{**fields, "omega": float(design_omega)}))
    return dataclasses.replace(designed, omega=fields["omega"])


def fe_rotor_model(
    name: str,
    rotor,
    bearing_nodes,
    sensor_nodes,
    imbalances=(),
    n_modes: int = 4,
    presets: dict | None = None,
    default_preset: str | None = None,
    scenarios: tuple = (),
    adr_nd: int = 3,
    description: str = "",
) -> FERotorSpec:
    """A :class:`ModelSpec` for an FE rotor on two AMBs (register it with :func:`rotorjax.register_model`).

    Parameters
    ----------
    name : the model's name (an identifier).
    rotor : :class:`rotorjax.fem.Rotor`, isotropic (e.g. :func:`rotorjax.fem.load_rotor` of a TOML file).
    bearing_nodes, sensor_nodes : two node indices or names each (AMBs, position sensors).
    imbalances : ``(node, u [kg m], phase [rad])`` triples (default: none, a zero imbalance midway).
    n_modes : modes per plane kept in the modal model.
    presets : ``{name: Preset}`` of scalar parameter values (``FlexShaftPlant.PARAMETERS``, SI units);
        default one preset ``"default"`` with the plant's defaults.
    default_preset : one of ``presets`` (default: the first).
    scenarios : the model's :class:`rotorjax.scenarios.Scenario` entries (``model=name``).
    adr_nd : phi_d terms of the ADR (odd).
    description : one line for ``rotorjax params``.
    """
    from ..plants.flexshaft import FlexShaftPlant

    presets = dict(presets) if presets else {"default": Preset("default", "the plant's default parameters", {})}
    base = FlexShaftPlant.from_rotor(rotor, bearing_nodes, sensor_nodes, imbalances=imbalances,
                                     n_modes=n_modes, design=False)
    n = base.n_states
    return FERotorSpec(
        name=name,
        plant_cls=FlexShaftPlant,
        presets=presets,
        default_preset=default_preset or next(iter(presets)),
        CG=np.zeros((4, n)),  # the ADR's matrices come from the plant (make_adr)
        CH=np.zeros((4, n)),
        adr_nd=adr_nd,
        description=description or f"FE rotor {name!r} on two AMBs ({n_modes} modes per plane)",
        scenarios=tuple(scenarios),
        title_parameters=("omega", "u", "zeta"),
        base_plant=base,
    )
