"""Flexible-hub scenarios, Figures 6.8-6.20 (Section 5.2; flexhub10.m, flexhub_fixed.m).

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
- Each scenario's ``disagreements`` states, with numbers, why a preset's
  verdict differs from the thesis'; they are measured, never tuned away
  (``examples/flexhub_scenarios.py`` regenerates the numbers).
"""

from ._base import Scenario

_F = "flexhub"
_U = 0.005

_PRINTED_OBS = (
    "the printed observer (F = diag(-1000..-4000), L = I, z(0) = 0) has cond[C; T] ~ 2.9e9 (thesis) / "
    "2.1e9 (thesis_code): its first rim estimate is off by metres (1.98 m under thesis_code), and Gp with "
    "dG = {dG:g}e6 drives the rotor into the air gap within 2e-4 s. The conditioned observer (poles -100..-400, "
    "started at the shaft) is stable here under both presets"
)
_IMB_OBS = (
    "with the preset's printed observer Gp reaches the air gap within 1e-4 s (rim estimate of metres from z(0) = 0); "
    "with the conditioned observer the unmodelled imbalance force is read as hub force, the rim estimate is "
    "off by ~14 mm against a true rim motion below 0.6 mm (forced part 0.011 mm; thesis_code, 80 rad/s), "
    "and the gap is reached at ~4 ms. Only an observer that models the synchronous force, with Gp bounded or started after the observer "
    "has converged, gives a stable run (thesis_code; docs/flexhub_notes.md)"
)
_THESIS_IMB = "u Omega^2 = {f:.1f} N at Omega (Eq. 5.41) drives the rotor near resonance into the 2 mm gap at t = {t} s"

SCENARIOS = (
    Scenario(
        "fig6.8", _F, "Omega=60 rad/s, u=0, dG=0, dH=0: subcritical, the response is stable.",
        "stable", params={"omega": 60.0, "u": 0.0},
    ),
    Scenario(
        "fig6.9", _F, "Omega=80 rad/s, u=0, dG=0, dH=0: supercritical, internal damping drives the response "
        "unstable (onset near 70 rad/s, Fig. 5.5).",
        "unstable", params={"omega": 80.0, "u": 0.0},
        disagreements={"thesis": "Table 5.2 in the Eq. 5.6 convention puts the onset at 91.39 rad/s (Fig. 5.5 "
                       "analysis), so 80 rad/s is subcritical: max Re = -0.66 1/s"},
    ),
    Scenario(
        "fig6.10", _F, "Omega=80 rad/s, u=0, dG=500, dH=0: Gp with the observer's rim estimate stabilises it, slowly.",
        "stable", params={"omega": 80.0, "u": 0.0}, controller="adr", dG=500.0,
        disagreements={"thesis": _PRINTED_OBS.format(dG=500), "thesis_code": _PRINTED_OBS.format(dG=500)},
    ),
    Scenario(
        "fig6.11", _F, "Omega=80 rad/s, u=0, dG=1500, dH=0: stable, faster than with dG=500.",
        "stable", params={"omega": 80.0, "u": 0.0}, controller="adr", dG=1500.0,
        disagreements={"thesis": _PRINTED_OBS.format(dG=1500), "thesis_code": _PRINTED_OBS.format(dG=1500)},
    ),
    Scenario(
        "fig6.12", _F, "Omega=70 rad/s, u=0.005, dG=0, dH=0: subcritical; a persistent synchronous vibration.",
        "stable", params={"omega": 70.0, "u": _U}, claim="sync_persistent",
        disagreements={"thesis": _THESIS_IMB.format(f=_U * 70.0**2, t="0.047")},
    ),
    Scenario(
        "fig6.13", _F, "Omega=80 rad/s, u=0.005, dG=0, dH=0: unstable (internal damping) with imbalance.",
        "unstable", params={"omega": 80.0, "u": _U},
    ),
    Scenario(
        "fig6.14", _F, "Omega=70 rad/s, u=0.005, dG=0, dH=100 (ADR on at 1 s): Hp cancels the synchronous disturbance.",
        "stable", params={"omega": 70.0, "u": _U}, controller="adr", dH=100.0, t_on_H=1.0, claim="sync_reduced",
        disagreements={"thesis": _THESIS_IMB.format(f=_U * 70.0**2, t="0.047") + ", before Hp starts at 1 s"},
    ),
    Scenario(
        "fig6.15", _F, "Omega=80 rad/s, u=0.005, dG=0, dH=100 (on at 1 s): the synchronous part is rejected but "
        "internal damping still drives the response unstable.",
        "unstable", params={"omega": 80.0, "u": _U}, controller="adr", dH=100.0, t_on_H=1.0,
    ),
    Scenario(
        "fig6.16", _F, "Omega=80 rad/s, u=0.005, dG=1500, dH=100: stable; Gp stabilises, Hp rejects the imbalance.",
        "stable", params={"omega": 80.0, "u": _U}, controller="adr", dG=1500.0, dH=100.0, t_on_H=1.0,
        disagreements={"thesis": _IMB_OBS + "; under thesis u Omega^2 = 32 N alone reaches the gap at 9 ms (fig6.13)",
                       "thesis_code": _IMB_OBS},
    ),
    Scenario(
        "fig6.17", _F, "Omega=120 rad/s, u=0.005, dG=1500, dH=100: stable well above the critical speed with the "
        "same gains.",
        "stable", params={"omega": 120.0, "u": _U}, controller="adr", dG=1500.0, dH=100.0, t_on_H=1.0,
        disagreements={"thesis": _IMB_OBS + "; under thesis u Omega^2 = 72 N at 120 rad/s", "thesis_code": _IMB_OBS},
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
    the shaft). Where their verdict still differs from the thesis (measured by
    ``rotorjax reproduce``, all 13 scenarios under all four presets), the cause is the
    base preset's: the plant (6.9, 6.12, 6.14 under thesis) or the unmodelled imbalance
    in any observer (6.16, 6.17, whose text above covers the conditioned observer)."""
    from dataclasses import replace

    same = {"fig6.9": ("thesis",), "fig6.12": ("thesis",), "fig6.14": ("thesis",),
            "fig6.16": ("thesis", "thesis_code"), "fig6.17": ("thesis", "thesis_code")}.get(s.name, ())
    extra = {f"{p}_conditioned": s.disagreements[p] for p in same}
    return replace(s, disagreements={**s.disagreements, **extra}) if extra else s


SCENARIOS = tuple(_with_conditioned(s) for s in SCENARIOS)
