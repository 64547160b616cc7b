"""The parameter table and displacement signals of :class:`rotorjax.JeffcottPlant` (Section 5.1),
in a module without JAX: ``rotorjax params jeffcott`` lists them without importing it."""

from __future__ import annotations

from .._amb_law import thesis_coil_stiffness
from ._params import MAX_SPEED, ParamSpec

KX, KI = thesis_coil_stiffness()
"""Kx = 5508.1 N/m, Ki = 11.02 N/A: the thesis coil (N = 330, Ag = 3.22e-4 m^2, d = 2 mm)
linearised at the bias IB = 1 A (:func:`rotorjax.linearise`, the listings' convention)."""

KR = -(KX + KI * -1000.0)
"""5508.1 N/m: the default elastic stiffness of the rotating element the hysteretic loss factor
``eta`` belongs to. Eq. 5.3/5.4 put the internal damping on the whole disk deflection, as if the
rotor's elasticity were the whole restoring stiffness; the model's one stiffness, ``m omega_n^2 =
-(Kx + Ki Kp)`` at the thesis values, is read as that elasticity (a fixed property of the rotor,
not following the controller's gains)."""

DISPLACEMENT_LABELS = ("x", "y")
"""The disk's displacements, m."""

PARAMETERS = (
    ParamSpec("m", "kg", 10.0, "rotor (disk) mass", "positive"),
    ParamSpec("ci", "N s/m", 60.0, "internal (rotating) damping", "nonnegative"),
    ParamSpec("Kx", "N/m", KX, "AMB position stiffness (Eq. 3.6, listings' factor)"),
    ParamSpec("Ki", "N/A", KI, "AMB current stiffness (Eq. 3.9, listings' factor)"),
    ParamSpec("Kp", "A/m", -1000.0, "PD levitation proportional gain (Eq. 5.7)"),
    ParamSpec("Kd", "A s/m", -5.0, "PD levitation derivative gain (Eq. 5.7)"),
    ParamSpec("omega", "rad/s", 50.0, "rotor speed Omega", "nonnegative", MAX_SPEED),
    ParamSpec("u", "kg m", 0.0, "static imbalance (mass x eccentricity; force Omega^2 u, Eq. 5.5)", "nonnegative"),
    ParamSpec("phase", "rad", 0.0, "imbalance phase angle"),
    ParamSpec("freq_factor", "-", 1.0, "imbalance/phi_d frequency over Omega (2 pi in the listings)", "positive"),
    ParamSpec("clearance", "m", 2.0e-3, "bearing clearance (air gap) for the verdict", "positive"),
    ParamSpec("eta", "-", 0.0, "hysteretic internal loss factor, rotating frame (internal_damping=hysteretic; "
              "loss eta kr)", "nonnegative", 0.5),
    ParamSpec("kr", "N/m", KR, "elastic stiffness of the rotating element eta belongs to (default: m omega_n^2 "
              "of the thesis)", "positive"),
    ParamSpec("i_max", "A", float("inf"), "largest coil current of the amplifiers (bearing=nonlinear; inf: none)",
              "positive_or_inf"),
)
"""The plant's parameters: the fields of :class:`rotorjax.JeffcottPlant` with their units,
defaults (the ``thesis`` preset's) and constraints."""

OPTIONS = {"internal_damping": ("viscous", "hysteretic"), "bearing": ("linear", "nonlinear")}
"""The plant's options (:attr:`rotorjax.AbstractPlant.OPTIONS`): ``{field: allowed strings}``, the
first the default."""
