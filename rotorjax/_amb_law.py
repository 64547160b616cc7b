"""The linearised AMB force law in plain floats (Eq. 3.2-3.9), without JAX.

The thesis coil's data, the two prefactor conventions of Eq. 3.2 and the stiffnesses at the
centre. :class:`rotorjax.AMBCoil` and :func:`rotorjax.linearise` (:mod:`rotorjax.amb`, where
the factor-4 question is explained) are built on these; the plants' parameter tables take
their ``Kx``, ``Ki`` defaults from :func:`linear_stiffness` of the thesis coil without
importing JAX.
"""

from __future__ import annotations

import math

import numpy as np

MU0 = 4e-7 * math.pi
"""Vacuum permeability used by the thesis listings, H/m."""

CONVENTIONS = {"listings": 0.25, "eq3.2": 1.0}
"""Prefactor of ``mu0 Ag N^2`` in Eq. 3.2: the listings' (1/4) or as printed (1)."""

THESIS_N = 330.0
"""Turns of one magnet of the thesis coil."""
THESIS_AG = 3.22e-4
"""Pole-face area of the thesis coil, m^2 (the listings'; Table 5.2 prints 3.28e-4)."""
THESIS_D = 2.0e-3
"""Nominal air gap of the thesis coil, m."""
THESIS_IB = 1.0
"""Bias current of the thesis coil, A."""


def force_constant(N, Ag, mu0=MU0, convention: str = "listings"):
    """Prefactor ``k`` of Eq. 3.2, N m^2/A^2: ``CONVENTIONS[convention] mu0 Ag N^2`` (N turns,
    Ag m^2, mu0 H/m)."""
    return CONVENTIONS[convention] * mu0 * Ag * N**2


def linear_stiffness(k, IB, d):
    """``(Kx, Ki)`` at the centre for the prefactor ``k`` (N m^2/A^2), bias ``IB`` (A) and gap
    ``d`` (m): ``Kx = 4 k IB^2/d^3`` (N/m), ``Ki = 4 k IB/d^2`` (N/A), Eq. 3.4-3.9. Plain
    arithmetic: floats give floats, arrays (traced ones too) give arrays."""
    return 4.0 * k * IB**2 / d**3, 4.0 * k * IB / d**2


def thesis_coil_stiffness() -> tuple[float, float]:
    """``(Kx, Ki)`` of the thesis coil in the listings' convention: 5508.1 N/m, 11.02 N/A."""
    return linear_stiffness(force_constant(THESIS_N, THESIS_AG), THESIS_IB, THESIS_D)


def pair_force(k, IB, d, x, i):
    """Net force of a differential pair of magnets, Eq. 3.2 (Eq. 5.72-5.75 for one axis), N:
    ``k ((IB + i)^2 / (d - x)^2 - (IB - i)^2 / (d + x)^2)`` for the prefactor ``k`` (N m^2/A^2),
    bias ``IB`` (A), nominal gap ``d`` (m), displacement ``x`` towards the first magnet (m,
    ``|x| < d``) and control current ``i`` (A). Plain arithmetic (floats or arrays)."""
    return k * ((IB + i) ** 2 / (d - x) ** 2 - (IB - i) ** 2 / (d + x) ** 2)


def pair_from_stiffness(Kx, Ki, IB):
    """``(d, k)`` of the differential pair whose stiffnesses at the centre are ``Kx`` (N/m) and
    ``Ki`` (N/A) at the bias ``IB`` (A): the inverse of :func:`linear_stiffness`,
    ``d = IB Ki / Kx`` (m), ``k = Ki d^2 / (4 IB)`` (N m^2/A^2). Plain arithmetic."""
    d = IB * Ki / Kx
    return d, Ki * d**2 / (4.0 * IB)



GAP_RTOL = 1e-12
"""Relative rounding allowed between a clearance and the air gap it may equal: the gap
``IB Ki / Kx`` of a pair given by its stiffnesses is computed, not typed."""


def check_clearance(model: str, clearance, gap, gap_name: str) -> None:
    """``ValueError`` (one line) unless the verdict's ``clearance`` (m) is at most the nonlinear
    bearing's air gap ``gap`` (m), the distance from the centre to the magnet's pole face where
    the pair's force (Eq. 3.2) is singular: a rotor cannot move beyond the face, so a clearance
    beyond it has no meaning. ``gap_name`` says how the plant gets its gap (e.g.
    ``"d = IB Ki / Kx"``). Concrete numbers or arrays (every element checked, ``GAP_RTOL`` of
    rounding allowed); the caller skips traced values."""
    c = np.asarray(clearance, dtype=float)
    g = np.asarray(gap, dtype=float)
    bad = ~(c <= g * (1.0 + GAP_RTOL))
    if np.any(bad):
        cb, gb = np.broadcast_arrays(c, g)
        k = int(np.flatnonzero(np.ravel(bad))[0])
        raise ValueError(
            f"{model} parameter clearance = {float(np.ravel(cb)[k]):.6g} m is beyond the nonlinear bearing's "
            f"air gap {gap_name} = {float(np.ravel(gb)[k]):.6g} m (the magnet's pole face); "
            "give a clearance at most the air gap")
