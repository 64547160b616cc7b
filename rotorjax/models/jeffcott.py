"""The Jeffcott rotor model (Section 5.1): presets, ADR output matrices, scenarios (Figures 6.1-6.7).

The plant is :class:`rotorjax.JeffcottPlant` (Eq. 5.3-5.11). ADR (Eq. 5.15-5.19):
``eyG = eyH = x + x'`` per axis (``CG = CH = [I, I]``), phi_d with 3 terms.

Scenarios
---------
Jeffcott-rotor scenarios, Figures 6.1-6.7 (Omega = 50 rad/s, ci = 60 N s/m, m = 10 kg).

Choices where the thesis is ambiguous:

- Fig. 6.4: jeff1.m updates Hp only for t > 1 s (``if(t1>1)``); we use
  ``t_on_H = 1`` as the listing does.
- Imbalance unit: the plant's ``u`` is in kg m (force Omega^2 u). The captions' and
  listings' ``u = 0.005`` is an eccentricity (jeff1.m adds ``w^2 imb`` to the acceleration,
  Eq. 5.5 multiplies by m), so every preset reads it as ``u = m x 0.005 = 0.05`` kg m at the
  disk's m = 10 kg: Table 5.1's own "u 0.05 kgm". The scenarios carry that value
  (:data:`CAPTION_U`, :func:`caption_imbalance`).
- Imbalance size: under the ``thesis`` preset (force Omega^2 u at Omega) u = 0.05 kg m
  is a 5 mm eccentricity, larger than the 2 mm air gap; starting from the default
  initial state the imbalance pushes the rotor into the gap within about 0.02 s,
  before any adaptation acts. Figures 6.4 and 6.7 therefore do not reproduce under
  ``thesis``; they do under ``thesis_code`` (forcing at 2 pi Omega, far above
  resonance, where the same u gives about 0.13 mm).
- Fig. 6.6 ("increased ci"): jeff_fixed.m designs K at ci = 60 and then runs the
  plant with ``ci = 10``. We follow the listing (ci = 10). Our eigen-analysis of
  the mirrored design: unstable for ci = 10 (max real part +3.7 1/s) and for
  ci = 200 (+1.5 1/s), stable for ci = 120, so the caption's "increased" would
  need more than twice the design value.
"""

from __future__ import annotations

import math

import numpy as np

from ..plants import _jeffcott_table
from ._causes import GapBeforeControl
from ._readings import ReadingAxis, ReadingChange, ReadingSet, clearance_axis, frequency_axis
from ._scenario import Disagreement, Intervention, Scenario
from ._spec import ModelSpec, Preset

_BASE = {"omega": 50.0, "ci": 60.0}
_M = 10.0  # disk mass, kg (Table 5.1; the plant's default)
CAPTION_U = 0.005
"""The captions' (and jeff1.m's ``imb``) imbalance of Figures 6.2, 6.4 and 6.7: an eccentricity, m."""


def caption_imbalance(e: float, m: float = _M) -> float:
    """The plant's ``u`` (kg m) of a caption's or listing's imbalance ``e``: the listings add
    ``w^2 e`` to the acceleration, so ``e`` is an eccentricity (m) and ``u = m e`` (m in kg)."""
    return m * e


_U = caption_imbalance(CAPTION_U)  # 0.05 kg m, Table 5.1's value


LISTING_FREQUENCY = Intervention(params={"freq_factor": 2.0 * math.pi})
"""The listings' reading of the imbalance frequency (2 pi Omega, the ``thesis_code`` preset's
only change): far above the rotor's resonance, the forced amplitude falls below the gap."""


