"""Rotor description (shaft sections, disks, bearings) and matrix assembly.

Coordinates and sign convention
-------------------------------
The shaft axis is ``z`` (node 0 at the left end, ``z = 0``), the rotor spins at
``Omega`` (rad/s) about ``+z``, and ``x``, ``y`` are the lateral axes
(right-handed ``x, y, z``). Each node has 4 degrees of freedom, ordered

    ``q[4*i : 4*i + 4] = [x_i, y_i, rx_i, ry_i]``

with ``x, y`` displacements (m) and ``rx, ry`` small right-handed rotations
(rad) of the cross-section about the ``x`` and ``y`` axes. Hence, without shear
deformation, the slopes of the deflected axis are ``dx/dz = +ry`` and
``dy/dz = -rx``. A rigid tilt about ``y`` by ``beta`` is
``x = beta z, ry = beta``; a rigid tilt about ``x`` by ``alpha`` is
``y = -alpha z, rx = alpha``.

The equations of motion of the assembled model are

    ``M q'' + (C + Omega G) q' + K q = f``

with ``M, K`` symmetric, ``C`` the (symmetric) bearing damping and ``G``
skew-symmetric. For a disk of polar inertia ``Ip`` at node ``i`` the
gyroscopic rows read ``Id rx'' + Omega Ip ry' = Mx`` and
``Id ry'' - Omega Ip rx' = My``.

Support nodes (:class:`SupportNode`, e.g. a bearing housing on its own spring: ROSS'
``n_link`` nodes) are nodes off the shaft with the translations ``x, y`` only. Support node
``j`` is node ``n_nodes + j``; its DOF follow those of the shaft nodes,
``q[4 n + 2 j : 4 n + 2 j + 2] = [x, y]`` (``n = n_nodes``), and in the planar matrices
``w`` at ``2 n + j``. A :class:`Bearing` with a ``link`` acts between two nodes instead of
between a node and the ground.

Planar (one-plane) matrices use 2 DOF per node, ``[w_i, theta_i]`` with
``theta`` the section rotation in the sense of ``dw/dz``: the ``x``-plane is
``(w, theta) = (x, ry)``, the ``y``-plane is ``(w, theta) = (y, -rx)``. Both planes share the same mass and
beam stiffness; bearings add ``kxx, cxx`` to the ``x``-plane and ``kyy, cyy``
to the ``y``-plane.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from typing import Optional, Sequence, Union

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._elements import check_beam, circular_section, cowper_shear_coefficient, planar_element_matrices

__all__ = [
    "Bearing",
    "BearingTable",
    "Disk",
    "Material",
    "Rotor",
    "RotorMatrices",
    "ShaftLayer",
    "ShaftSection",
    "SupportNode",
    "DOF_NAMES",
]

#: Per-node DOF names, in order.
DOF_NAMES = ("x", "y", "rx", "ry")

Scalar = Union[float, jax.Array]


# ---------------------------------------------------------------- validation
def _concrete(value) -> Optional[float]:
    """``float(value)`` if concrete, ``None`` for tracers (checks skipped)."""
    if isinstance(value, jax.core.Tracer):
        return None
    try:
        arr = np.asarray(value)
    except Exception:  # pragma: no cover - exotic objects
        return None
    if arr.shape != ():
        raise ValueError(f"must be a scalar, got shape {arr.shape}")
    if arr.dtype.kind not in "fiu" or arr.dtype == bool:
        raise ValueError(f"must be a number, got {value!r}")
    return float(arr)


def _check(name: str, value, *, positive=False, nonneg=False, optional=False, bound=None):
    if value is None:
        if optional:
            return
        raise ValueError(f"{name} is required")
    if isinstance(value, bool) or isinstance(value, str):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = _concrete(value)
    except ValueError as err:
        raise ValueError(f"{name} {err}") from None
    if v is None:
        return
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {v!r}")
    if nonneg and not v >= 0:
        raise ValueError(f"{name} must be >= 0, got {v!r}")
    if bound is not None and abs(v) > bound:
        raise ValueError(f"{name} must be within +-{bound:g} (physical range), got {v!r}")


def _check_int(name: str, value, minimum: int):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")


def _is_zero(value) -> bool:
    """True only for a concrete value equal to 0 (tracers count as nonzero)."""
    v = _concrete(value)
    return v is not None and v == 0.0


MAX_BEARING_STIFFNESS = 1.0e16
"""Largest bearing stiffness magnitude accepted, N/m (stiff rolling-element bearings are
~1e9 N/m; 1e13-1e14 stands in for a rigid support; beyond 1e16 the stiffness ratio to a
shaft element exceeds what float64 eigenvalues resolve)."""

MAX_BEARING_DAMPING = 1.0e12
"""Largest bearing damping magnitude accepted, N s/m (squeeze-film dampers are ~1e4-1e6)."""


# ---------------------------------------------------------------- components
class Material(eqx.Module):
    """Isotropic linear-elastic material.

    Parameters
    ----------
    E : float
        Young's modulus, Pa (> 0).
    G : float
        Shear modulus, Pa (> 0). Poisson's ratio is ``E / (2 G) - 1``.
    rho : float
        Density, kg/m^3 (>= 0; 0 gives massless beams).
    """

    E: Scalar
    G: Scalar
    rho: Scalar

    def __check_init__(self):
        _check("E", self.E, positive=True)
        _check("G", self.G, positive=True)
        _check("rho", self.rho, nonneg=True)

    @property
    def poisson(self):
        """Poisson's ratio ``E / (2 G) - 1``."""
        return self.E / (2.0 * self.G) - 1.0


