"""Import of a ROSS (``ross-rotordynamics``) rotor into a :class:`rotorjax.fem.Rotor`.

What maps exactly
-----------------
* ``ShaftElement`` (uniform: ``idl == idr``, ``odl == odr``) -> one
  :class:`ShaftSection` of one element with the element's length, diameters and
  material (``E``, ``G_s``, ``rho``) and ROSS' own shear coefficient ``kappa``
  (``shear_method_calc``: Cowper or Hutchinson). ROSS' shaft element is the same
  interdependent-interpolation Timoshenko element (Friswell et al.) as ours. Its flags
  ``shear_effects`` / ``rotary_inertia`` give ``"timoshenko"`` (both), ``"rayleigh"``
  (rotary inertia only) or ``"euler-bernoulli"`` (neither), all elements alike; the flag
  ``gyroscopic`` (all elements alike) gives ``Rotor.shaft_gyroscopic``; without rotary
  inertia it must be ``False`` (our Euler-Bernoulli element has no shaft gyroscopics).
* Further ``ShaftElement`` s on the nodes of one (ROSS' layered sleeves, as in
  ``compressor_example``) -> :class:`ShaftLayer` entries: their matrices add to the element's
  at the same nodes, as ROSS assembles them. The first element on a pair of nodes is the section.
* ``DiskElement`` -> :class:`Disk` (``m``, ``Id``, ``Ip``); ``PointMass`` on a shaft node
  -> :class:`Disk` with mass only.
* ``BearingElement`` and its subclasses (``SealElement``, ``MagneticBearingElement``,
  ``BallBearingElement``, ...) -> :class:`Bearing` with ``kxx, kxy, kyx, kyy, cxx, cxy,
  cyx, cyy``. A bearing with a frequency table (speed-dependent coefficients) ->
  :class:`BearingTable` holding ROSS' own interpolants as B-splines, so that every analysis
  at a spin speed uses ROSS' coefficients at that speed (ROSS' ``run_modal(speed)`` and
  ``run_campbell`` evaluate them at the spin speed too) and warns outside the table.
* ROSS' support nodes: a bearing with ``n_link`` beyond the shaft's nodes ties its node to
  that support node, which carries a ``PointMass`` and further bearings (to the ground or to
  other nodes) -> a :class:`SupportNode` of the point mass's ``mx`` (``x, y`` only; ROSS gives
  it ``x, y, z``, the axial one uncoupled) and :class:`Bearing` / :class:`BearingTable` entries
  with ``link``. ROSS numbers support nodes after the last shaft node and appends their DOF
  after the shaft's, as rotorjax does (node ``n_nodes + j`` is support node ``j``). A bearing
  whose ``n_link`` is a shaft node links the two shaft nodes.

What is refused (``ValueError`` naming the element and the attribute)
---------------------------------------------------------------------
Elements of other classes (``CouplingElement``, ``GearElement``, ...), tapered shaft
elements, elements on the same pair of nodes of different lengths, shaft damping
``alpha, beta``, axial force or torque, ``shear_effects`` or ``gyroscopic=True`` without
``rotary_inertia``, mixed beam theories or ``gyroscopic`` flags, bearings with added mass
``mxx ...``, point masses with ``mx != my``, support nodes without a point mass, numbered
with a gap after the shaft's nodes, or with more than one point mass. ROSS models 6 DOF per
node (axial and torsion too); only the lateral DOF are imported, which are uncoupled from
the others in these elements.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ._rotor import (TABLE_COEFFICIENTS, Bearing, BearingTable, Disk, Material, Rotor, ShaftLayer, ShaftSection,
                     SupportNode)

__all__ = ["from_ross"]

_SHAFT_CLASSES = ("ShaftElement",)
_DISK_CLASSES = ("DiskElement",)
_POINT_CLASSES = ("PointMass",)


def _kind(e) -> str:
    return type(e).__name__


def _label(e) -> str:
    tag = getattr(e, "tag", None)
    return f"{_kind(e)} {tag!r}" if tag else _kind(e)


def _spline(f, x, where: str):
    """ROSS' interpolant ``f`` of the table abscissae ``x`` as a B-spline ``(t, c, k)``."""
    from scipy.interpolate import make_interp_spline, splev

    tck = getattr(f, "_eval_args", None)  # UnivariateSpline (ROSS' cubic smoothing spline)
    if tck is None and getattr(f, "_spline", None) is not None:  # interp1d of kind 2 (and slinear)
        b = f._spline
        tck = (b.t, b.c, b.k)
    if tck is None and getattr(f, "_kind", None) == "linear":  # interp1d of kind "linear"
        b = make_interp_spline(np.asarray(f.x, dtype=float), np.asarray(f.y, dtype=float), k=1)
        tck = (b.t, b.c, b.k)
    if tck is None:
        raise ValueError(f"{where}: ROSS' interpolant {type(f).__name__} of the frequency table is not a spline "
                         "rotorjax can read")
    t, c, k = np.asarray(tck[0], dtype=float), np.asarray(tck[1], dtype=float).ravel(), int(tck[2])
    # the B-spline must be ROSS' function: at the table, between its points and beyond its ends
    lo, hi = float(np.min(x)), float(np.max(x))
    probe = np.unique(np.concatenate([x, 0.5 * (x[1:] + x[:-1]), [lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)]]))
    ours = splev(probe, (t, c, k), ext=0)
    ref = np.asarray(f(probe), dtype=float)
    if not np.allclose(ours, ref, rtol=1e-10, atol=1e-12 * max(np.max(np.abs(ref)), 1e-300)):
        raise ValueError(f"{where}: could not reproduce ROSS' interpolant of the frequency table")
    return t, c, k


