"""The parameter table and displacement signals of :class:`rotorjax.FlexHubPlant` (Section 5.2),
in a module without JAX: ``rotorjax params flexhub`` lists them without importing it."""

from __future__ import annotations

from .._amb_law import thesis_coil_stiffness
from ._params import MAX_SPEED, ParamSpec

KX, KI = thesis_coil_stiffness()
"""Kx = 5508.1 N/m, Ki = 11.02 N/A per bearing: the thesis coil (N = 330, Ag = 3.22e-4 m^2,
d = 2 mm) linearised at the bias IB = 1 A (:func:`rotorjax.linearise`, the listings' convention)."""

DISPLACEMENT_LABELS = ("shaft X", "shaft Y", "rim X", "rim Y")
"""Shaft and rim displacements, m."""

PARAMETERS = (
    ParamSpec("mS", "kg", 0.238, "shaft mass (Table 5.2)", "positive"),
    ParamSpec("mR", "kg", 0.567, "rim mass (Table 5.2)", "positive"),
    ParamSpec("kH", "N/m", 2000.0, "hub stiffness (mean of kHX, kHY)", "positive"),
    ParamSpec("cH", "N s/m", 4.84, "hub internal (rotating) damping (mean of cHX, cHY)", "nonnegative"),
    ParamSpec("dkH", "N/m", 0.0, "hub stiffness anisotropy: kHX = kH + dkH, kHY = kH - dkH (form=anisotropic)"),
    ParamSpec("dcH", "N s/m", 0.0, "hub damping anisotropy: cHX = cH + dcH, cHY = cH - dcH (form=anisotropic)"),
    ParamSpec("eta", "-", 0.0, "hysteretic loss factor of the hub's rotating stiffness kH (internal_damping="
              "hysteretic; loss eta kH)", "nonnegative", 0.5),
    ParamSpec("Kx", "N/m", KX, "AMB position stiffness per bearing (Eq. 5.44 sign, Table 5.2)"),
    ParamSpec("Ki", "N/A", KI, "AMB current stiffness per bearing (Table 5.2)", "positive"),
    ParamSpec("Kp", "A/m", -1000.0, "PD levitation proportional gain (Eq. 5.45)"),
    ParamSpec("Kd", "A s/m", -5.0, "PD levitation derivative gain (Eq. 5.45)"),
    ParamSpec("omega", "rad/s", 80.0, "rotor speed Omega", "nonnegative", MAX_SPEED),
    ParamSpec("u", "kg m", 0.0, "static imbalance (force u_scale u Omega^2, Eq. 5.41)", "nonnegative"),
    ParamSpec("u_scale", "-", 1.0, "imbalance force multiplier (2 in flexhub10.m: added to both bearings)",
              "nonnegative"),
    ParamSpec("phase", "rad", 0.0, "imbalance phase angle"),
    ParamSpec("uR", "kg m", 0.0, "static imbalance of the rim (force uR Omega^2 on the rim)", "nonnegative"),
    ParamSpec("phaseR", "rad", 0.0, "phase angle of the rim's imbalance"),
    ParamSpec("freq_factor", "-", 1.0, "imbalance/phi_d frequency over Omega (2 pi in the listings)", "positive"),
    ParamSpec("clearance", "m", 2.0e-3, "bearing clearance (air gap) for the verdict", "positive"),
    ParamSpec("i_max", "A", float("inf"), "largest coil current of the amplifiers (bearing=nonlinear; inf: none)",
              "positive_or_inf"),
)
"""The plant's scalar parameters: the fields of :class:`rotorjax.FlexHubPlant` with their units,
defaults (Table 5.2 in the sign convention of Eq. 5.6/5.7) and constraints."""

OPTIONS = {"form": ("isotropic", "anisotropic"), "bearing": ("linear", "nonlinear"),
           "aniso_frame": ("thesis", "rotating", "fixed"), "internal_damping": ("viscous", "hysteretic")}
"""The plant's options (:attr:`rotorjax.AbstractPlant.OPTIONS`): ``{field: allowed strings}``, the
first the default. ``aniso_frame`` (form=anisotropic only) is the frame of the hub's anisotropy:
``thesis`` (Eq. 5.22/5.23 as printed: stiffness anisotropy in the fixed frame, damping anisotropy in
the rotating one), ``rotating`` (both turn with the rotor, a hub made anisotropic by manufacturing)
or ``fixed`` (both fixed in space, a support's anisotropy). ``internal_damping``: ``viscous`` (``cH``
alone, Eq. 5.23) or ``hysteretic`` (``cH`` and the loss ``eta kH`` of the hub's rotating stiffness;
isotropic hub)."""
