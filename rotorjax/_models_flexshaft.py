"""Model registry entry of the flexible shaft (Section 5.3): presets, ADR, fixed gain, SPR outputs.

Presets (what each reading of the thesis means; docs/flexshaft_notes.md)
------------------------------------------------------------------------
``fe`` (default)
    Our FE modes of the thesis shaft (:func:`rotorjax.fem.thesis_shaft`, free-free,
    Euler-Bernoulli; flexible modes 95.70 and 233.89 rad/s) and the equations as
    printed: AMB forces on all modes (Eq. 5.66/5.94), amplifier time constant of
    Table 5.3 (2.53e-5 s), imbalance at Omega (Eq. 5.68/5.69), CG of Eq. 5.102.
``thesis_table``
    As ``fe`` with the flexible frequencies of Table 5.3 (39.6, 95.6 rad/s); the
    FE mode shapes and gyroscopic matrix are kept (the ANSYS shapes are not in
    the thesis).
``listing``
    What Flex_Damp.m/Model.m run: Table 5.3 frequencies (the listing's comment
    "39 / 96 rad/s"), AMB stiffness and current forces on the rigid-body modes
    only, amplifier pole ``kA/tau = 17777 1/s``, imbalance and phi_d evaluated at
    ``2 pi Omega`` (``cos(wd*2*pi*dt*k)`` with ``wd`` in rad/s), amplitude
    ``Omega^2 u``, and Flex_Damp.m's CG (``cx``, Eq. 5.102 with the signs of the
    y-position columns flipped).
``fe_listing``
    The listing's readings with our FE frequencies.

All presets: bearings at ANSYS nodes nb1 = 54, nb2 = 34, sensors np1 = 51,
np2 = 30 (Model.m), one imbalance at node 44 (the text and FixedGain1.m;
Flex_Damp.m uses 37), bias current 0.225 A (Model.m), air gap 1.25 mm
(the verdict's clearance), levitation feedback KF designed at the plant's speed
(Flex_Damp.m). The default initial state is Model.m's ``q(1) = 5e-4``,
``q(5) = -1e-4`` (modal coordinates of the rigid translation mode).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .controllers import ADR, StateFeedback, mirror_unstable_poles, place_poles
from .models import ModelSpec, Preset
from .plants.flexshaft import TAU_LISTING, TAU_TABLE, FlexShaftPlant, with_levitation

THESIS_NODES = {"nb1": "54", "nb2": "34", "np1": "51", "np2": "30"}
IMBALANCE_NODE = "44"
TABLE_5_3_FREQUENCIES = (0.0, 0.0, 39.6, 95.6)
ADR_ND = 71
"""phi_d terms of Flex_Damp.m (``nd = 71``)."""

# Preset structure: modal-data options (not plant parameters) and scalar overrides.
_STRUCTURE = {
    "fe": {"frequencies": None, "cg": "text"},
    "thesis_table": {"frequencies": TABLE_5_3_FREQUENCIES, "cg": "text"},
    "listing": {"frequencies": TABLE_5_3_FREQUENCIES, "cg": "listing"},
    "fe_listing": {"frequencies": None, "cg": "listing"},
}
_LISTING_VALUES = {"amb_flexible": 0.0, "tau": TAU_LISTING, "freq_factor": 2.0 * math.pi}
_TEXT_VALUES = {"amb_flexible": 1.0, "tau": TAU_TABLE, "freq_factor": 1.0}


@functools.lru_cache(maxsize=8)
def _base_plant(frequencies) -> FlexShaftPlant:
    """Modal data of the thesis shaft (cached: the FE analysis compiles once), KF not designed."""
    from .fem import thesis_shaft

    return FlexShaftPlant.from_rotor(
        thesis_shaft(),
        (THESIS_NODES["nb1"], THESIS_NODES["nb2"]),
        (THESIS_NODES["np1"], THESIS_NODES["np2"]),
        imbalances=((IMBALANCE_NODE, 0.0, 0.0),),
        n_modes=4,
        frequencies=frequencies,
        design=False,
    )


def _design_matrices(plant: FlexShaftPlant):
    """``a1`` (no internal damping) and ``ac`` (with), both without levitation, and ``b1``."""
    a1, b1 = plant.bare_matrices(zeta=0.0)
    ac, _ = plant.bare_matrices()
    return a1, ac, b1


@dataclass(frozen=True)
class FlexShaftModelSpec(ModelSpec):
    """ModelSpec of the flexible shaft: plants from presets, CG/CH from the plant (Eq. 5.102/5.103)."""

    def make_plant(self, preset=None, overrides=None) -> FlexShaftPlant:
        """Thesis-shaft plant of a preset with scalar overrides; ``KF`` designed at its speed.

        Parameters
        ----------
        preset : one of ``fe``, ``thesis_table``, ``listing``, ``fe_listing`` (default ``fe``).
        overrides : ``{name: value}`` of :attr:`FlexShaftPlant.PARAMETERS` (SI units).
        """
        preset = self.check_preset(preset)
        values = dict(self.presets[preset].overrides)
        for name, value in (overrides or {}).items():
            if name not in self.parameter_names():
                known = ", ".join(self.parameter_names())
                raise ValueError(f"unknown parameter {name!r} for model {self.name}; known: {known}")
            values[name] = value
        base = _base_plant(_STRUCTURE[preset]["frequencies"])
        for name, value in values.items():
            v = np.asarray(value, dtype=float)
            if v.ndim != 0:
                raise ValueError(f"flexshaft parameter {name} must be a scalar, got shape {v.shape}")
            if not np.isfinite(v):
                raise ValueError(f"flexshaft parameter {name} must be finite, got {float(v)!r}")
        fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
        fields.update({k: float(v) for k, v in values.items()})
        plant = FlexShaftPlant(**fields)  # runs __check_init__ on the new values
        return with_levitation(plant)

    def cg_reading(self, preset) -> str:
        """``"text"`` (Eq. 5.102) or ``"listing"`` (Flex_Damp.m ``cx``) for a preset."""
        return _STRUCTURE[self.check_preset(preset)]["cg"]

    def make_adr(self, preset, plant, dG=0.0, dH=0.0, t_on_G=0.0, t_on_H=0.0, nd=None):
        """ADR of Flex_Damp.m: ``CG`` of Eq. 5.102 (or the listing's ``cx``), ``CH`` of Eq. 5.103,
        ``nd = 71`` phi_d terms, weights ``dG`` (A/(pseudo-output)^2/s) and ``dH``, activation times (s)."""
        return ADR(
            CG=plant.CG(self.cg_reading(preset)),
            CH=plant.CH(),
            dG=jnp.asarray(dG, dtype=float),
            dH=jnp.asarray(dH, dtype=float),
            nd=self.adr_nd if nd is None else nd,
            t_on_G=float(t_on_G),
            t_on_H=float(t_on_H),
        )

    def make_fixed_gain(self, preset, design_plant):
        """FixedGain1.m: ``K = place(ac, b1, mirror(eig(a1)))`` on the design plant.

        ``a1`` and ``ac`` are the bare plant (no levitation) without and with the
        design plant's internal damping; current columns are kept (unlike Flex_Damp.m's KF).
        Use it on a plant with ``levitation = 0`` (the fixed gain replaces KF).
        """
        a1, ac, b1 = _design_matrices(design_plant)
        K = place_poles(ac, b1, mirror_unstable_poles(np.linalg.eigvals(a1)))
        return StateFeedback(K=jnp.asarray(K))

    def spr_outputs(self, preset, plant) -> dict:
        """``CG`` (Eq. 5.102 or the listing's), ``CG_ver`` (Flex_Damp20_ver.m: current columns
        ``zeta/400``) and ``CH`` (Eq. 5.103) of this plant."""
        reading = self.cg_reading(preset)
        return {
            "CG": np.asarray(plant.CG(reading)),
            "CG_ver": np.asarray(plant.CG("listing", current_weight=1.0 / 400.0)),
            "CH": np.asarray(plant.CH()),
        }



_DESCRIPTIONS = {
    "fe": "Our FE modes of the thesis shaft (flexible 95.70/233.89 rad/s); equations as printed: AMB forces on "
    "all modes (Eq. 5.66), tau = 2.53e-5 s (Table 5.3), imbalance and phi_d at Omega, CG of Eq. 5.102.",
    "thesis_table": "As fe with Table 5.3's flexible frequencies 39.6 and 95.6 rad/s (FE shapes kept).",
    "listing": "As Flex_Damp.m/Model.m run: Table 5.3 frequencies, AMB on rigid-body modes only, amplifier pole "
    "17777 1/s (tau = 5.63e-5 s), imbalance and phi_d at 2 pi Omega, CG as the listing's cx.",
    "fe_listing": "The listing's readings with our FE frequencies (95.70/233.89 rad/s).",
}

FLEXSHAFT = FlexShaftModelSpec(
    name="flexshaft",
    plant_cls=FlexShaftPlant,
    presets={
        "fe": Preset("fe", _DESCRIPTIONS["fe"], dict(_TEXT_VALUES)),
        "thesis_table": Preset("thesis_table", _DESCRIPTIONS["thesis_table"], dict(_TEXT_VALUES)),
        "listing": Preset("listing", _DESCRIPTIONS["listing"], dict(_LISTING_VALUES)),
        "fe_listing": Preset("fe_listing", _DESCRIPTIONS["fe_listing"], dict(_LISTING_VALUES)),
    },
    default_preset="fe",
    CG=np.zeros((4, 20)),  # placeholders: CG and CH depend on the plant (make_adr, spr_outputs)
    CH=np.zeros((4, 20)),
    adr_nd=ADR_ND,
    description="Flexible shaft (FE modes) with internal damping on two AMBs with amplifiers (Section 5.3)",
)


def thesis_plant(preset: str | None = None, **overrides) -> FlexShaftPlant:
    """Shorthand: ``FLEXSHAFT.make_plant(preset, overrides)``."""
    return FLEXSHAFT.make_plant(preset, overrides)


__all__ = ["FLEXSHAFT", "FlexShaftModelSpec", "thesis_plant"]