def _bearing(b, i: int, n_all: int):
    w = f"bearing {i} ({_label(b)} on node {b.n})"
    link = getattr(b, "n_link", None)
    link = None if link is None else int(link)
    for m in ("mxx", "mxy", "myx", "myy"):
        if np.any(np.asarray(getattr(b, m, 0.0), dtype=float) != 0):
            raise ValueError(f"{w} has added mass {m}; not modelled here")
    if not 0 <= int(b.n) < n_all:
        raise ValueError(f"{w} sits on node {b.n}, neither a shaft node nor a support node with a point mass")
    if link is not None and not (0 <= link < n_all and link != int(b.n)):
        raise ValueError(f"{w} links to node {link} (n_link), neither a shaft node nor a support node with a "
                         "point mass")
    raw = {c: np.asarray(getattr(b, c), dtype=float).ravel() for c in TABLE_COEFFICIENTS}
    for c, v in raw.items():
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{w}.{c} is not finite")
    freq = getattr(b, "frequency", None)
    name = str(getattr(b, "tag", "") or "")
    if freq is None or all(v.size == 1 for v in raw.values()):
        if any(v.size != 1 for v in raw.values()):
            raise ValueError(f"{w} has coefficient arrays but no frequency table")
        return Bearing(node=int(b.n), name=name, link=link, **{c: float(v[0]) for c, v in raw.items()})
    x = np.asarray(freq, dtype=float).ravel()
    if np.any(np.diff(x) <= 0):
        raise ValueError(f"{w}: its frequency table is not increasing")
    splines = []
    for c in TABLE_COEFFICIENTS:
        f = getattr(b, f"{c}_interpolated", None)
        if f is None:
            raise ValueError(f"{w}.{c}: ROSS has no interpolant for its frequency table")
        splines.append(_spline(f, x, f"{w}.{c}"))
    return BearingTable(node=int(b.n), speeds=tuple(x), splines=tuple(splines), name=name, link=link)


