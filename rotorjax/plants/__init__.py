"""Rotor/AMB plants: one module, one ``eqx.Module`` each (imported on first use, :mod:`rotorjax._lazy`).

Each plant's parameter table (:class:`ParamSpec` rows) and signal names are in a JAX-free
module beside it (``_jeffcott_table``, ...), so that ``rotorjax params MODEL`` lists them
without importing JAX.
"""

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "_base": ("AbstractPlant",),
    "_capabilities": ("CAPABILITIES", "HasCoils", "HasImbalance", "HasLevitationCommand", "HasRetainerStations",
                      "HasLevitationLoop", "HasNegativeStiffness", "HasSpeedProfile", "HasStateGuess", "HasTouchdownBearing", "capabilities"),
    "_harmonic": ("HarmonicForce",),
    "_params": ("ParamSpec",),
    "_retainer": ("Retainer",),
    "_runup": ("AbstractSpeedProfile", "RunUp", "SpeedRamp", "SpeedTable"),
    "flexhub": ("FlexHubPlant",),
    "flexshaft": ("FlexShaftPlant",),
    "jeffcott": ("JeffcottPlant",),
})