def _gap(t: str, amp: str, how: str) -> Disagreement:
    """Under ``thesis`` the imbalance at Omega reaches the 2 mm gap at ``t`` s (exact linear
    loop), ``amp`` mm the closed-form forced amplitude; ``how``: why control does not prevent it.
    Intervention: the listings' imbalance frequency 2 pi Omega."""
    return Disagreement(
        "unstable",
        f"u = 0.05 kg m (a 5 mm eccentricity) at Omega drives the rotor into the 2 mm gap at t = {t} s (exact trajectory of "
        f"the loop without ADR; its forced amplitude is {amp} mm), {how}. With the listings' imbalance "
        f"frequency 2 pi Omega (freq_factor = 2 pi), far above resonance, the forced amplitude is about 0.13 mm "
        f"and the run gives the thesis' verdict",
        GapBeforeControl(),
        stated={"measured": t, "forced_amplitude_mm": amp},
        intervention=LISTING_FREQUENCY,
    )

SCENARIOS = (
    Scenario(
        "fig6.1", "jeffcott",
        "Omega=50 rad/s, u=0, dG=0, dH=0: the uncontrolled response grows unstable at supercritical speed "
        "with internal damping.",
        "unstable", params={**_BASE, "u": 0.0},
    ),
    Scenario(
        "fig6.2", "jeffcott",
        "Omega=50 rad/s, u=0.005, dG=0, dH=0: internal damping and imbalance drive the system unstable even faster.",
        "unstable", params={**_BASE, "u": _U},
    ),
    Scenario(
        "fig6.3", "jeffcott",
        "Omega=50 rad/s, u=0, dG=5000, dH=0: the stabilising part of ADR (Gp) drives the response stable.",
        "stable", params={**_BASE, "u": 0.0}, controller="adr", dG=5000.0,
    ),
    Scenario(
        "fig6.4", "jeffcott",
        "Omega=50 rad/s, u=0.005, dG=5000, dH=500: stable; Gp deals with the instability and Hp reduces the "
        "synchronous vibration.",
        "stable", params={**_BASE, "u": _U}, controller="adr", dG=5000.0, dH=500.0, t_on_H=1.0,
        claim="sync_reduced", notes="Hp active from t = 1 s as in jeff1.m.",
        disagreements={"thesis": _gap("0.0165", "6.35", "before Gp (on from t = 0) changes the motion: "
                                      "our run touches down at the same time")},
    ),
    Scenario(
        "fig6.5", "jeffcott",
        "Fixed gain, Omega=50 rad/s, u=0, at the design point: stable.",
        "stable", params={**_BASE, "u": 0.0}, controller="fixed",
    ),
    Scenario(
        "fig6.6", "jeffcott",
        "Fixed gain, changed (caption: increased) ci, Omega=50 rad/s, u=0: the fixed gain cannot stabilise it.",
        "unstable", params={**_BASE, "u": 0.0, "ci": 10.0}, controller="fixed", design={**_BASE},
        notes="Run at ci = 10 as jeff_fixed.m does (design at ci = 60).",
    ),
    Scenario(
        "fig6.7", "jeffcott",
        "Fixed gain, Omega=50 rad/s, u=0.005: the synchronous vibration is not suppressed.",
        "stable", params={**_BASE, "u": _U}, controller="fixed", claim="sync_persistent",
        disagreements={"thesis": _gap("0.0163", "6.43", "with the fixed gain, which has no adaptation")},
        notes="The thesis shows a persistent (bounded) synchronous response; verdict 'stable' with the claim "
        "that the synchronous amplitude stays at least half of the forced response.",
    ),
)

SOURCE_DISCREPANCIES = (
    ("Kx, Ki", "Eq. 3.6/3.9 carry a factor 4; the listings (and Table 5.2) use mu0 Ag N^2 ib^2/d^3 = 5508.1 N/m "
     "and 11.02 N/A", "listings' values in every preset"),
    ("Ag", "Table 5.2: 3.28e-4 m^2; listings: 3.22e-4", "3.22e-4 (gives Table 5.2's own Kx)"),
    ("imbalance frequency", "Eq. 5.5/5.19/5.41: Omega; listings: cos(wd 2 pi t) with wd = Omega in rad/s, "
     "i.e. 2 pi Omega", "Omega in thesis / fe / thesis_table; 2 pi Omega in thesis_code / listing / fe_listing"),
    ("imbalance size", "Table 5.1: u = 0.05 kg m; captions and listings: 0.005, 0.001 as an eccentricity",
     "u in kg m; the Jeffcott captions' 0.005 read as the listings' eccentricity, u = m x 0.005 = 0.05 kg m "
     "(Table 5.1's value); at Omega they give millimetre responses beyond the air gap (rows marked 'gap')"),
    ("sampled data", "listings: ode45 per 1/5000 s sample, control held, Euler adaptation, finite-difference "
     "velocities", "one continuous augmented ODE (design card)"),
)
"""(topic, what the thesis' text and listings say, what rotorjax does) for every model of the
thesis: SEED_NOTES.md and the README's "Where the thesis disagrees" table, summarised."""