#: Structural steel as in the thesis' ANSYS listing (E = 200 GPa, G = 80 GPa).
STEEL = Material(E=2.0e11, G=8.0e10, rho=7800.0)


class ShaftSection(eqx.Module):
    """A uniform shaft section, split into ``n_elements`` equal beam elements.

    Parameters
    ----------
    length : float
        Section length, m (> 0).
    outer_diameter : float
        m (> 0).
    inner_diameter : float, default 0
        m, ``0 <= inner < outer``.
    n_elements : int, default 1
        Number of equal beam elements (static).
    material : Material or None
        ``None`` uses the rotor's default material.
    area, second_moment : float or None
        Optional overrides of the cross-section area (m^2) and diametral second
        moment of area (m^4) computed from the diameters (e.g. the ANSYS real
        constants of the thesis shaft). The polar moment is always ``2 I``.
    shear_coefficient : float or None
        Timoshenko shear coefficient; default Cowper's hollow-circle value.
    """

    length: Scalar
    outer_diameter: Scalar
    inner_diameter: Scalar = 0.0
    n_elements: int = eqx.field(default=1, static=True)
    material: Optional[Material] = None
    area: Optional[Scalar] = None
    second_moment: Optional[Scalar] = None
    shear_coefficient: Optional[Scalar] = None

    def __check_init__(self):
        _check("length", self.length, positive=True)
        _check("outer_diameter", self.outer_diameter, positive=True)
        _check("inner_diameter", self.inner_diameter, nonneg=True)
        do, di = _concrete(self.outer_diameter), _concrete(self.inner_diameter)
        if do is not None and di is not None and not di < do:
            raise ValueError(
                f"inner_diameter must be < outer_diameter ({do!r}), got {di!r}"
            )
        _check_int("n_elements", self.n_elements, 1)
        if self.material is not None and not isinstance(self.material, Material):
            raise ValueError(f"material must be a Material, got {self.material!r}")
        _check("area", self.area, positive=True, optional=True)
        _check("second_moment", self.second_moment, positive=True, optional=True)
        _check("shear_coefficient", self.shear_coefficient, positive=True, optional=True)

    def section_properties(self, material: Material):
        """Return ``(A, I, kappa)`` in m^2, m^4 and 1 for this section."""
        A, I = circular_section(self.outer_diameter, self.inner_diameter)
        if self.area is not None:
            A = jnp.asarray(self.area)
        if self.second_moment is not None:
            I = jnp.asarray(self.second_moment)
        if self.shear_coefficient is not None:
            kappa = jnp.asarray(self.shear_coefficient)
        else:
            kappa = cowper_shear_coefficient(
                material.poisson, self.inner_diameter / self.outer_diameter
            )
        return A, I, kappa



class ShaftLayer(eqx.Module):
    """A second beam element on the nodes of one shaft element (a sleeve, a shrunk-on layer).

    Its element matrices (mass, stiffness, rotary inertia of its own section, length and
    material) add to those of the shaft element ``element`` at the same nodes, as ROSS adds
    shaft elements that share their nodes; node positions come from the sections alone.

    Parameters
    ----------
    element : int
        0-based index of the shaft element it lies on (nodes ``element`` and ``element + 1``), static.
    section : ShaftSection
        The layer's section, of one element (``n_elements == 1``); its length, m, should be
        the element's (its matrices use its own).
    """

    element: int = eqx.field(static=True)
    section: ShaftSection

    def __check_init__(self):
        _check_int("element", self.element, 0)
        if not isinstance(self.section, ShaftSection):
            raise ValueError(f"section must be a ShaftSection, got {self.section!r}")
        if self.section.n_elements != 1:
            raise ValueError(f"a layer's section has one element, got n_elements={self.section.n_elements}")

class Disk(eqx.Module):
    """A rigid disk or point mass lumped at a node.

    Parameters
    ----------
    node : int
        Node index (0-based, static).
    mass : float
        kg (>= 0), acts on ``x`` and ``y``.
    Ip : float, default 0
        Polar moment of inertia about the spin axis, kg m^2 (gyroscopic).
    Id : float, default 0
        Diametral moment of inertia, kg m^2 (acts on ``rx`` and ``ry``).
    name : str
        Optional label (static).
    """

    node: int = eqx.field(static=True)
    mass: Scalar
    Ip: Scalar = 0.0
    Id: Scalar = 0.0
    name: str = eqx.field(default="", static=True)

    def __check_init__(self):
        _check_int("node", self.node, 0)
        _check("mass", self.mass, nonneg=True)
        _check("Ip", self.Ip, nonneg=True)
        _check("Id", self.Id, nonneg=True)


