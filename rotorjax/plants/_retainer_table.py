"""The parameter table of :class:`rotorjax.Retainer` (the retainer bearing's contact), in a module
without JAX: the command line splits ``--set`` names between the plant and the retainer without
importing it."""

from __future__ import annotations

from ._params import ParamSpec

LAWS = ("linear", "hertz")
"""Choices of :attr:`rotorjax.Retainer.law`: ``k delta`` or Hertz's ``k delta^1.5``."""

RETAINER_PARAMETERS = (
    ParamSpec("retainer_clearance", "m", 1.0e-3, "radial clearance c_r of the retainer bearing (< the air gap)",
              "positive"),
    ParamSpec("contact_stiffness", "N/m (hertz: N/m^1.5)", 1.0e6, "retainer contact stiffness k", "nonnegative"),
    ParamSpec("contact_damping", "N s/m", 0.0, "retainer contact damping c", "nonnegative"),
    ParamSpec("friction", "-", 0.0, "Coulomb friction coefficient mu between journal and retainer",
              "nonnegative"),
    ParamSpec("journal_radius", "m", 0.02, "journal (rotor surface) radius R at the retainer", "nonnegative"),
    ParamSpec("slip_velocity", "m/s", 1.0e-3, "slip velocity v_eps of the friction law mu F_n tanh(v_rel/v_eps)",
              "positive"),
)
"""The retainer's own parameters (set and swept by name like the plant's)."""
