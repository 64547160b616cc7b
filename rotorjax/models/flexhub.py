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

Scenarios
---------
Flexible-hub scenarios, Figures 6.8-6.20 (Section 5.2; flexhub10.m, flexhub_fixed.m).

Settings common to all: mS = 0.238 kg, mR = 0.567 kg, kH = 2000 N/m,
cH = 4.84 N s/m, t_end = 5 s, initial shaft displacement (1.5, -1.0) mm with
the rim at rest at the origin (flexhub10.m). dG is in the caption's units
(x 1e6, flexhub10.m's ``DG = 1500*1e6``); Hp is active from 1 s wherever dH > 0
(flexhub10.m: ``if(t1>1)``; the text says so for Figures 6.14/6.15). The
verdict counts the rim's displacement as well as the shaft's against the
2 mm clearance (the thesis plots both on the +-2 mm axis).

Where the thesis is ambiguous:

- Fig. 6.19/6.20 ("increased cH"): flexhub_fixed.m designs the fixed gain at
  cH = 4.84 and runs the plant with cH = 10; we do the same.
- Each scenario's ``disagreements`` gives, per preset whose verdict differs
  from the thesis', our verdict, the cause with its numbers and a check of
  that cause (:mod:`rotorjax.models._causes`: exact linear trajectory,
  eigenvalues, cond[C; T], the observer's closed-form steady imbalance error)
  that the tests and ``rotorjax reproduce`` evaluate on our run; they are
  measured, never tuned away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..plants import _flexhub_table
from ._causes import GapBeforeControl, IllConditionedObserver, ImbalanceBiasedObserver, OnsetMovedByParameters, Subcritical
from ._readings import ReadingAxis, ReadingChange, ReadingSet, clearance_axis, frequency_axis
from ._scenario import Disagreement, Intervention, OnsetDisagreement, OnsetScenario, Scenario
from ._spec import ModelSpec, Preset

if TYPE_CHECKING:
    from ..controllers.observer import ReducedOrderObserver

DG_UNIT = 1.0e6
"""Caption/Table 5.2 dG is in units of 1e6 A/(m^3 s) (flexhub10.m: DG = 1500*1e6)."""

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
        from ..controllers.observer import ReducedOrderObserver
        from ..plants.flexhub import FlexHubPlant

        r = len(self.poles)
        L = np.eye(r, 4) if self.L is None else np.asarray(self.L, dtype=float)
        C_meas = FlexHubPlant.measured_output_matrix()
        C = np.concatenate([C_meas, np.zeros((4, 4))], axis=1) if self.harmonic else C_meas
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

    def fixed_gain_design(self, A, B):
        """flexhub_fixed.m's baseline: the design model's unstable poles mirrored, placed with
        the unique minimum-energy gain (:func:`rotorjax.controllers.min_energy_mirror_design`).

        flexhub_fixed.m uses MATLAB's ``place`` (KNV). With the hub's two inputs many gains place
        a pole set, and the design model has near-axis poles (under ``thesis`` no unstable one at
        all), so KNV's gain follows the rounding of the linear algebra: its largest entry is 20.2
        or 14.1 on two BLAS kernels of one CPU. The minimum-energy gain is
        unique; under ``thesis`` it is zero (nothing to mirror).
        """
        from ..controllers import min_energy_mirror_design

        return min_energy_mirror_design(A, B)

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
        import jax.numpy as jnp

        from ..controllers.observer import ObservedADR

        preset = self.check_preset(preset)
        opts = observer if observer is not None else self.preset_observer.get(preset, "printed")
        if isinstance(opts, str):
            if opts not in OBSERVERS:
                raise ValueError(f"unknown observer {opts!r}; known: {', '.join(OBSERVERS)}")
            opts = OBSERVERS[opts]
        adr = super().make_adr(preset, plant, jnp.asarray(dG, dtype=float) * DG_UNIT, dH, t_on_G, t_on_H, nd,
                               guard=guard)
        return ObservedADR(adr=adr, observer=opts.observer(), feed=opts.feed, z0=opts.z0, harmonic=opts.harmonic)

    def adr_outputs(self, preset, plant) -> tuple:
        """``CG``, ``CH`` as stored: the laws read the observer's estimate (:meth:`make_adr`), not
        the plant's states, so no columns are added for a plant with more states."""
        return np.asarray(self.CG), np.asarray(self.CH)

    def adr_scale(self, name: str) -> float:
        """Caption dG is in units of 1e6 (:data:`DG_UNIT`); dH as stored."""
        return DG_UNIT if name == "dG" else 1.0

    def spr_outputs(self, preset, plant) -> dict:
        """``CG`` (estimated rim position), ``CH`` (shaft velocity, listing sign) and ``Cx``
        (flexhub11_ver.m, Eq. 5.63)."""
        return {"CG": CG.copy(), "CH": CH.copy(), "Cx": CX.copy()}



_F = "flexhub"
_U = 0.005
_ILL = IllConditionedObserver(bound=1e8, early=1e-3)
_PRESET_OBSERVER = {
    "thesis": "printed",
    "thesis_code": "printed_listing",
    "thesis_conditioned": "conditioned",
    "thesis_code_conditioned": "conditioned",
}
"""The observer each preset's ADR uses (:data:`OBSERVERS`)."""


def _observer_change(preset: str, **changes) -> Intervention:
    """The preset's observer with the fields ``changes`` of :class:`ObserverOptions` replaced
    (``poles``, ``z0``, ``feed``), as an :class:`Intervention`."""
    from dataclasses import replace

    base = _PRESET_OBSERVER[preset]
    said = ", ".join(f"{k} = {v}" for k, v in changes.items())
    return Intervention(observer=replace(OBSERVERS[base], **changes, description=f"{base} with {said}"),
                        observer_changes=changes)


_COND = OBSERVERS["conditioned"]
LISTING_FREQUENCY = Intervention(params={"freq_factor": _CODE["freq_factor"]})
"""flexhub10.m's reading of the imbalance frequency (2 pi Omega), nothing else changed."""
LISTING_BEARINGS = Intervention(params={"Kx": _CODE["Kx"], "Kd": _CODE["Kd"]})
"""flexhub10.m's bearing constants (position stiffness 10 N/m, PD derivative gain 10)."""


def _printed_obs(cond: str, err: str, dG: float, extra: str, intervention: Intervention,
                 alone: tuple = ()) -> Disagreement:
    """The printed observer's ``[C; T]`` (condition ``cond``) turns z(0) = 0 into a first
    estimate off by ``err`` m; Gp with ``dG`` (caption units) then reaches the gap at once.
    ``intervention``: the change that brings the thesis' verdict back; ``alone``: its parts."""
    return Disagreement(
        "unstable",
        f"the printed observer (F = diag(-1000..-4000), L = I, z(0) = 0) has cond[C; T] = {cond} (scipy Sylvester "
        f"solve, numpy cond; above 1e8): its first estimate of the rim is off by {err} m, and Gp with "
        f"dG = {dG:g}e6 drives the rotor into the air gap within 1 ms. " + extra,
        _ILL,
        stated={"measured": cond, "first_estimate_error_m": err},
        intervention=intervention, alone=alone,
    )


_CONDITIONING_NEEDS = {"thesis": ("z0",), "thesis_code": ("feed", "z0")}
"""Per preset, the smallest set of the conditioned observer's changes that gives the thesis'
verdict in 6.10 and 6.11 (found by running each single change and each pair; the report reruns
the set and each single change)."""


def _conditioning(preset: str) -> tuple:
    """``(intervention, alone)`` of the ill-conditioned observer (6.10, 6.11): the preset's
    observer with the conditioned observer's values of :data:`_CONDITIONING_NEEDS` (poles
    -100..-400, z(0) started at the shaft, fed the ADR command); every single change the
    conditioned observer makes against the preset's is run on its own as well."""
    fields = {"poles": _COND.poles, "z0": _COND.z0, "feed": _COND.feed}
    base = OBSERVERS[_PRESET_OBSERVER[preset]]
    differ = [k for k in ("poles", "z0", "feed") if getattr(base, k) != fields[k]]
    needs = _CONDITIONING_NEEDS[preset]
    singles = [k for k in differ if (k,) != needs]
    return (_observer_change(preset, **{k: fields[k] for k in needs}),
            tuple(_observer_change(preset, **{k: fields[k]}) for k in singles))


_CONDITIONING_TEXT = {
    "thesis": "Started at the shaft (z0 = shaft) instead of z(0) = 0, the same observer gives the thesis' verdict; "
              "the conditioned observer's poles (-100..-400, cond ~1e6) alone are run as well",
    "thesis_code": "Fed the ADR command (not the total coil current) and started at the shaft, the same observer "
                   "gives the thesis' verdict; each of the conditioned observer's changes alone (poles -100..-400, "
                   "z0, feed) is run as well",
}
_AWARE = Intervention(observer="imbalance_aware", controller={"t_on_G": 0.2})
"""An observer that models the synchronous force, with Gp started at 0.2 s once it has converged."""
_AWARE_ALONE = (Intervention(observer="imbalance_aware"), Intervention(controller={"t_on_G": 0.2}))
_AWARE_THESIS = Intervention(params={"freq_factor": _CODE["freq_factor"]}, observer="imbalance_aware",
                             controller={"t_on_G": 0.2})
_AWARE_THESIS_ALONE = (LISTING_FREQUENCY, Intervention(params={"freq_factor": _CODE["freq_factor"]},
                                                       observer="imbalance_aware"))
_AWARE_TEXT = ("An observer that models the synchronous force (imbalance_aware) with Gp started at 0.2 s, after "
               "it has converged, is the change that gives the thesis' verdict")
_AWARE_THESIS_TEXT = ("Under Table 5.2's reading the forced response at Omega alone exceeds the gap, so the change "
                      "needs the listings' imbalance frequency 2 pi Omega as well as the imbalance-aware observer with "
                      "Gp from 0.2 s")


def _imb_obs(err: str, true: str, alone: str | None = None, thesis_plant: bool = False) -> Disagreement:
    """The conditioned observer's model has no imbalance force: its rim estimate is biased by
    ``err`` mm (closed-form steady state) against a true rim motion of ``true`` mm; ``alone``:
    when the imbalance alone would reach the gap (s, exact linear loop), if it would soon.
    ``thesis_plant``: Table 5.2's plant, whose forced response at Omega exceeds the gap."""
    extra = "" if alone is None else (f"; the imbalance alone would reach the gap only at t = {alone} s "
                                      "(exact linear loop without ADR, as in fig6.13)")
    return Disagreement(
        "unstable",
        f"the observer's model has no imbalance force, so it reads that force as hub force: in the closed-form "
        f"steady state the estimated rim position (eyG) is off by {err} mm against a true rim motion of "
        f"{true} mm; Gp adapts on that bias and the rotor reaches the air gap within a few ms, long before Hp "
        f"starts at 1 s{extra}. " + (_AWARE_THESIS_TEXT if thesis_plant else _AWARE_TEXT),
        ImbalanceBiasedObserver(),
        stated={"measured": err, "reference": true, **({} if alone is None else {"linear_gap_time_s": alone})},
        intervention=_AWARE_THESIS if thesis_plant else _AWARE,
        alone=_AWARE_THESIS_ALONE if thesis_plant else _AWARE_ALONE,
    )


def _thesis_imb(force: float, t: str, amp: str, how: str) -> Disagreement:
    """Under ``thesis`` the imbalance force ``force`` N at Omega reaches the gap at ``t`` s
    (exact linear loop without ADR; forced amplitude ``amp`` mm). Intervention: flexhub10.m's
    imbalance frequency 2 pi Omega."""
    return Disagreement(
        "unstable",
        f"u Omega^2 = {force:.1f} N at Omega (Eq. 5.41) drives the rotor near resonance into the 2 mm gap at "
        f"t = {t} s (exact trajectory of the loop without ADR; forced amplitude {amp} mm){how}. With "
        f"flexhub10.m's imbalance frequency 2 pi Omega (freq_factor = 2 pi), far above resonance, the run gives "
        f"the thesis' verdict",
        GapBeforeControl(),
        stated={"measured": t, "forced_amplitude_mm": amp},
        intervention=LISTING_FREQUENCY,
    )


def _subcritical() -> Disagreement:
    return Disagreement(
        "stable", "Table 5.2 in the Eq. 5.6 convention puts the onset at 91.39 rad/s (Fig. 5.5 analysis), so "
        "80 rad/s is subcritical: max Re = -0.66 1/s (numpy eigenvalues of the PD loop). flexhub10.m's position "
        "stiffness alone (Kx = -10 N/m; onset 67.5 rad/s) gives the thesis' verdict; its PD derivative gain alone "
        "(Kd = -10; onset 97.3 rad/s) is run as well",
        Subcritical(onset_search=(0.0, 200.0)), stated={"measured": "-0.66", "onset_rad_s": "91.39"},
        intervention=Intervention(params={"Kx": _CODE["Kx"]}), alone=(Intervention(params={"Kd": _CODE["Kd"]}),))


def _printed(preset: str, cond: str, err: str, dG: float, imbalance: bool = False) -> Disagreement:
    """:func:`_printed_obs` with the preset's intervention: the conditioned observer's changes
    (6.10, 6.11), or, with imbalance (6.16, 6.17), the imbalance-aware observer with Gp from
    0.2 s (and under ``thesis`` the listings' imbalance frequency)."""
    if not imbalance:
        iv, alone = _conditioning(preset)
        return _printed_obs(cond, err, dG, _CONDITIONING_TEXT[preset], iv, alone)
    if preset == "thesis":
        return _printed_obs(cond, err, dG, "With a conditioned observer the unmodelled imbalance still biases the "
                            "rim estimate (the *_conditioned presets). " + _AWARE_THESIS_TEXT, _AWARE_THESIS,
                            _AWARE_THESIS_ALONE)
    return _printed_obs(cond, err, dG, "With a conditioned observer the unmodelled imbalance still biases the rim "
                        "estimate (the *_conditioned presets). " + _AWARE_TEXT, _AWARE, _AWARE_ALONE)


SCENARIOS = (
    Scenario(
        "fig6.8", _F, "Omega=60 rad/s, u=0, dG=0, dH=0: subcritical, the response is stable.",
        "stable", params={"omega": 60.0, "u": 0.0},
    ),
    Scenario(
        "fig6.9", _F, "Omega=80 rad/s, u=0, dG=0, dH=0: supercritical, internal damping drives the response "
        "unstable (onset near 70 rad/s, Fig. 5.5).",
        "unstable", params={"omega": 80.0, "u": 0.0},
        disagreements={"thesis": _subcritical()},
    ),
    Scenario(
        "fig6.10", _F, "Omega=80 rad/s, u=0, dG=500, dH=0: Gp with the observer's rim estimate stabilises it, slowly.",
        "stable", params={"omega": 80.0, "u": 0.0}, controller="adr", dG=500.0,
        disagreements={"thesis": _printed("thesis", "2.9e9", "2.7", 500),
                       "thesis_code": _printed("thesis_code", "2.1e9", "1.98", 500)},
    ),
    Scenario(
        "fig6.11", _F, "Omega=80 rad/s, u=0, dG=1500, dH=0: stable, faster than with dG=500.",
        "stable", params={"omega": 80.0, "u": 0.0}, controller="adr", dG=1500.0,
        disagreements={"thesis": _printed("thesis", "2.9e9", "2.7", 1500),
                       "thesis_code": _printed("thesis_code", "2.1e9", "1.98", 1500)},
    ),
    Scenario(
        "fig6.12", _F, "Omega=70 rad/s, u=0.005, dG=0, dH=0: subcritical; a persistent synchronous vibration.",
        "stable", params={"omega": 70.0, "u": _U}, claim="sync_persistent",
        disagreements={"thesis": _thesis_imb(_U * 70.0**2, "0.047", "3.37", "")},
    ),
    Scenario(
        "fig6.13", _F, "Omega=80 rad/s, u=0.005, dG=0, dH=0: unstable (internal damping) with imbalance.",
        "unstable", params={"omega": 80.0, "u": _U},
    ),
    Scenario(
        "fig6.14", _F, "Omega=70 rad/s, u=0.005, dG=0, dH=100 (ADR on at 1 s): Hp cancels the synchronous disturbance.",
        "stable", params={"omega": 70.0, "u": _U}, controller="adr", dH=100.0, t_on_H=1.0, claim="sync_reduced",
        disagreements={"thesis": _thesis_imb(_U * 70.0**2, "0.047", "3.37", ", before Hp starts at 1 s")},
    ),
    Scenario(
        "fig6.15", _F, "Omega=80 rad/s, u=0.005, dG=0, dH=100 (on at 1 s): the synchronous part is rejected but "
        "internal damping still drives the response unstable.",
        "unstable", params={"omega": 80.0, "u": _U}, controller="adr", dH=100.0, t_on_H=1.0,
    ),
    Scenario(
        "fig6.16", _F, "Omega=80 rad/s, u=0.005, dG=1500, dH=100: stable; Gp stabilises, Hp rejects the imbalance.",
        "stable", params={"omega": 80.0, "u": _U}, controller="adr", dG=1500.0, dH=100.0, t_on_H=1.0,
        disagreements={
            "thesis": _printed("thesis", "2.9e9", "2.7", 1500, imbalance=True),
            "thesis_code": _printed("thesis_code", "2.1e9", "1.98", 1500, imbalance=True),
            "thesis_conditioned": _imb_obs("16.1", "2.38", alone="0.009", thesis_plant=True),
            "thesis_code_conditioned": _imb_obs("20.7", "0.011"),
        },
    ),
    Scenario(
        "fig6.17", _F, "Omega=120 rad/s, u=0.005, dG=1500, dH=100: stable well above the critical speed with the "
        "same gains.",
        "stable", params={"omega": 120.0, "u": _U}, controller="adr", dG=1500.0, dH=100.0, t_on_H=1.0,
        disagreements={
            "thesis": _printed("thesis", "2.8e9", "2.26", 1500, imbalance=True),
            "thesis_code": _printed("thesis_code", "2.0e9", "1.70", 1500, imbalance=True),
            "thesis_conditioned": Disagreement(
                "unstable", "u Omega^2 = 72 N at Omega = 120 rad/s (Eq. 5.41) drives the rotor into the 2 mm gap at "
                "t = 0.0026 s (exact trajectory of the loop without ADR; forced amplitude 4.31 mm): Gp, on from "
                "t = 0, changes little before that (our run touches down at the same time within a sample) and Hp "
                "starts at 1 s. " + _AWARE_THESIS_TEXT,
                GapBeforeControl(), stated={"measured": "0.0026", "forced_amplitude_mm": "4.31"},
                intervention=_AWARE_THESIS, alone=_AWARE_THESIS_ALONE),
            "thesis_code_conditioned": _imb_obs("35.2", "0.0081"),
        },
    ),
    Scenario(
        "fig6.18", _F, "Fixed gain (flexhub_fixed.m), Omega=80 rad/s, u=0, at the design point: stable.",
        "stable", params={"omega": 80.0, "u": 0.0}, controller="fixed",
    ),
    Scenario(
        "fig6.19", _F, "Fixed gain, Omega=80 rad/s, u=0, increased cH (design at cH=4.84, run at cH=10): unstable.",
        "unstable", params={"omega": 80.0, "u": 0.0, "cH": 10.0}, controller="fixed", design={"cH": 4.84},
        notes="flexhub_fixed.m designs at cH = 4.84 and runs at cH = 10.",
    ),
    Scenario(
        "fig6.20", _F, "Fixed gain, Omega=80 rad/s, u=0.005, increased cH: unstable.",
        "unstable", params={"omega": 80.0, "u": _U, "cH": 10.0}, controller="fixed", design={"cH": 4.84},
        notes="flexhub_fixed.m designs at cH = 4.84 and runs at cH = 10.",
    ),
)


def _with_conditioned(s: Scenario) -> Scenario:
    """The ``*_conditioned`` presets change only the observer (poles -100..-400, started at
    the shaft). Where their verdict still differs from the thesis because of the plant
    (6.9, 6.12, 6.14 under thesis: measured by ``rotorjax reproduce``, all 13 scenarios under
    all four presets), they inherit the base preset's entry, whose check does not involve the
    observer; the entries of 6.16 and 6.17 under the conditioned presets are their own."""
    from dataclasses import replace

    same = {"fig6.9": ("thesis",), "fig6.12": ("thesis",), "fig6.14": ("thesis",)}.get(s.name, ())
    extra = {f"{p}_conditioned": s.disagreements[p] for p in same if f"{p}_conditioned" not in s.disagreements}
    return replace(s, disagreements={**s.disagreements, **extra}) if extra else s


SCENARIOS = tuple(_with_conditioned(s) for s in SCENARIOS)

ONSET_SCENARIOS = (
    OnsetScenario(
        "fig5.5", _F,
        "Fig. 5.5: the PD-levitated hub becomes unstable near 70 rad/s (70 rad/s is subcritical in "
        "Fig. 6.12/6.14, 80 rad/s supercritical in Fig. 6.9/6.13).",
        "onset near 70 rad/s",
        bracket=(70.0, 80.0),  # the thesis' own subcritical (Fig. 6.12) and supercritical (Fig. 6.9) speeds
        speeds=(0.0, 200.0, 401),
        report_speeds=(60.0, 70.0, 80.0, 120.0),
        title="Fig. 5.5 ({preset}): max real part of the hub's PD loop",
        disagreements={p: OnsetDisagreement(
            "outside bracket",
            "Table 5.2 in the sign convention of Eq. 5.6/5.7 (Kx = 5508.1 N/m, Kd = -5) puts the first onset "
            "at 91.387 rad/s; the same loop with flexhub10.m's bearing constants (Kx = -10 N/m, Kd = -10) "
            "has its onset at 74.590 rad/s, inside the thesis' 70-80 rad/s bracket; either constant alone does not "
            "suffice (Kx alone: 67.5 rad/s, Kd alone: 97.3 rad/s; both rerun)",
            OnsetMovedByParameters((("Kx", _CODE["Kx"]), ("Kd", _CODE["Kd"])), (70.0, 80.0)),
            {"reference": "91.387", "measured": "74.590"},
            intervention=LISTING_BEARINGS,
            alone=(Intervention(params={"Kx": _CODE["Kx"]}), Intervention(params={"Kd": _CODE["Kd"]})),
        ) for p in ("thesis", "thesis_conditioned")},
    ),
)
"""Figure 5.5: onset of instability of the PD loop over speed (a preset agrees when its first
onset lies in [70, 80] rad/s, the bracket of the thesis' own scenarios)."""


SOURCE_DISCREPANCIES = (
    ("hub Kd", "flexhub10.m assigns Kd twice (position stiffness 10 N/m, PD 1000/10): onset 74.6 rad/s; "
     "Table 5.2 in the Eq. 5.6 convention: onset 91.4 rad/s", "thesis = Table 5.2, thesis_code = listing"),
    ("hub dG, dH units", "flexhub10.m: DG = 1500e6, DH = -100; captions: 1500, 100",
     "caption units, dG x 1e6, dH with the sign ADR theory asks for"),
    ("hub observer", "Eq. 5.53/5.54 poles -1000..-4000 with L = I: cond[C; T] ~ 2e9; flexhub10.m feeds it the "
     "total current", "printed observer in thesis / thesis_code; the *_conditioned presets use poles -100..-400"),
)
"""(topic, what the thesis' text and listings say, what rotorjax does) for the hub."""


def _preset_value(s, preset, name: str) -> float:
    return float(FLEXHUB.preset_values(preset, s.params).get(name, dict(
        (p.name, p.default) for p in _flexhub_table.PARAMETERS)[name]))


def _imbalance_unit_axis() -> ReadingAxis:
    """The captions' u = 0.005 in kg m (Eq. 5.41 has no mass; every preset) against an
    eccentricity of the shaft, on which Eq. 5.41's force acts (Eq. 5.5 multiplies by m): the
    plant's u = mS x 0.005 kg m."""

    def current(s, preset):
        return "kg m" if s.params.get("u", 0.0) > 0.0 else None

    def apply(s, preset, value):
        return ReadingChange(params={"u": s.params["u"] * _preset_value(s, preset, "mS")})

    return ReadingAxis("imbalance_unit", ("kg m", "eccentricity"),
                       ("Eq. 5.41: force u Omega^2, no mass; flexhub10.m adds w^2 imb to the force",
                        "Eq. 5.5 multiplies the eccentricity by the mass (here the shaft's mS)"),
                       current=current, apply=apply)


def _bearing_axis() -> ReadingAxis:
    """The AMB constants: Table 5.2 in the Eq. 5.6/5.7 convention (Kx = 5508.1 N/m, Kd = -5) or
    flexhub10.m's twice-assigned Kd (position stiffness 10 N/m, PD derivative gain 10)."""

    def current(s, preset):
        return "flexhub10.m" if _preset_value(s, preset, "Kx") == _CODE["Kx"] else "Table 5.2"

    def apply(s, preset, value):
        if value == "flexhub10.m":
            return ReadingChange(params={"Kx": _CODE["Kx"], "Kd": _CODE["Kd"]})
        table = {p.name: p.default for p in _flexhub_table.PARAMETERS}
        return ReadingChange(params={"Kx": table["Kx"], "Kd": table["Kd"]})

    return ReadingAxis("bearing_constants", ("Table 5.2", "flexhub10.m"),
                       ("Table 5.2 and Eq. 5.6/5.7: Kx = 5508.1 N/m, Kp = -1000, Kd = -5",
                        "flexhub10.m assigns Kd twice: position stiffness 10 N/m, Kd = 10"),
                       current=current, apply=apply)


def _observer_axis(name: str, field_name: str, values: tuple, sources: tuple) -> ReadingAxis:
    """A field of the ADR's observer (:class:`ObserverOptions`); bears on ADR scenarios."""

    def current(s, preset):
        if s.controller != "adr":
            return None
        return getattr(OBSERVERS[_PRESET_OBSERVER[preset]], field_name)

    def apply(s, preset, value):
        return ReadingChange(observer={field_name: value})

    return ReadingAxis(name, values, sources, current=current, apply=apply)


def _reading_observer(preset: str, fields: dict) -> ObserverOptions:
    """The preset's observer with ``fields`` of :class:`ObserverOptions` replaced."""
    from dataclasses import replace

    base = _PRESET_OBSERVER[preset]
    said = ", ".join(f"{k} = {v}" for k, v in fields.items())
    return replace(OBSERVERS[base], **fields, description=f"{base} with {said}")


READINGS = ReadingSet(
    axes=(
        _imbalance_unit_axis(),
        frequency_axis(lambda s, p: _preset_value(s, p, "freq_factor")),
        clearance_axis(),
        _bearing_axis(),
        _observer_axis("observer_start", "z0", ("zero", "shaft"),
                       ("flexhub10.m starts the observer at z = 0",
                        "a start consistent with the measured shaft (rim guessed at the shaft)")),
        _observer_axis("observer_feed", "feed", ("adr", "total"),
                       ("Eq. 5.57: the observer is fed the ADR command",
                        "flexhub10.m feeds it the total coil current, PD part included")),
    ),
    observer=_reading_observer,
    max_product=12,
    note="the full product of the axes where a row has at most 12 readings (rows with neither imbalance nor "
         "ADR: clearance x bearing_constants), else each axis alone, the others at the preset's reading (24 "
         "readings for ADR without imbalance, 96 with). Not run: flexhub10.m's 2 u Omega^2 (u_scale) and phase pi "
         "(the thesis_code preset's), the observer poles",
)
"""The hub's reading axes (``rotorjax reproduce --readings``)."""


FLEXHUB = FlexHubSpec(
    name="flexhub",
    plant_cls="rotorjax.plants.flexhub:FlexHubPlant",
    parameters=_flexhub_table.PARAMETERS,
    displacement_labels=_flexhub_table.DISPLACEMENT_LABELS,
    options=_flexhub_table.OPTIONS,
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
    scenarios=SCENARIOS,
    onset_scenarios=ONSET_SCENARIOS,
    source_discrepancies=SOURCE_DISCREPANCIES,
    tune_scenario="fig6.16",
    title_parameters=("omega", "u", "cH"),
    preset_observer=dict(_PRESET_OBSERVER),
    readings=READINGS,
)