class Bearing(eqx.Module):
    """A linear bearing/support at a node (translational stiffness and damping).

    The force on the shaft is ``f = -[[kxx, kxy], [kyx, kyy]] [x, y] - [[cxx, cxy],
    [cyx, cyy]] [x', y']`` (N), e.g. fluid-film bearings and seals with their
    cross-coupled coefficients.

    Parameters
    ----------
    node : int
        Node index (0-based, static).
    kxx, kyy : float
        Direct stiffness in ``x`` and ``y``, N/m (finite, magnitude at most
        :data:`MAX_BEARING_STIFFNESS`; may be negative, e.g. the open-loop stiffness
        of a magnetic bearing).
    cxx, cyy : float, default 0
        Direct damping, N s/m (magnitude at most :data:`MAX_BEARING_DAMPING`).
    name : str
        Optional label (static).
    kxy, kyx : float, default 0
        Cross-coupled stiffness, N/m (force in ``x`` per ``y`` displacement and
        vice versa). Nonzero values couple the two bending planes: such a rotor
        is not :meth:`Rotor.is_isotropic`, and the one-plane analyses
        (:meth:`Rotor.planar_matrices`, :func:`planar_modes`) leave them out.
    cxy, cyx : float, default 0
        Cross-coupled damping, N s/m.
    link : int or None, default None
        ``None``: the bearing acts between ``node`` and the ground. Otherwise the index of a
        second node (a shaft node or a :class:`SupportNode`, numbered after the shaft nodes)
        and the bearing acts on the relative motion, ``f_node = -k (u_node - u_link) - c
        (u_node' - u_link')``, ``f_link = -f_node`` (ROSS' ``n_link``); static.
    """

    node: int = eqx.field(static=True)
    kxx: Scalar
    kyy: Scalar
    cxx: Scalar = 0.0
    cyy: Scalar = 0.0
    name: str = eqx.field(default="", static=True)
    kxy: Scalar = 0.0
    kyx: Scalar = 0.0
    cxy: Scalar = 0.0
    cyx: Scalar = 0.0
    link: Optional[int] = eqx.field(default=None, static=True)

    def __check_init__(self):
        _check_int("node", self.node, 0)
        _check_link(self.node, self.link)
        for f in ("kxx", "kyy", "kxy", "kyx"):
            _check(f, getattr(self, f), bound=MAX_BEARING_STIFFNESS)
        for f in ("cxx", "cyy", "cxy", "cyx"):
            _check(f, getattr(self, f), bound=MAX_BEARING_DAMPING)

    def is_cross_coupled(self) -> bool:
        """True unless ``kxy, kyx, cxy, cyx`` are all (concretely) zero."""
        return not all(_is_zero(getattr(self, f)) for f in ("kxy", "kyx", "cxy", "cyx"))


def _check_link(node, link):
    if link is None:
        return
    _check_int("link", link, 0)
    if link == node:
        raise ValueError(f"link = {link} is the bearing's own node")


class SupportNode(eqx.Module):
    """A node off the shaft with the translations ``x, y`` only, e.g. a bearing housing or pedestal.

    It carries a point mass and is tied to the shaft and the ground by bearings with a
    ``link`` (ROSS' support nodes, the ``n_link`` of its bearings, with a ``PointMass`` on
    them). Support node ``j`` of :attr:`Rotor.support_nodes` is node ``rotor.n_nodes + j`` for
    :attr:`Bearing.node` and :attr:`Bearing.link`; its DOF follow the shaft's (see the
    module docstring).

    Parameters
    ----------
    mass : float
        kg (>= 0), acts on ``x`` and ``y``. A massless support node is condensed statically
        (then no bearing damping may act on it).
    name : str
        Optional label (static).
    """

    mass: Scalar
    name: str = eqx.field(default="", static=True)

    def __check_init__(self):
        _check("mass", self.mass, nonneg=True)


#: Coefficients of a :class:`BearingTable`, in the order of its ``splines``.
TABLE_COEFFICIENTS = ("kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx")


