"""Interoperability: rotorjax plants and loops as python-control state-space systems.

``to_statespace(plant_or_loop, omega=...)`` returns a ``control.StateSpace`` with named
inputs, outputs and states, so Bode plots, margins, zeros and controller design run in
python-control on exactly the model rotorjax simulates. python-control is an optional
dependency (``pip install "rotorjax[control]"``).
"""

from __future__ import annotations

import equinox as eqx
import numpy as np

from ._validate import check_finite, check_positive
from .loop import ClosedLoop
from .plants import AbstractPlant

__all__ = ["to_statespace"]


def _control():
    try:
        import control
    except ImportError:
        raise ValueError("to_statespace needs python-control: pip install \"rotorjax[control]\" "
                         "(or pip install control)") from None
    return control


def to_statespace(system, omega=None):
    """The linear model of a plant or of a non-adaptive closed loop as a ``control.StateSpace``.

    Parameters
    ----------
    system : an :class:`rotorjax.plants.AbstractPlant` (its linearisation ``x' = A x + B u``, Eq.
        numbers in the plant's docstring) or a :class:`rotorjax.ClosedLoop` (the loop without
        adaptation: ``x' = (A - B K) x + B v``, ``K`` the controller's feedback matrix, ``v`` the
        added command, e.g. an ADR output; for ADR with frozen zero gains ``K = 0``).
    omega : rotor speed, rad/s (default: the plant's own ``omega``).

    Returns
    -------
    ``control.StateSpace`` with ``A`` (n, n), ``B`` (n, m), ``C`` (k, n) the displacement
    output matrix (:meth:`~rotorjax.plants.AbstractPlant.displacement_matrix`, outputs named by
    ``displacement_labels``, m), ``D = 0``; inputs ``u0..u{m-1}`` in the plant's input units,
    states ``x0..x{n-1}`` (SI units of the plant's state).

    ``ValueError`` for another object, a bad speed, or without python-control installed.
    """
    control = _control()
    if isinstance(system, ClosedLoop):
        loop = system
    elif isinstance(system, AbstractPlant):
        loop = None
    else:
        raise ValueError(f"to_statespace: expected a plant or a ClosedLoop, got {type(system).__name__}")
    plant = system.plant if loop is not None else system
    if omega is not None:
        check_finite("to_statespace omega", omega)
        check_positive("to_statespace omega", omega, allow_zero=True)
        plant = eqx.tree_at(lambda p: p.omega, plant, float(omega))
        if loop is not None:
            loop = ClosedLoop(plant, loop.controller)
    A, B = (np.asarray(M, dtype=float) for M in plant.linearise())
    if loop is not None:
        A = np.asarray(loop.linear_matrix(), dtype=float)
    C = np.asarray(plant.displacement_matrix(), dtype=float)
    n, m = B.shape
    return control.ss(A, B, C, np.zeros((C.shape[0], m)), inputs=[f"u{i}" for i in range(m)],
                      outputs=list(plant.displacement_labels), states=[f"x{i}" for i in range(n)],
                      name=type(plant).__name__ if loop is None else f"{type(plant).__name__} loop")