def from_ross(rotor, speed: Optional[float] = None, name: Optional[str] = None) -> Rotor:
    """Convert a ROSS ``Rotor`` (shaft elements, disks, point masses, bearings) to a :class:`Rotor`.

    Parameters
    ----------
    rotor : ross.Rotor
        A rotor of ``ross-rotordynamics`` (2.x); only its attributes are read, ROSS
        need not be imported by the caller.
    speed : float, optional
        Spin speed (rad/s) at which speed-dependent bearings and seals are evaluated
        into constant :class:`Bearing` entries (warning outside their tables). By
        default they are kept as :class:`BearingTable` entries, evaluated at the speed
        of each analysis (as ROSS does).
    name : str, optional
        Name of the result (default ROSS' ``tag``, or ``"ross rotor"``).

    Returns
    -------
    Rotor
        One section per ROSS shaft element (node ``i`` of ROSS is node ``i`` here, its
        support nodes too: :attr:`Rotor.support_nodes` in the order of their numbers),
        SI units as in ROSS.

    Raises
    ------
    ValueError
        For an element or an attribute without a rotorjax counterpart, naming both
        (see the module docstring).
    """
    if speed is not None:
        speed = float(speed)
        if not math.isfinite(speed):
            raise ValueError(f"speed must be finite, got {speed!r}")
    try:
        shaft = list(rotor.shaft_elements)
        disks = list(rotor.disk_elements)
        bearings = list(rotor.bearing_elements)
        points = list(getattr(rotor, "point_mass_elements", ()))
    except AttributeError as err:
        raise ValueError(f"not a ROSS Rotor (needs shaft_elements, disk_elements, bearing_elements): {err}") from None
    known = {id(e) for e in shaft + disks + bearings + points}
    for e in getattr(rotor, "elements", ()):
        if id(e) not in known:
            raise ValueError(f"{_label(e)}: an element rotorjax does not import")
    for e in shaft:
        if _kind(e) not in _SHAFT_CLASSES:
            raise ValueError(f"{_label(e)} on node {getattr(e, 'n', '?')}: rotorjax imports only uniform "
                             "ShaftElement beams, not this element")
    for kinds, items in ((_DISK_CLASSES, disks), (_POINT_CLASSES, points)):
        for e in items:
            if _kind(e) not in kinds:
                raise ValueError(f"{_label(e)} on node {getattr(e, 'n', '?')}: an element rotorjax does not import")
    for e in bearings:
        if not hasattr(e, "kxx_interpolated"):
            raise ValueError(f"{_label(e)} on node {getattr(e, 'n', '?')}: not a ROSS BearingElement")
    if not shaft:
        raise ValueError("the ROSS rotor has no shaft elements")
    shaft.sort(key=lambda e: int(e.n))  # stable: the first element on a pair of nodes is the base
    beams, gyros = set(), set()
    sections, layers = [], []
    for i, e in enumerate(shaft):
        w = f"shaft element {i} ({_label(e)}, n={e.n})"
        layer = bool(sections) and int(e.n) == len(sections) - 1
        if not layer and int(e.n) != len(sections):
            raise ValueError(f"{w}: a gap in the node numbering (node {len(sections)} has no element to its "
                             "right); rotorjax sections are consecutive")
        if layer and not math.isclose(float(e.L), float(sections[-1].length), rel_tol=1e-12):
            raise ValueError(f"{w} shares its nodes with an element of another length ({e.L} != "
                             f"{sections[-1].length}); a layer spans its element")
        if e.idl != e.idr or e.odl != e.odr:
            raise ValueError(f"{w} is tapered (idl/idr, odl/odr differ); only uniform elements are imported")
        if e.alpha != 0 or e.beta != 0:
            raise ValueError(f"{w} has shaft damping alpha={e.alpha}, beta={e.beta}; not modelled here")
        if np.any(np.asarray(e.axial_force) != 0) or np.any(np.asarray(e.torque) != 0):
            raise ValueError(f"{w} has an axial force or torque; not modelled here")
        shear, rotary, gyro = bool(e.shear_effects), bool(e.rotary_inertia), bool(e.gyroscopic)
        if shear and not rotary:
            raise ValueError(f"{w}: shear_effects=True with rotary_inertia=False has no rotorjax beam theory")
        beam = ("timoshenko" if shear else "rayleigh") if rotary else "euler-bernoulli"
        if not rotary and gyro:
            raise ValueError(f"{w} has gyroscopic=True without rotary inertia; rotorjax's Euler-Bernoulli "
                             "element has neither (build the ROSS element with gyroscopic=False)")
        beams.add(beam)
        gyros.add(gyro)
        mat = e.material
        kappa = float(e.kappa) if shear else None
        sec = ShaftSection(
            length=float(e.L), outer_diameter=float(e.odl), inner_diameter=float(e.idl), n_elements=1,
            material=Material(E=float(mat.E), G=float(mat.G_s), rho=float(mat.rho)), shear_coefficient=kappa)
        if layer:
            layers.append(ShaftLayer(element=len(sections) - 1, section=sec))
        else:
            sections.append(sec)
    if len(beams) != 1:
        raise ValueError(f"the shaft elements mix beam theories {sorted(beams)}; rotorjax uses one per rotor")
    if len(gyros) != 1:
        raise ValueError("the shaft elements mix gyroscopic=True and gyroscopic=False; rotorjax uses one per rotor")
    n_nodes = len(sections) + 1
    out_disks = []
    for i, d in enumerate(disks):
        if not 0 <= int(d.n) < n_nodes:
            raise ValueError(f"disk {i} ({_label(d)}) sits on node {d.n}, not a shaft node")
        out_disks.append(Disk(node=int(d.n), mass=float(d.m), Ip=float(d.Ip), Id=float(d.Id),
                              name=str(getattr(d, "tag", "") or "")))
    support = {}  # support node number -> SupportNode (ROSS: the point masses off the shaft)
    for i, p in enumerate(points):
        mx, my = float(p.mx), float(p.my)
        if mx != my:
            raise ValueError(f"point mass {i} ({_label(p)}) has mx={mx} != my={my}; not modelled here")
        if int(p.n) < 0:
            raise ValueError(f"point mass {i} ({_label(p)}) sits on node {p.n}")
        if int(p.n) < n_nodes:
            out_disks.append(Disk(node=int(p.n), mass=mx, name=str(getattr(p, "tag", "") or "")))
            continue
        if int(p.n) in support:
            raise ValueError(f"point mass {i} ({_label(p)}) is a second point mass on support node {p.n}; "
                             "ROSS gives each support node the DOF of one")
        support[int(p.n)] = SupportNode(mass=mx, name=str(getattr(p, "tag", "") or ""))
    if support and sorted(support) != list(range(n_nodes, n_nodes + len(support))):
        raise ValueError(f"the support nodes {sorted(support)} are not numbered {n_nodes}, {n_nodes + 1}, ... "
                         "after the shaft's nodes, as ROSS numbers their DOF")
    n_all = n_nodes + len(support)
    constant, tables = [], []
    for i, b in enumerate(bearings):
        out = _bearing(b, i, n_all)
        (tables if isinstance(out, BearingTable) else constant).append(out)
    beam = beams.pop()
    rotor_out = Rotor(sections=sections, disks=out_disks, bearings=constant, beam=beam,
                      name=name or str(getattr(rotor, "tag", None) or "ross rotor"), bearing_tables=tables,
                      shaft_gyroscopic=gyros.pop() or beam == "euler-bernoulli", layers=layers,
                      support_nodes=[support[k] for k in sorted(support)])
    return rotor_out if speed is None else rotor_out.at_speed(speed)