class BearingTable(eqx.Module):
    """A bearing whose coefficients depend on the spin speed (e.g. a fluid-film bearing or seal).

    Each of the eight coefficients of :class:`Bearing` is a function of the spin speed
    ``Omega`` (rad/s) given as a B-spline ``(t, c, k)`` (knots, coefficients, degree, as
    :func:`scipy.interpolate.splev` takes them; extrapolated by its end pieces outside the
    knots). :func:`rotorjax.fem.from_ross` fills them with ROSS' own interpolants of its
    frequency tables (a cubic smoothing spline, or a linear / quadratic interpolant for 2 or 3
    points), so that the coefficients are ROSS' at every speed.

    The analyses that take a spin speed (:func:`rotorjax.fem.complex_modes`,
    :func:`rotorjax.fem.lowest_modes`, :func:`rotorjax.fem.campbell`) evaluate the table at
    each speed (:meth:`Rotor.at_speed`); those without one refuse a rotor with tables.

    Parameters
    ----------
    node : int
        Node index (0-based, static).
    speeds : sequence of float
        The speeds of the table, rad/s (increasing); outside ``[min, max]`` the coefficients
        are extrapolated and :meth:`Rotor.at_speed` warns (as ROSS does).
    splines : sequence of 8 ``(t, c, k)``
        B-splines of ``kxx, kyy, kxy, kyx`` (N/m) and ``cxx, cyy, cxy, cyx`` (N s/m) over
        ``Omega`` (rad/s), in that order (:data:`TABLE_COEFFICIENTS`).
    name : str
        Optional label (static).
    link : int or None, default None
        Second node of the bearing, as :attr:`Bearing.link` (static).
    """

    node: int = eqx.field(static=True)
    speeds: tuple = eqx.field(static=True, converter=lambda v: tuple(float(x) for x in v))
    splines: tuple = eqx.field(static=True, converter=lambda v: tuple(
        (tuple(float(x) for x in t), tuple(float(x) for x in c), int(k)) for t, c, k in v))
    name: str = eqx.field(default="", static=True)
    link: Optional[int] = eqx.field(default=None, static=True)

    def __check_init__(self):
        _check_int("node", self.node, 0)
        _check_link(self.node, self.link)
        sp = np.asarray(self.speeds)
        if sp.size < 2 or not np.all(np.isfinite(sp)) or not np.all(np.diff(sp) > 0):
            raise ValueError(f"bearing table {self.name!r}: speeds must be >= 2 finite increasing values")
        if len(self.splines) != len(TABLE_COEFFICIENTS):
            raise ValueError(f"bearing table {self.name!r}: needs {len(TABLE_COEFFICIENTS)} splines "
                             f"({', '.join(TABLE_COEFFICIENTS)}), got {len(self.splines)}")
        for f, (t, c, k) in zip(TABLE_COEFFICIENTS, self.splines):
            if not 1 <= k <= 5 or len(t) < 2 * (k + 1) or len(c) < len(t) - k - 1:
                raise ValueError(f"bearing table {self.name!r}: {f} is not a B-spline (t, c, k)")
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(c))):
                raise ValueError(f"bearing table {self.name!r}: {f} has non-finite knots or coefficients")

    def at(self, speed: float) -> Bearing:
        """The :class:`Bearing` of this table at spin speed ``speed`` (rad/s); no range warning."""
        from scipy.interpolate import splev

        speed = float(speed)
        if not math.isfinite(speed):
            raise ValueError(f"speed must be finite, got {speed!r}")
        vals = {f: float(splev(speed, (np.asarray(t), np.asarray(c), k), ext=0))
                for f, (t, c, k) in zip(TABLE_COEFFICIENTS, self.splines)}
        return Bearing(node=self.node, name=self.name, link=self.link, **vals)

    def is_isotropic(self) -> bool:
        """True when ``kxx, kyy`` and ``cxx, cyy`` share one spline and the cross-coupled ones are 0
        (then the bearing is isotropic at every speed)."""
        sp = dict(zip(TABLE_COEFFICIENTS, self.splines))
        return (sp["kxx"] == sp["kyy"] and sp["cxx"] == sp["cyy"]
                and all(not any(sp[f][1]) for f in ("kxy", "kyx", "cxy", "cyx")))

    def outside(self, speeds) -> bool:
        """True when some of ``speeds`` (rad/s) lie outside the table's ``[min, max]``."""
        w = np.asarray(speeds, dtype=float)
        return bool(np.any(w < self.speeds[0]) or np.any(w > self.speeds[-1]))


def warn_if_extrapolated(tables: Sequence[BearingTable], speeds) -> None:
    """``warnings.warn`` once when ``speeds`` (rad/s) leave the range of any of the ``tables``."""
    out = [t for t in tables if t.outside(speeds)]
    if out:
        names = ", ".join(f"{t.name or 'node ' + str(t.node)} [{t.speeds[0]:g}, {t.speeds[-1]:g}] rad/s"
                          for t in out)
        w = np.asarray(speeds, dtype=float)
        warnings.warn(f"extrapolating bearing coefficients beyond their tables ({names}) at speeds "
                      f"{w.min():g}..{w.max():g} rad/s", stacklevel=3)


class RotorMatrices(eqx.Module):
    """Global lateral matrices, DOF order ``[x, y, rx, ry]`` per node.

    ``M q'' + (C + Omega G) q' + K q = f``; all arrays ``(4 n, 4 n)``.
    """

    M: jax.Array
    K: jax.Array
    C: jax.Array
    G: jax.Array


