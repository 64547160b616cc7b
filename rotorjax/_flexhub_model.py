"""Model registry entry of the flexible hub (Section 5.2): presets, observer-based ADR, SPR outputs.

Presets (plant parameters)
--------------------------
``thesis``: Table 5.2 in the sign convention of Eq. 5.6/5.7 and 5.45 (force
``Kx x + Ki ic`` per bearing, Kx = 5508.1 N/m, Kp = -1000 A/m, Kd = -5 A s/m),
imbalance force ``u Omega^2`` at Omega (Eq. 5.41). Onset of instability of the
PD loop: 91.387 rad/s.

``thesis_code``: the model as flexhub10.m runs it. The listing assigns ``Kd``
twice (first the AMB position stiffness 5508.1, then the PD gain 10), so the
bearing force ``-2 (Kd x + Kc i)`` uses position stiffness 10 N/m, with
``Kp = +1000``, ``Kd = +10``; in the Eq. 5.6 convention that is Kx = -10 N/m,
Kp = -1000 A/m, Kd = -10 A s/m. The imbalance ``w^2 imb cos(wd 2 pi t)`` is
added to the force of each bearing: force ``2 u Omega^2`` at ``2 pi Omega``
(phase pi from the bearings' sign). Onset: 74.590 rad/s.

ADR (both presets, as flexhub10.m)
----------------------------------
Command ``u`` (A) enters through Eq. 5.49 (``B = -2 Ki/mS``, coil current
``i = ic - u``). ``eyG = x_hat_R`` (Eq. 5.61), ``dGp/dt = -eyG eyG^T dG``
with the caption's dG in units of 1e6 (flexhub10.m: ``DG = 1500*1e6``);
``eyH = -xS'`` with ``dH`` as captioned: flexhub10.m's ``DH = -100`` with
``eyH = xSdot`` (Eq. 5.62) is the same law, and the sign is the one ADR theory
asks for (``CH B = +2 Ki/mS > 0`` with Eq. 5.49's B).

Observers (:data:`OBSERVERS`)
-----------------------------
``printed``: Eq. 5.53/5.54 (F = diag(-1000, -2000, -3000, -4000), L = I), fed
the ADR command (Eq. 5.57), z(0) = 0. ``printed_listing``: the same poles fed
the total coil current (flexhub10.m's ``TB*[i_cx; i_cy]``), z(0) = 0.
``conditioned``: poles (-100, -200, -300, -400), fed the ADR command, started
at the shaft (rim guessed at the shaft): [C; T] has condition ~1e6 instead of
~2e9. ``thesis`` uses ``printed``, ``thesis_code`` uses ``printed_listing``;
``*_conditioned`` presets use ``conditioned``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np

from .controllers import ADR
from .controllers.observer import ObservedADR, ReducedOrderObserver
from .models import ModelSpec, Preset
from .plants.flexhub import FlexHubPlant

DG_UNIT = 1.0e6
"""Caption/Table 5.2 dG is in units of 1e6 A/(m^3 s) (flexhub10.m: DG = 1500*1e6)."""

C_MEAS = FlexHubPlant.measured_output_matrix()
CG = np.zeros((2, 8))
CG[0, 2] = CG[1, 3] = 1.0  # Eq. 5.61: estimated rim position
CH = np.zeros((2, 8))
CH[0, 4] = CH[1, 5] = -1.0  # Eq. 5.62 with flexhub10.m's sign (DH = -100)
CX = np.array([[-1.0, 0, 1, 0, -1, 0, 1, 0], [0, -1, 0, 1, 0, -1, 0, 1]])  # flexhub11_ver.m, Eq. 5.63


@dataclass(frozen=True)
class ObserverOptions:
    """A named observer design.

    ``poles``: diagonal of F (1/s); ``L``: (4, 4) gain (None: identity);
    ``feed``: ``"adr"`` or ``"total"``; ``z0``: ``"zero"``, ``"shaft"`` or ``"true"``
    (see :class:`rotorjax.controllers.ObservedADR`).
    """

    poles: tuple
    feed: str = "adr"
    z0: str = "zero"
    L: np.ndarray | None = None
    harmonic: bool = False
    description: str = ""

    def observer(self) -> ReducedOrderObserver:
        r = len(self.poles)
        L = np.eye(r, 4) if self.L is None else np.asarray(self.L, dtype=float)
        C = np.concatenate([C_MEAS, np.zeros((4, 4))], axis=1) if self.harmonic else C_MEAS
        return ReducedOrderObserver(poles=np.asarray(self.poles, dtype=float), L=L, C=C)


OBSERVERS = {
    "printed": ObserverOptions((-1000.0, -2000.0, -3000.0, -4000.0), "adr", "zero",
                               description="Eq. 5.53/5.54, fed the ADR command (Eq. 5.57), z(0)=0"),
    "printed_listing": ObserverOptions((-1000.0, -2000.0, -3000.0, -4000.0), "total", "zero",
                                       description="flexhub10.m: Eq. 5.54 poles fed the total coil current, z(0)=0"),
    "conditioned": ObserverOptions((-100.0, -200.0, -300.0, -400.0), "adr", "shaft",
                                   description="poles 10x slower, fed the ADR command, started at the shaft"),
    "imbalance_aware": ObserverOptions((-100.0, -150.0, -200.0, -250.0, -300.0, -350.0, -400.0, -450.0), "adr",
                                       "shaft", L=np.vstack([np.eye(4), np.eye(4)]), harmonic=True,
                                       description="model augmented with a synchronous harmonic force on the shaft "
                                       "(8 poles -100..-450), fed the ADR command, started at the shaft"),
}

_CODE = {"Kx": -10.0, "Kp": -1000.0, "Kd": -10.0, "u_scale": 2.0, "freq_factor": 2.0 * math.pi, "phase": math.pi}


@dataclass(frozen=True)
class FlexHubSpec(ModelSpec):
    """:class:`ModelSpec` of the hub: observer-based ADR, listing units of dG, three SPR outputs."""

    preset_observer: dict = field(default_factory=dict)

    @property
    def has_observer(self) -> bool:
        return True

    def make_adr(self, preset, plant, dG=0.0, dH=0.0, t_on_G=0.0, t_on_H=0.0, nd=None, *,
                 observer: str | ObserverOptions | None = None, guard=None):
        """:class:`ObservedADR` with Eq. 5.59-5.62 on the observer's estimate.

        Parameters
        ----------
        preset : preset name (selects the default observer).
        plant : the :class:`FlexHubPlant`.
        dG : caption units (x 1e6 A/(m^3 s)); dH : caption units, A s/m per s.
        t_on_G, t_on_H : activation times, s (flexhub10.m: Hp from 1 s).
        observer : a name in :data:`OBSERVERS` or an :class:`ObserverOptions` (default: the preset's).
        guard : optional ADR guard (:class:`rotorjax.controllers.SigmaModification`, ...).
        """
        preset = self.check_preset(preset)
        opts = observer if observer is not None else self.preset_observer.get(preset, "printed")
        if isinstance(opts, str):
            if opts not in OBSERVERS:
                raise ValueError(f"unknown observer {opts!r}; known: {', '.join(OBSERVERS)}")
            opts = OBSERVERS[opts]
        adr = ADR(
            CG=jnp.asarray(self.CG),
            CH=jnp.asarray(self.CH),
            dG=jnp.asarray(dG, dtype=float) * DG_UNIT,
            dH=jnp.asarray(dH, dtype=float),
            nd=self.adr_nd if nd is None else nd,
            t_on_G=float(t_on_G),
            t_on_H=float(t_on_H),
            guard=guard,
        )
        return ObservedADR(adr=adr, observer=opts.observer(), feed=opts.feed, z0=opts.z0, harmonic=opts.harmonic)

    def adr_scale(self, name: str) -> float:
        """Caption dG is in units of 1e6 (:data:`DG_UNIT`); dH as stored."""
        return DG_UNIT if name == "dG" else 1.0

    def spr_outputs(self, preset, plant) -> dict:
        """``CG`` (estimated rim position), ``CH`` (shaft velocity, listing sign) and ``Cx``
        (flexhub11_ver.m, Eq. 5.63)."""
        return {"CG": CG.copy(), "CH": CH.copy(), "Cx": CX.copy()}



FLEXHUB = FlexHubSpec(
    name="flexhub",
    plant_cls=FlexHubPlant,
    presets={
        "thesis": Preset(
            "thesis",
            "Table 5.2 in the sign convention of Eq. 5.6/5.7 (Kx=5508.1, Kp=-1000, Kd=-5), imbalance force "
            "u Omega^2 at Omega (Eq. 5.41); observer of Eq. 5.53/5.54 fed the ADR command. Onset 91.4 rad/s.",
            {},
        ),
        "thesis_code": Preset(
            "thesis_code",
            "As flexhub10.m runs: Kd overwritten (position stiffness 10 N/m), PD 1000/10, imbalance 2 u Omega^2 "
            "at 2 pi Omega; observer fed the total coil current, z(0)=0. Onset 74.6 rad/s.",
            dict(_CODE),
        ),
        "thesis_conditioned": Preset(
            "thesis_conditioned", "thesis plant with the better-conditioned observer (poles -100..-400, "
            "fed the ADR command, started at the shaft).", {},
        ),
        "thesis_code_conditioned": Preset(
            "thesis_code_conditioned", "thesis_code plant with the better-conditioned observer.", dict(_CODE),
        ),
    },
    default_preset="thesis",
    CG=CG,
    CH=CH,
    adr_nd=3,
    description="rigid shaft and rim on a flexible hub, two PD-levitated AMBs, reduced-order observer (Section 5.2)",
    preset_observer={
        "thesis": "printed",
        "thesis_code": "printed_listing",
        "thesis_conditioned": "conditioned",
        "thesis_code_conditioned": "conditioned",
    },
)
