"""The controller command as coil control current, and the default bound on it (the bias current)."""

from __future__ import annotations


def control_current(plant, u):
    """The controller command ``u`` of ``plant`` as coil control current per axis, A
    (:meth:`rotorjax.AbstractPlant.control_current`; see :mod:`rotorjax.tuning` for each model).

    ``u`` : the controller output, (n_inputs,), in the plant's command units
    (Jeffcott: m/s^2; hub and shaft: A). Returns an (n_inputs,) array, A.
    """
    return plant.control_current(u)


def bias_current(plant):
    """Default ``current_max``, A: :attr:`rotorjax.AbstractPlant.bias_current` (the shaft's ``IB``;
    1 A, the ib of Table 5.2 at which Kx, Ki are linearised, for the Jeffcott rotor and the hub); a 0-d array, traceable."""
    return plant.bias_current
