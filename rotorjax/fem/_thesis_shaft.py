"""The flexible shaft of the thesis (Section 5.3, Appendix I ``FlexShaft2.inp``).

The ANSYS input builds a 1.5 m shaft from 72 equal massless ``BEAM3``
elements (``DENS,1,0.0``; real constants ``R,221``: area 7.53828e-5 m^2,
``IZZ`` 4.52204e-10 m^4; ``EX`` 2e11 Pa, ``GXY`` 8e10 Pa, no shear constant,
so ANSYS' beam is Euler-Bernoulli) between 73 nodes, and lumps all inertia in
``MASS21`` elements computed from a 5 mm radius and rho = 7800 kg/m^3:

* end nodes 1 and 73: ``mE = mS / 2``, ``IxE = mE r^2 / 2``,
  ``IyE = mE (4 r^2 + lenS^2 / 4) / 12``;
* interior nodes 2..72: ``mS = pi r^2 lenT rho / 72``, ``IxS = mS r^2 / 2``,
  ``IyS = mS (4 r^2 + lenS^2) / 12`` (``lenS = 1.5 / 72`` m);
* position sensors (proximitors) at nodes ``np2 = 30`` and ``np1 = 51``: extra
  ``mP = 0.1211`` kg, ``IxP = 0.2072e-4``, ``IyP = 0.1196e-4`` kg m^2;
* bearing laminations at nodes ``nb2 = 34`` and ``nb1 = 54``: extra
  ``mB = 0.5414`` kg, ``IxB = 0.2276e-3``, ``IyB = 0.1425e-3`` kg m^2.

``Ix`` (about the shaft axis) is the polar inertia ``Ip`` here, ``Iy = Iz`` the
diametral ``Id``. Node names are the ANSYS node numbers ``"1"`` ... ``"73"``:
ANSYS node ``k`` is index ``k - 1`` (:func:`ansys_node_index`).

Free-free natural frequencies
-----------------------------
Our FE of that input (massless beams + lumped masses, exact static condensation
not needed since every node has mass and diametral inertia) gives, in rad/s,
rigid-body modes at 0 (translation and tilt, per plane) and

=====================  ======  ======  ======  ======  =======  =======
beam theory            1st     2nd     3rd     4th     5th      6th
=====================  ======  ======  ======  ======  =======  =======
Euler-Bernoulli        95.70   233.89  500.55  915.25  1304.05  1729.69
Timoshenko             95.70   233.84  500.34  914.63  1302.69  1726.74
=====================  ======  ======  ======  ======  =======  =======

(Timoshenko with Cowper's coefficient of a solid section, kappa = 0.882 for
nu = E / 2G - 1 = 0.25; the shaft is so slender, L / d = 150, that shear is
negligible.) Table 5.3 of the thesis lists the flexible modes as
``omega_3 = 39.6`` and ``omega_4 = 95.6`` rad/s; the MATLAB listings' comments
say "1st crit. speed 39, 2nd 96" (``Flex_Damp.m``) and "54 / 133" (the
verification scripts). Our first flexible free-free mode, 95.70 rad/s, agrees
with Table 5.3's ``omega_4 = 95.6`` to 0.1 %; our second, 233.9 rad/s, appears
nowhere in the thesis, and nothing near 39.6 rad/s exists in this model. We
checked the obvious variants: Euler-Bernoulli or Timoshenko, with or without
the lumped rotary inertias (95.83 without), the second moment from the 5 mm
radius instead of ``R,221`` (99.71), a Guyan reduction to ten master DOF chosen
by ANSYS' ``K_ii / M_ii`` rule as ``MODOPT,REDUC`` / ``TOTAL,10`` would do
(95.71, 234.08: a reduction can only raise frequencies), lumped sensor and
lamination masses up to 50 times heavier (first mode still 63 rad/s), and
supports at the bearing nodes 34/54 of any stiffness from 1e3 to 1e6 N/m
(the rigid-body modes move to 18..66 rad/s, the first flexible mode stays at
98..438 rad/s, never a 39.6 / 95.6 pair). The ratio 95.6 / 39.6 = 2.41 is close
to our ratio of the first two flexible modes, 233.9 / 95.7 = 2.44, as are
96 / 39 and 133 / 54 (2.46), which suggests that 39.6 / 95.6 (and 54 / 133) are
the first two flexible modes of earlier versions of the model, and that the
95.6 in Table 5.3 coincides with the listed model's first flexible mode. We
cannot settle it without the original ANSYS output (``omega2.dat``). The
thesis' modal model uses only the two rigid and two flexible modes, with
frequencies read from ANSYS; keep them overridable and use 95.7 / 233.9 rad/s
for the listed input.
"""