class Rotor(eqx.Module):
    """A rotor: consecutive shaft sections (left to right), disks, bearings.

    Parameters
    ----------
    sections : sequence of ShaftSection
        Node 0 is the left end; a section of ``n_elements`` elements adds
        ``n_elements`` nodes.
    material : Material or None
        Default material of sections whose ``material`` is ``None``.
    disks : sequence of Disk
        Lumped masses/inertias (also used for point masses).
    bearings : sequence of Bearing
        Supports. With none the rotor is free-free.
    beam : str, default "timoshenko"
        Beam theory, see :data:`rotorjax.fem.BEAM_THEORIES` (static).
    name : str
        Label (static).
    node_names : sequence of str or None
        Optional node labels (e.g. ANSYS node numbers), one per node.
    bearing_tables : sequence of BearingTable
        Supports whose coefficients depend on the spin speed (static tables). The analyses at
        a spin speed evaluate them there (:meth:`at_speed`); :meth:`planar_matrices` and
        :meth:`matrices` (which have no speed) refuse a rotor with tables and supports.
    shaft_gyroscopic : bool, default True
        ``False`` leaves the shaft's distributed gyroscopic matrix (``rho I_p`` of the Rayleigh
        and Timoshenko elements) out of ``R`` and ``G``, keeping its rotary inertia in ``M``
        (ROSS' ``gyroscopic=False``); the disks keep theirs (static).
    layers : sequence of ShaftLayer
        Further beam elements on the nodes of shaft elements (sleeves); their matrices add to
        the element's. They take the rotor's default material when theirs is ``None``.
    support_nodes : sequence of SupportNode
        Nodes off the shaft (``x, y`` only), numbered ``n_nodes, n_nodes + 1, ...`` for the
        bearings' ``node`` and ``link``; each must be tied to some bearing. Their DOF follow the
        shaft's in every matrix; with ``supports=False`` (free-free) they are left out with the
        bearings.
    """

    sections: tuple = eqx.field(converter=tuple)
    material: Optional[Material] = None
    disks: tuple = eqx.field(default=(), converter=tuple)
    bearings: tuple = eqx.field(default=(), converter=tuple)
    beam: str = eqx.field(default="timoshenko", static=True, converter=check_beam)
    name: str = eqx.field(default="rotor", static=True)
    node_names: Optional[tuple] = eqx.field(
        default=None,
        static=True,
        converter=lambda v: None if v is None else tuple(str(s) for s in v),
    )
    bearing_tables: tuple = eqx.field(default=(), converter=tuple)
    shaft_gyroscopic: bool = eqx.field(default=True, static=True, converter=bool)
    layers: tuple = eqx.field(default=(), converter=tuple)
    support_nodes: tuple = eqx.field(default=(), converter=tuple)

    def __check_init__(self):
        if len(self.sections) == 0:
            raise ValueError("rotor needs at least one shaft section")
        if self.material is not None and not isinstance(self.material, Material):
            raise ValueError(f"material must be a Material, got {self.material!r}")
        for i, s in enumerate(self.sections):
            if not isinstance(s, ShaftSection):
                raise ValueError(f"shaft[{i}] must be a ShaftSection, got {s!r}")
            if s.material is None and self.material is None:
                raise ValueError(
                    f"shaft[{i}] has no material and the rotor has no default material"
                )
        for i, lay in enumerate(self.layers):
            if not isinstance(lay, ShaftLayer):
                raise ValueError(f"layers[{i}] must be a ShaftLayer, got {lay!r}")
            if lay.element >= self.n_elements:
                raise ValueError(f"layers[{i}].element = {lay.element} is out of range 0..{self.n_elements - 1}")
            if lay.section.material is None and self.material is None:
                raise ValueError(f"layers[{i}] has no material and the rotor has no default material")
        n = self.n_nodes
        for i, sn in enumerate(self.support_nodes):
            if not isinstance(sn, SupportNode):
                raise ValueError(f"support_nodes[{i}] must be a SupportNode, got {sn!r}")
        n_all = n + len(self.support_nodes)
        for kind, items, cls in (("disk", self.disks, Disk), ("bearing", self.bearings, Bearing),
                                 ("bearing_tables", self.bearing_tables, BearingTable)):
            top = n if cls is Disk else n_all
            for i, d in enumerate(items):
                if not isinstance(d, cls):
                    raise ValueError(f"{kind}[{i}] must be a {cls.__name__}, got {d!r}")
                if d.node >= top:
                    raise ValueError(
                        f"{kind}[{i}].node = {d.node} is out of range 0..{top - 1}"
                    )
                if cls is not Disk and d.link is not None and d.link >= n_all:
                    raise ValueError(f"{kind}[{i}].link = {d.link} is out of range 0..{n_all - 1}")
        if self.support_nodes:
            tied = {k for b in self.bearings + self.bearing_tables for k in (b.node, b.link) if k is not None}
            for j in range(len(self.support_nodes)):
                if n + j not in tied:
                    raise ValueError(f"support_nodes[{j}] (node {n + j}) is tied to no bearing")
        if self.node_names is not None:
            if len(self.node_names) != n:
                raise ValueError(
                    f"node_names has {len(self.node_names)} entries, rotor has {n} nodes"
                )
            if len(set(self.node_names)) != n:
                raise ValueError("node_names must be unique")

    # ------------------------------------------------------------ topology
    @property
    def n_elements(self) -> int:
        """Total number of beam elements."""
        return sum(s.n_elements for s in self.sections)

    @property
    def n_nodes(self) -> int:
        """Number of nodes (``n_elements + 1``)."""
        return self.n_elements + 1

    @property
    def n_support_nodes(self) -> int:
        """Number of support nodes (:attr:`support_nodes`)."""
        return len(self.support_nodes)

    @property
    def n_dof(self) -> int:
        """Number of lateral DOF, ``4 * n_nodes + 2 * n_support_nodes``."""
        return 4 * self.n_nodes + 2 * len(self.support_nodes)

    def planar_index(self, node: int) -> int:
        """Index of the displacement ``w`` of a node (shaft or support) in the planar matrices:
        ``2 node`` on the shaft, ``2 n_nodes + j`` for support node ``j`` (node ``n_nodes + j``)."""
        n = self.n_nodes
        return 2 * node if node < n else 2 * n + (node - n)

    def lateral_index(self, node: int) -> int:
        """Index of ``x`` of a node (shaft or support) in the lateral matrices (``y`` follows):
        ``4 node`` on the shaft, ``4 n_nodes + 2 j`` for support node ``j``."""
        n = self.n_nodes
        return 4 * node if node < n else 4 * n + 2 * (node - n)

    def names(self) -> tuple:
        """Node labels (``node_names`` or ``"0", "1", ...``)."""
        if self.node_names is not None:
            return self.node_names
        return tuple(str(i) for i in range(self.n_nodes))

    def node_index(self, node: Union[int, str]) -> int:
        """0-based index of a node given by index (int) or name (str)."""
        if isinstance(node, str):
            names = self.names()
            if node not in names:
                raise ValueError(f"no node named {node!r}")
            return names.index(node)
        _check_int("node", node, 0)
        if node >= self.n_nodes:
            raise ValueError(f"node = {node} is out of range 0..{self.n_nodes - 1}")
        return int(node)

    def dof(self, node: Union[int, str], which: str) -> int:
        """Global DOF index of ``which`` in ``("x", "y", "rx", "ry")`` at a node."""
        if which not in DOF_NAMES:
            raise ValueError(f"which must be one of {DOF_NAMES}, got {which!r}")
        return 4 * self.node_index(node) + DOF_NAMES.index(which)

    def node_positions(self) -> jax.Array:
        """Axial node coordinates ``z`` (m), shape ``(n_nodes,)``."""
        return _positions(
            tuple(s.length / s.n_elements for s in self.sections),
            tuple(s.n_elements for s in self.sections),
        )

    def at_speed(self, speed: float, warn: bool = True) -> "Rotor":
        """This rotor with its :attr:`bearing_tables` evaluated at spin speed ``speed`` (rad/s).

        The tables become constant :class:`Bearing` entries appended to :attr:`bearings`; a rotor
        without tables is returned as it is. With ``warn`` a speed outside a table's range
        gives a ``UserWarning`` (the coefficients are extrapolated there).
        """
        if not self.bearing_tables:
            return self
        speed = float(speed)
        if not math.isfinite(speed):
            raise ValueError(f"speed must be finite, got {speed!r}")
        if warn:
            warn_if_extrapolated(self.bearing_tables, [speed])
        return dataclasses.replace(
            self, bearings=self.bearings + tuple(t.at(speed) for t in self.bearing_tables), bearing_tables=())

    def _require_constant_bearings(self, supports: bool) -> None:
        if supports and self.bearing_tables:
            raise ValueError(
                f"the rotor has {len(self.bearing_tables)} speed-dependent bearing(s) (bearing_tables): "
                "evaluate them at a spin speed first, rotor.at_speed(speed)")

    def with_beam(self, beam: str) -> "Rotor":
        """Copy of this rotor using another beam theory."""
        return dataclasses.replace(self, beam=check_beam(beam))

    def _section_material(self, s: ShaftSection) -> Material:
        return s.material if s.material is not None else self.material

    def total_mass(self):
        """Total mass (shaft plus disks), kg; the support nodes' masses are not the rotor's."""
        m = 0.0
        for s in self.sections:
            A, _, _ = s.section_properties(self._section_material(s))
            m = m + self._section_material(s).rho * A * s.length
        for lay in self.layers:
            A, _, _ = lay.section.section_properties(self._section_material(lay.section))
            m = m + self._section_material(lay.section).rho * A * lay.section.length
        for d in self.disks:
            m = m + d.mass
        return m

    # ------------------------------------------------------------ assembly
    def _assembly_inputs(self):
        """Per-section and lumped parameters (pytrees of scalars) for assembly."""
        cols = [[] for _ in range(7)]
        for s in self.sections + tuple(lay.section for lay in self.layers):
            mat = self._section_material(s)
            A, I, kappa = s.section_properties(mat)
            vals = (s.length / s.n_elements, mat.E, mat.G, mat.rho, A, I, kappa)
            for c, v in zip(cols, vals):
                c.append(v)
        sec = tuple(tuple(c) for c in cols)
        disks = tuple((d.mass, d.Id, d.Ip) for d in self.disks)
        static = dict(
            repeats=tuple(s.n_elements for s in self.sections) + (1,) * len(self.layers),
            beam=self.beam,
            element_nodes=tuple(range(self.n_elements)) + tuple(lay.element for lay in self.layers),
            disk_nodes=tuple(d.node for d in self.disks),
            shaft_gyroscopic=self.shaft_gyroscopic,
        )
        return sec, disks, static

    def _support_inputs(self, supports: bool, plane: str):
        """Planar DOF of the bearings (``-1`` link: the ground), their ``(k, c)`` in ``plane`` and
        the support nodes' masses; no support nodes and no bearings without ``supports``."""
        brg = self.bearings if supports else ()
        kc = tuple((b.kxx, b.cxx) if plane == "x" else (b.kyy, b.cyy) for b in brg)
        dofs = tuple(self.planar_index(b.node) for b in brg)
        links = tuple(-1 if b.link is None else self.planar_index(b.link) for b in brg)
        masses = tuple(sn.mass for sn in self.support_nodes) if supports else ()
        return kc, dofs, links, masses

    def planar_matrices(self, plane: str = "x", supports: bool = True):
        """Planar matrices, DOF ``[w_i, theta_i]`` per node (``theta`` ~ ``dw/dz``).

        Parameters
        ----------
        plane : {"x", "y"}
            Which bearing coefficients to use (``kxx, cxx`` or ``kyy, cyy``).
            Mass, beam stiffness and ``R`` are the same in both planes.
        supports : bool
            Include bearing stiffness and damping (False: free-free).

        Returns
        -------
        M, K, C, R : (2 n + ns, 2 n + ns) arrays
            Mass, stiffness, damping and polar rotary-inertia matrix (``ns`` support
            nodes' ``w`` after the shaft's, none without ``supports``). ``R``
            holds ``Ip`` of the disks and ``rho Ip`` of the shaft; the lateral
            gyroscopic matrix is ``G = Px^T R Py - Py^T R Px`` where ``Px q =
            [x, ry]`` and ``Py q = [y, -rx]`` per node.
        """
        if plane not in ("x", "y"):
            raise ValueError(f"plane must be 'x' or 'y', got {plane!r}")
        self._require_constant_bearings(supports)
        sec, disks, static = self._assembly_inputs()
        kc, dofs, links, masses = self._support_inputs(supports, plane)
        if not masses and all(k < 0 for k in links):  # shaft and grounded bearings only
            return _assemble_planar(sec, disks, kc, bearing_nodes=tuple(d // 2 for d in dofs), **static)
        return _assemble_planar(sec, disks, kc, bearing_nodes=(), support_masses=masses, bearing_dofs=dofs,
                                bearing_links=links, **static)

    def matrices(self, supports: bool = True) -> RotorMatrices:
        """Global lateral matrices ``M, K, C, G``, each ``(4 n + 2 ns, 4 n + 2 ns)``.

        DOF order ``[x, y, rx, ry]`` per shaft node, then ``[x, y]`` per support node (none
        without ``supports``), see the module docstring.
        """
        Mx, Kx, Cx, R = self.planar_matrices("x", supports)
        _, Ky, Cy, _ = self.planar_matrices("y", supports)
        ns = self.n_support_nodes if supports else 0
        M, K, C, G = _lateral(Mx, Kx, Ky, Cx, Cy, R) if ns == 0 else _lateral(Mx, Kx, Ky, Cx, Cy, R, ns)
        cross = [b for b in self.bearings if b.is_cross_coupled()] if supports else []
        if cross:
            if all(b.link is None for b in cross):
                ix = np.asarray([4 * b.node for b in cross])
                kxy, kyx, cxy, cyx = (
                    jnp.stack([jnp.asarray(getattr(b, f), dtype=float) for b in cross])
                    for f in ("kxy", "kyx", "cxy", "cyx")
                )
                K = K.at[ix, ix + 1].add(kxy).at[ix + 1, ix].add(kyx)
                C = C.at[ix, ix + 1].add(cxy).at[ix + 1, ix].add(cyx)
            else:
                for f, (p, q), A in (("kxy", (0, 1), "K"), ("kyx", (1, 0), "K"), ("cxy", (0, 1), "C"),
                                     ("cyx", (1, 0), "C")):
                    r, c, sgn, owner = cross_entries(self, cross, p, q)
                    v = jnp.asarray(sgn) * jnp.stack([jnp.asarray(getattr(cross[o], f), dtype=float) for o in owner])
                    if A == "K":
                        K = K.at[r, c].add(v)
                    else:
                        C = C.at[r, c].add(v)
        return RotorMatrices(M=M, K=K, C=C, G=G)

    def massless_dofs(self, supports: bool = True) -> np.ndarray:
        """Planar DOF indices (``[w_i, theta_i]`` numbering) that carry no mass.

        Decided from the description (a traced density counts as nonzero): a
        translation is massless when no adjacent element has density and no
        disk at the node has mass; a rotation additionally needs no disk ``Id``
        and (unless Euler-Bernoulli with zero density) no adjacent shaft mass.
        With ``supports`` the support nodes of zero mass follow (index ``2 n + j``);
        without, the support nodes are not in the planar matrices.
        """
        n = self.n_nodes
        has_w = np.zeros(n, bool)
        has_t = np.zeros(n, bool)
        e = 0
        for s in self.sections:
            dense = not _is_zero(self._section_material(s).rho)
            for _ in range(s.n_elements):
                if dense:
                    has_w[e] = has_w[e + 1] = True
                    has_t[e] = has_t[e + 1] = True
                e += 1
        for lay in self.layers:
            if not _is_zero(self._section_material(lay.section).rho):
                has_w[lay.element] = has_w[lay.element + 1] = True
                has_t[lay.element] = has_t[lay.element + 1] = True
        for d in self.disks:
            if not _is_zero(d.mass):
                has_w[d.node] = True
            if not _is_zero(d.Id):
                has_t[d.node] = True
        flags = np.stack([~has_w, ~has_t], axis=1).ravel()
        if supports and self.support_nodes:
            flags = np.concatenate([flags, [_is_zero(sn.mass) for sn in self.support_nodes]])
        return np.nonzero(flags)[0]

    def is_isotropic(self) -> bool:
        """True when every bearing has ``kxx == kyy``, ``cxx == cyy`` and no cross-coupling."""
        for b in self.bearings:
            if b.is_cross_coupled():
                return False
            for a, c in ((b.kxx, b.kyy), (b.cxx, b.cyy)):
                if a is c:
                    continue
                va, vc = _concrete(a), _concrete(c)
                if va is None or vc is None or va != vc:
                    return False
        return True


def cross_entries(rotor, bearings, p: int, q: int):
    """Lateral entries of the ``(p, q)`` coefficient (0: ``x``, 1: ``y``; e.g. ``kxy`` is ``(0, 1)``)
    of ``bearings``: rows, columns, signs and the index of the bearing in ``bearings`` of each; a
    linked bearing acts on the relative motion of its two nodes."""
    rows, cols, sgn, owner = [], [], [], []
    for o, b in enumerate(bearings):
        a = rotor.lateral_index(b.node)
        pairs = [(a, a, 1.0)]
        if b.link is not None:
            lk = rotor.lateral_index(b.link)
            pairs += [(lk, lk, 1.0), (a, lk, -1.0), (lk, a, -1.0)]
        for i, j, s in pairs:
            rows.append(i + p)
            cols.append(j + q)
            sgn.append(s)
            owner.append(o)
    return np.asarray(rows, dtype=int), np.asarray(cols, dtype=int), np.asarray(sgn), owner


@functools.partial(
    jax.jit, static_argnames=("repeats", "beam", "disk_nodes", "bearing_nodes", "shaft_gyroscopic",
                              "element_nodes", "bearing_dofs", "bearing_links")
)
def _assemble_planar(sec, disks, kc, *, repeats, beam, disk_nodes, bearing_nodes, shaft_gyroscopic=True,
                     element_nodes, support_masses=(), bearing_dofs=(), bearing_links=()):
    """Planar ``M, K, C, R``: shaft elements, disks, and bearings either grounded at the nodes
    ``bearing_nodes`` or (``bearing_dofs``, ``bearing_links``: planar DOF, ``-1`` the ground) with
    support nodes of masses ``support_masses`` after the shaft DOF."""
    n = max(element_nodes) + 2
    Ke, Me, Re = _element_arrays(sec, repeats, beam)
    idx = 2 * np.asarray(element_nodes)[:, None] + np.arange(4)[None, :]
    rows, cols = idx[:, :, None], idx[:, None, :]
    N = 2 * n + len(support_masses)
    z = jnp.zeros((N, N))
    K = z.at[rows, cols].add(Ke)
    M = z.at[rows, cols].add(Me)
    R = z.at[rows, cols].add(Re) if shaft_gyroscopic else z
    C = z
    if disk_nodes:
        dn = np.asarray(disk_nodes)
        d = jnp.stack([jnp.stack([jnp.asarray(v, dtype=float) for v in row]) for row in disks])
        M = M.at[2 * dn, 2 * dn].add(d[:, 0]).at[2 * dn + 1, 2 * dn + 1].add(d[:, 1])
        R = R.at[2 * dn + 1, 2 * dn + 1].add(d[:, 2])
    if bearing_nodes:
        bn = np.asarray(bearing_nodes)
        b = jnp.stack([jnp.stack([jnp.asarray(v, dtype=float) for v in row]) for row in kc])
        K = K.at[2 * bn, 2 * bn].add(b[:, 0])
        C = C.at[2 * bn, 2 * bn].add(b[:, 1])
    if support_masses:
        sn = 2 * n + np.arange(len(support_masses))
        M = M.at[sn, sn].add(jnp.stack([jnp.asarray(v, dtype=float) for v in support_masses]))
    if bearing_dofs:
        b = jnp.stack([jnp.stack([jnp.asarray(v, dtype=float) for v in row]) for row in kc])
        a, lk = np.asarray(bearing_dofs), np.asarray(bearing_links)
        K = K.at[a, a].add(b[:, 0])
        C = C.at[a, a].add(b[:, 1])
        on = lk >= 0
        if on.any():
            a, lk, b = a[on], lk[on], b[np.nonzero(on)[0]]
            for i, j, s in ((lk, lk, 1.0), (a, lk, -1.0), (lk, a, -1.0)):
                K = K.at[i, j].add(s * b[:, 0])
                C = C.at[i, j].add(s * b[:, 1])
    return M, K, C, R


def _element_arrays(sec, repeats, beam):
    """Planar element matrices ``K, M, R`` of every element, each ``(n_el, 4, 4)``."""
    n_el = sum(repeats)
    rep = np.asarray(repeats)
    params = [
        jnp.repeat(jnp.stack([jnp.asarray(v, dtype=float) for v in col]), rep, total_repeat_length=n_el)
        for col in sec
    ]
    return planar_element_matrices(*params, beam)


_element_matrices = jax.jit(_element_arrays, static_argnums=(1, 2))


@functools.partial(jax.jit, static_argnums=1)
def _positions(lengths, repeats):
    n_el = sum(repeats)
    le = jnp.repeat(
        jnp.stack([jnp.asarray(v, dtype=float) for v in lengths]),
        np.asarray(repeats),
        total_repeat_length=n_el,
    )
    return jnp.concatenate([jnp.zeros(1), jnp.cumsum(le)])


@functools.partial(jax.jit, static_argnums=6)
def _lateral(Mx, Kx, Ky, Cx, Cy, R, n_support=0):
    n = (Mx.shape[0] - n_support) // 2
    ix, iy, sy = _plane_maps(n, n_support)
    S = sy[:, None] * sy[None, :]
    N = 4 * n + 2 * n_support
    z = jnp.zeros((N, N))

    def place(A, B):
        return z.at[ix[:, None], ix[None, :]].set(A).at[iy[:, None], iy[None, :]].set(B * S)

    Gxy = z.at[ix[:, None], iy[None, :]].set(R * sy[None, :])
    return place(Mx, Mx), place(Kx, Ky), place(Cx, Cy), Gxy - Gxy.T


def _plane_maps(n: int, n_support: int = 0):
    """Index maps planar -> lateral: x-plane ``[x, ry]``, y-plane ``[y, rx]`` per shaft node, then
    ``x``, ``y`` of each of ``n_support`` support nodes.

    Returns ``ix, iy`` (length ``2 n + n_support`` lateral indices) and the sign vector
    ``sy`` with ``theta_y = sy * rx`` (i.e. ``[1, -1, 1, -1, ..., 1, 1, ...]``).
    """
    base = 4 * np.arange(n)
    ix = np.stack([base + 0, base + 3], axis=1).ravel()
    iy = np.stack([base + 1, base + 2], axis=1).ravel()
    sy = np.tile(np.array([1.0, -1.0]), n)
    if n_support:
        sup = 4 * n + 2 * np.arange(n_support)
        ix, iy = np.concatenate([ix, sup]), np.concatenate([iy, sup + 1])
        sy = np.concatenate([sy, np.ones(n_support)])
    return ix, iy, sy