def _imbalance_unit_axis() -> ReadingAxis:
    """The captions' u = 0.005 as an eccentricity (every preset: u = m x 0.005 kg m, jeff1.m's
    ``w^2 imb`` acceleration and Eq. 5.5's m) against kg m (Table 5.1 prints "u 0.05 kgm" and
    jeff1.m's comment says "static imbalance [kgm]": the plant's u = 0.005 kg m)."""

    def current(s, preset):
        return "eccentricity" if s.params.get("u", 0.0) > 0.0 else None

    def apply(s, preset, value):
        return ReadingChange(params={"u": s.params["u"] / _M})

    return ReadingAxis("imbalance_unit", ("eccentricity", "kg m"),
                       ("Eq. 5.5 multiplies by m; jeff1.m adds w^2 imb to the acceleration",
                        "Table 5.1 prints u 0.05 kgm; jeff1.m's comment says static imbalance [kgm]"),
                       current=current, apply=apply)


def _freq_factor(s, preset) -> float:
    return float(JEFFCOTT.preset_values(preset, s.params).get("freq_factor", 1.0))


READINGS = ReadingSet(
    axes=(_imbalance_unit_axis(), frequency_axis(_freq_factor), clearance_axis()),
    max_product=12,
    note="imbalance_unit x frequency x clearance, the full product (at most 12 readings a row)",
)
"""The Jeffcott rotor's reading axes (``rotorjax reproduce --readings``)."""

_C_JEFF = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])

JEFFCOTT = ModelSpec(
    name="jeffcott",
    plant_cls="rotorjax.plants.jeffcott:JeffcottPlant",
    parameters=_jeffcott_table.PARAMETERS,
    displacement_labels=_jeffcott_table.DISPLACEMENT_LABELS,
    options=_jeffcott_table.OPTIONS,
    presets={
        "thesis": Preset(
            "thesis",
            "Equations of Section 5.1 as printed: imbalance force Omega^2 u (u in kg m; Eq. 5.5's m Omega^2 "
            "times its eccentricity u / m) at the rotor speed Omega and phi_d at Omega (Eq. 5.19); Kx, Ki of the "
            "listings (Table 5.2 values). The captions' u = 0.005 is read as the listings' eccentricity: "
            "u = m x 0.005 = 0.05 kg m (Table 5.1's value).",
            {},
        ),
        "thesis_code": Preset(
            "thesis_code",
            "As jeff1.m/jeff_fixed.m run it: imbalance and phi_d evaluated as cos(wd*2*pi*t) with wd = Omega "
            "in rad/s, i.e. at 2 pi Omega, with the acceleration w^2 imb, imb the eccentricity u / m (u in kg m). "
            "The captions' u = 0.005 is jeff1.m's imb: u = m x 0.005 = 0.05 kg m.",
            {"freq_factor": 2.0 * math.pi},
        ),
    },
    default_preset="thesis",
    CG=_C_JEFF,  # Eq. 5.15
    CH=_C_JEFF,  # Eq. 5.18
    adr_nd=3,
    description="Jeffcott rotor with internal damping on PD-levitated AMBs (Section 5.1)",
    scenarios=SCENARIOS,
    source_discrepancies=SOURCE_DISCREPANCIES,
    tune_scenario="fig6.4",
    title_parameters=("omega", "u", "ci"),
    readings=READINGS,
)
