"""Model registry: names, presets and default controllers of each plant (used by the CLI).

A *preset* is a named set of plant parameter values that reproduces one
reading of the thesis. Each model documents its presets here; the README lists
them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np

from .controllers import ADR, StateFeedback, mirror_design
from .plants._base import AbstractPlant
from .plants.jeffcott import JeffcottPlant


@dataclass(frozen=True)
class Preset:
    """A named reading of the thesis: plant parameter overrides and what they mean."""

    name: str
    description: str
    overrides: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ModelSpec:
    """What the CLI needs to know about a model.

    ``CG``/``CH``: the thesis' ADR output matrices; ``adr_nd``: phi_d terms.
    """

    name: str
    plant_cls: type
    presets: dict
    default_preset: str
    CG: np.ndarray
    CH: np.ndarray
    adr_nd: int = 3
    description: str = ""

    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.plant_cls.PARAMETERS)

    def make_plant(self, preset: str | None = None, overrides: dict | None = None) -> AbstractPlant:
        """Plant of this model with a preset and ``{name: value}`` overrides (validated).

        Scalar values are converted to float; array values (modal data of FE
        plants) are passed through unchanged.
        """
        preset = self.check_preset(preset)
        values = dict(self.presets[preset].overrides)
        for name, value in (overrides or {}).items():
            if name not in self.parameter_names():
                known = ", ".join(self.parameter_names())
                raise ValueError(f"unknown parameter {name!r} for model {self.name}; known: {known}")
            values[name] = value
        return self.plant_cls(**{k: _scalar_or_array(v) for k, v in values.items()})

    def check_preset(self, preset: str | None) -> str:
        """``preset`` or the default one; ValueError naming the known presets if unknown."""
        preset = preset or self.default_preset
        if preset not in self.presets:
            raise ValueError(f"unknown preset {preset!r} for model {self.name}; known: {', '.join(self.presets)}")
        return preset

    def make_adr(self, preset, plant, dG=0.0, dH=0.0, t_on_G=0.0, t_on_H=0.0, nd: int | None = None):
        """The thesis' ADR for this model with weights ``dG``, ``dH`` (thesis units) and
        activation times (s). Models whose ADR needs more (an observer, preset-dependent
        gain scalings) override this method."""
        return ADR(
            CG=jnp.asarray(self.CG),
            CH=jnp.asarray(self.CH),
            dG=jnp.asarray(dG, dtype=float),
            dH=jnp.asarray(dH, dtype=float),
            nd=self.adr_nd if nd is None else nd,
            t_on_G=float(t_on_G),
            t_on_H=float(t_on_H),
        )

    def make_fixed_gain(self, preset, design_plant: AbstractPlant):
        """Fixed-gain baseline designed on ``design_plant`` by mirroring its unstable poles."""
        A, B = design_plant.linearise()
        return StateFeedback(K=jnp.asarray(mirror_design(np.asarray(A), np.asarray(B))))

    def make_controller(
        self, kind: str, preset, plant, *, dG=0.0, dH=0.0, t_on_G=0.0, t_on_H=0.0, design_plant=None, observer=None
    ):
        """Controller of kind ``"none"``, ``"adr"`` or ``"fixed"`` (fixed gain designed on
        ``design_plant``, default ``plant``, plus ADR with the given weights). ``observer``: the
        name of an observer variant for models whose ADR uses one (flexhub; None: the preset's)."""
        from .controllers import NoControl, Parallel

        if observer is not None and not self.has_observer:
            raise ValueError(f"observer: the {self.name} model's ADR has no observer (only flexhub's has)")
        if kind == "none":
            return NoControl()
        extra = {} if observer is None else {"observer": observer}
        adr = self.make_adr(preset, plant, dG, dH, t_on_G, t_on_H, **extra)
        if kind == "adr":
            return adr
        if kind == "fixed":
            fixed = self.make_fixed_gain(preset, plant if design_plant is None else design_plant)
            return Parallel((fixed, adr))
        raise ValueError(f"unknown controller {kind!r}; known: none, adr, fixed")

    @property
    def has_observer(self) -> bool:
        """Whether :meth:`make_adr` takes an ``observer`` variant (the hub's observer-based ADR)."""
        return False

    def adr_scale(self, name: str) -> float:
        """Factor from the thesis/CLI units of ADR setting ``name`` (``dG``, ``dH``) to the
        value stored on the controller (what :func:`rotorjax.set_params` sets). 1 by default."""
        return 1.0

    def spr_outputs(self, preset, plant) -> dict:
        """The output matrices whose ASPR conditions ``rotorjax spr`` checks: ``{name: C}``."""
        return {"CG": np.asarray(self.CG), "CH": np.asarray(self.CH)}

    def default_x0(self, plant):
        """Default plant initial state (see :func:`rotorjax.simulate.default_initial_state`)."""
        from .simulate import default_initial_state

        return default_initial_state(plant)


def _scalar_or_array(v):
    if np.ndim(v) == 0 and not hasattr(v, "aval"):
        return float(v)
    return v


_C_JEFF = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])

JEFFCOTT = ModelSpec(
    name="jeffcott",
    plant_cls=JeffcottPlant,
    presets={
        "thesis": Preset(
            "thesis",
            "Equations of Section 5.1 as printed: imbalance force m Omega^2 u at the rotor speed Omega "
            "(Eq. 5.5) and phi_d at Omega (Eq. 5.19); Kx, Ki of the listings (Table 5.2 values).",
            {},
        ),
        "thesis_code": Preset(
            "thesis_code",
            "As jeff1.m/jeff_fixed.m run it: imbalance and phi_d evaluated as cos(wd*2*pi*t) with wd = Omega "
            "in rad/s, i.e. at 2 pi Omega, with amplitude Omega^2 u.",
            {"freq_factor": 2.0 * math.pi},
        ),
    },
    default_preset="thesis",
    CG=_C_JEFF,  # Eq. 5.15
    CH=_C_JEFF,  # Eq. 5.18
    adr_nd=3,
    description="Jeffcott rotor with internal damping on PD-levitated AMBs (Section 5.1)",
)

MODELS = {"jeffcott": JEFFCOTT}

from ._flexhub_model import FLEXHUB  # noqa: E402  (needs ModelSpec above)

MODELS["flexhub"] = FLEXHUB

from ._models_flexshaft import FLEXSHAFT  # noqa: E402  (needs ModelSpec above)

MODELS["flexshaft"] = FLEXSHAFT


def get_model(name: str) -> ModelSpec:
    """The registered model called ``name`` (ValueError naming the known ones otherwise)."""
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; known: {', '.join(MODELS)}")
    return MODELS[name]
