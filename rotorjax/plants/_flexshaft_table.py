"""The parameter table, displacement signals and AMB/amplifier data of
:class:`rotorjax.FlexShaftPlant` (Section 5.3, Table 5.3, Model.m), in a module without JAX:
``rotorjax params flexshaft`` lists them without importing it."""

from __future__ import annotations

import math

from ._params import MAX_SPEED, ParamSpec

# Model.m values (Table 5.3 in brackets where it differs).
AG_LISTING = 3.2258e-4  # face area, m^2 (Table: 3.23e-4)
N_TURNS = 160.0  # turns per leg
GAP = 1.25e-3  # nominal air gap d, m
KA = 0.45  # amplifier gain, A/V
IB_LISTING = 0.5 * KA  # bias current, A (Table: 0.5)
H1 = 2.87e6  # amplifier bandwidth constant, Hz/m
H2 = 2700.0  # amplifier bandwidth constant, Hz
TAU_TABLE = 1.0 / (2.0 * math.pi * (H2 + H1 * GAP))  # 2.5313e-5 s (Table 5.3: 2.53e-5)
TAU_LISTING = TAU_TABLE / KA  # 5.6251e-5 s: Model.m's pole rk3 = rka*rk2 = 17777 1/s

BEARINGS = ("linear", "nonlinear")
"""Choices of the static option ``bearing``: Eq. 5.85's linearised AMB, or Eq. 5.72-5.75 with
bias currents and amplifier limits."""
DISPLACEMENT_LABELS = ("x_p1", "x_p2", "y_p1", "y_p2")
"""Shaft displacements at the two sensor nodes, m."""

PARAMETERS = (
    ParamSpec("omega", "rad/s", 150.0, "rotor speed Omega", "nonnegative", MAX_SPEED),
    ParamSpec("zeta", "-", 0.0, "internal damping ratio, CI = zeta diag(omega_i) (Eq. 5.82)", "nonnegative"),
    ParamSpec("u", "kg m", 0.0, "magnitude of the first imbalance (Eq. 5.68/5.69, Flex_Damp.m imm)",
              "nonnegative"),
    ParamSpec("phase", "rad", 0.0, "phase of the first imbalance"),
    ParamSpec("freq_factor", "-", 1.0, "imbalance/phi_d frequency over Omega (2 pi in the listings)",
              "positive"),
    ParamSpec("imbalance_sense", "-", 1.0, "+1: imbalance as Eq. 5.68/5.69 (x to y, against the "
              "modelled spin); -1: turning with the spin"),
    ParamSpec("Ag", "m^2", AG_LISTING, "AMB pole face area (Model.m; Table 5.3: 3.23e-4)", "positive"),
    ParamSpec("N", "-", N_TURNS, "AMB turns per leg (Table 5.3)", "positive"),
    ParamSpec("d", "m", GAP, "AMB nominal air gap (Table 5.3)", "positive"),
    ParamSpec("IB", "A", IB_LISTING, "AMB bias current (Model.m: 0.5 V * kA = 0.225 A)", "positive"),
    ParamSpec("tau", "s", TAU_TABLE, "amplifier/coil time constant (Table 5.3: 2.53e-5; Model.m: 5.63e-5)",
              "positive"),
    ParamSpec("amb_flexible", "-", 1.0, "1: AMB forces on all modes (Eq. 5.66); 0: rigid-body modes only "
              "(Model.m)"),
    ParamSpec("levitation", "-", 1.0, "1: levitation feedback KF inside the plant (Flex_Damp.m); 0: bare"),
    ParamSpec("clearance", "m", GAP, "air gap for the verdict (Table 5.3 d)", "positive"),
    ParamSpec("i_max", "A", float("inf"), "largest coil current of the amplifiers (bearing=nonlinear; inf: "
              "no limit)", "positive_or_inf"),
    ParamSpec("slew", "A/s", float("inf"), "largest |di/dt| of a coil current, the amplifier's voltage over the "
              "coil inductance (bearing=nonlinear; inf: no limit)", "positive_or_inf"),
    ParamSpec("eta", "-", 0.0, "hysteretic loss factor of the shaft's modal bending stiffness omega_i^2 "
              "(internal_damping=hysteretic; loss eta omega_i^2 per flexible mode)", "nonnegative", 0.5),
)
"""The plant's scalar parameters with their units, defaults (the ``fe`` preset's) and
constraints; the modal data are array fields of :class:`rotorjax.FlexShaftPlant`."""

INTERNAL_DAMPING = ("viscous", "hysteretic")
"""Choices of the static option ``internal_damping``: the thesis' viscous ``CI = zeta diag(omega_i)``
(Eq. 5.82) alone, or with the hysteretic loss ``eta omega_i^2`` of each flexible mode's bending
stiffness (Maxwell arms per mode in the time domain; the complex stiffness for stability)."""

OPTIONS = {"bearing": BEARINGS, "internal_damping": INTERNAL_DAMPING}
"""The plant's options (:attr:`rotorjax.AbstractPlant.OPTIONS`): ``{field: allowed strings}``, the
first the default."""