from __future__ import annotations

import math

from ._rotor import Disk, Material, Rotor, ShaftSection

__all__ = [
    "THESIS_NODES",
    "THESIS_TABLE_5_3_FLEXIBLE",
    "ansys_node_index",
    "thesis_shaft",
]

#: Special ANSYS node numbers of ``FlexShaft2.inp`` (1-based, as in the thesis).
THESIS_NODES = {"nb1": 54, "nb2": 34, "np1": 51, "np2": 30}

#: Table 5.3's flexible-mode frequencies ``(omega_3, omega_4)``, rad/s.
THESIS_TABLE_5_3_FLEXIBLE = (39.6, 95.6)

_N_NODES = 73
_LENGTH = 1.5
_RADIUS = 0.005
_RHO = 7800.0
_AREA = 7.53828e-5
_IZZ = 4.52204e-10


def ansys_node_index(node: int) -> int:
    """0-based node index of a 1-based ANSYS node number of the thesis shaft."""
    if isinstance(node, bool) or not isinstance(node, int) or not 1 <= node <= _N_NODES:
        raise ValueError(f"ANSYS node must be an integer in 1..{_N_NODES}, got {node!r}")
    return node - 1


def thesis_shaft(beam: str = "euler-bernoulli") -> Rotor:
    """The thesis' flexible shaft, rebuilt from ``FlexShaft2.inp`` (free-free).

    Parameters
    ----------
    beam : str
        Beam theory of the massless elements: ``"euler-bernoulli"`` (as ANSYS
        ``BEAM3`` without shear constant), ``"rayleigh"`` (identical, the beams
        are massless) or ``"timoshenko"`` (adds shear flexibility).

    Returns
    -------
    Rotor
        73 nodes named ``"1"`` ... ``"73"`` (ANSYS numbers), 72 massless
        elements, 77 lumped masses (one per ``MASS21`` element), no bearings.
    """
    n_el = _N_NODES - 1
    len_s = _LENGTH / n_el
    m_tot = _RADIUS * _RADIUS * math.pi * _LENGTH * _RHO
    r2 = _RADIUS * _RADIUS
    mS = m_tot / n_el
    IxS = mS * r2 / 2.0
    IyS = mS * (4.0 * r2 + len_s * len_s) / 12.0
    mE = mS / 2.0
    IxE = mE * r2 / 2.0
    IyE = mE * (4.0 * r2 + len_s * len_s / 4.0) / 12.0
    disks = [Disk(node=0, mass=mE, Ip=IxE, Id=IyE, name="shaft_end")]
    disks += [Disk(node=i, mass=mS, Ip=IxS, Id=IyS, name="shaft") for i in range(1, n_el)]
    disks.append(Disk(node=n_el, mass=mE, Ip=IxE, Id=IyE, name="shaft_end"))
    for key in ("np1", "np2"):
        disks.append(
            Disk(node=ansys_node_index(THESIS_NODES[key]), mass=0.1211, Ip=0.2072e-4,
                 Id=0.1196e-4, name=f"sensor_{key}")
        )
    for key in ("nb1", "nb2"):
        disks.append(
            Disk(node=ansys_node_index(THESIS_NODES[key]), mass=0.5414, Ip=0.2276e-3,
                 Id=0.1425e-3, name=f"lamination_{key}")
        )
    section = ShaftSection(
        length=_LENGTH,
        outer_diameter=2.0 * _RADIUS,
        n_elements=n_el,
        material=Material(E=2.0e11, G=8.0e10, rho=0.0),
        area=_AREA,
        second_moment=_IZZ,
    )
    return Rotor(
        sections=(section,),
        disks=tuple(disks),
        beam=beam,
        name="thesis_shaft",
        node_names=tuple(str(k) for k in range(1, _N_NODES + 1)),
    )
