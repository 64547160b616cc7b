"""Undamped critical-speed map: natural frequencies against support stiffness.

The map (as ROSS' ``run_ucs`` computes it, and the classic chart of API 684 sec. 2.3) replaces
every support of the rotor by an isotropic, undamped spring of the same stiffness ``k`` and
solves the non-rotating, undamped eigenproblem

    ``(K_shaft + k sum_b e_b e_b^T) v = omega^2 M v``            (UCS.1)

in one bending plane (both planes are the same for an isotropic spring; each ``omega`` is a
double lateral eigenvalue). The critical speeds ``omega_i(k)`` rise from the free-free rigid
modes (``k -> 0``) to those of the shaft on pinned supports (``k -> inf``).

The actual bearings enter as lines ``k = k_b(Omega)`` (their direct stiffnesses ``kxx`` and
``kyy`` against the speed: vertical lines for constant coefficients). Where a line crosses a
curve, the critical speed on that bearing's stiffness is ``Omega`` solving

    ``Omega = omega_i(k_b(Omega))``                                  (UCS.2)

(every support at ``k_b(Omega)``, as in the chart). :func:`ucs_map` solves (UCS.2) exactly
(one eigenproblem for a constant bearing; Brent's method on ``omega_i(k_b(Omega)) - Omega``
for a speed-dependent one) instead of intersecting the polylines of the grid.

:func:`ucs_critical_speeds` is the batched, differentiable core: a :func:`jax.vmap` over
the stiffness grid of :func:`rotorjax.fem.planar_modes`, so ``jax.grad`` and ``jax.jacfwd``
go through it (with respect to ``k`` and the rotor's float parameters).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np

from ._modal import planar_modes
from ._rotor import Bearing, BearingTable, Rotor

__all__ = ["BearingLine", "UCSIntersection", "UCSMap", "bearing_nodes", "ucs_critical_speeds", "ucs_map"]


def bearing_nodes(rotor: Rotor) -> tuple:
    """The nodes of the rotor's supports (:attr:`Rotor.bearings`, then :attr:`Rotor.bearing_tables`; a linked bearing counts at its shaft node),
    one entry per support (a node with two supports appears twice)."""
    return tuple(int(b.node) for b in rotor.bearings) + tuple(int(t.node) for t in rotor.bearing_tables)


def _spring_nodes(rotor: Rotor, nodes) -> tuple:
    if not isinstance(rotor, Rotor):
        raise ValueError(f"rotor must be a rotorjax.fem.Rotor, got {type(rotor).__name__}")
    if nodes is None:
        out = bearing_nodes(rotor)
        if not out:
            raise ValueError("the rotor has no bearings: give the spring nodes (nodes=...)")
        return out
    if isinstance(nodes, (int, str)):
        nodes = (nodes,)
    out = tuple(rotor.node_index(n) for n in nodes)
    if not out:
        raise ValueError("nodes must name at least one node")
    return out


def _check_modes(n_modes, rotor: Rotor) -> int:
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ValueError(f"n_modes must be an integer >= 1, got {n_modes!r}")
    n_max = 2 * rotor.n_nodes - len(rotor.massless_dofs())
    if n_modes > n_max:
        raise ValueError(f"n_modes = {n_modes} exceeds the {n_max} planar modes of the rotor")
    return int(n_modes)


def _stiffness_grid(stiffness) -> np.ndarray:
    k = np.asarray(stiffness, dtype=float)
    if k.ndim == 0:
        k = k[None]
    if k.ndim != 1 or k.size == 0:
        raise ValueError(f"stiffness must be a 1-D array of N/m values, got shape {k.shape}")
    if not np.all(np.isfinite(k)) or not np.all(k > 0):
        raise ValueError("stiffness must be finite and > 0 (N/m)")
    return k


def _spring_rotor(bare: Rotor, nodes: tuple, k) -> Rotor:
    return dataclasses.replace(bare, bearings=tuple(Bearing(node=n, kxx=k, kyy=k) for n in nodes))


def ucs_critical_speeds(rotor: Rotor, stiffness, n_modes: int = 4, nodes=None) -> jax.Array:
    """Undamped critical speeds ``omega_i(k)`` (rad/s) of (UCS.1), batched over ``k``.

    Parameters
    ----------
    rotor : Rotor
        Its shaft, layers and disks are used; its bearings and bearing tables are replaced.
    stiffness : (n_k,) array
        Spring stiffness ``k``, N/m (> 0), the same at every spring node. May be a JAX array
        (traced: differentiable, e.g. ``jax.jacfwd``).
    n_modes : int
        Critical speeds kept per stiffness, the lowest first.
    nodes : sequence of int or str, optional
        Nodes carrying a spring; default :func:`bearing_nodes` (one spring per bearing).

    Returns
    -------
    (n_k, n_modes) array
        ``omega_i(k)``, rad/s, ascending along the last axis.
    """
    n_modes = _check_modes(n_modes, rotor)
    nodes = _spring_nodes(rotor, nodes)
    if not isinstance(stiffness, jax.core.Tracer):
        stiffness = _stiffness_grid(stiffness)
    bare = dataclasses.replace(rotor, bearings=(), bearing_tables=())

    def one(k):
        return planar_modes(_spring_rotor(bare, nodes, k), n_modes, plane="x").omega

    return jax.vmap(one)(jnp.atleast_1d(jnp.asarray(stiffness, dtype=float)))


@dataclasses.dataclass(frozen=True)
class BearingLine:
    """The direct stiffness of one actual bearing against speed, a line of the map.

    Attributes
    ----------
    bearing : int
        Index among :func:`bearing_nodes` (bearings, then bearing tables).
    name : str
        The bearing's label.
    node : int
    coefficient : str
        ``"kxx"`` or ``"kyy"``.
    speeds : (n,) float
        Speeds, rad/s.
    stiffness : (n,) float
        The coefficient at those speeds, N/m (constant for a :class:`Bearing`).
    """

    bearing: int
    name: str
    node: int
    coefficient: str
    speeds: np.ndarray
    stiffness: np.ndarray


@dataclasses.dataclass(frozen=True)
class UCSIntersection:
    """A critical speed on an actual bearing's stiffness: a solution of (UCS.2).

    Attributes
    ----------
    bearing, name, node, coefficient : as :class:`BearingLine`.
    mode : int
        0-based index of the critical-speed curve.
    speed : float
        ``Omega``, rad/s.
    stiffness : float
        ``k_b(Omega)``, N/m.
    """

    bearing: int
    name: str
    node: int
    coefficient: str
    mode: int
    speed: float
    stiffness: float


@dataclasses.dataclass(frozen=True)
class UCSMap:
    """Undamped critical-speed map (NumPy arrays), see :func:`ucs_map`.

    Attributes
    ----------
    stiffness : (n_k,) float
        Spring stiffness, N/m.
    critical_speeds : (n_k, n_modes) float
        ``omega_i(k)``, rad/s.
    nodes : tuple of int
        The spring nodes.
    lines : tuple of BearingLine
    intersections : tuple of UCSIntersection
    """

    stiffness: np.ndarray
    critical_speeds: np.ndarray
    nodes: tuple
    lines: tuple
    intersections: tuple

    @property
    def n_modes(self) -> int:
        """Number of critical-speed curves."""
        return int(self.critical_speeds.shape[1])


def _coefficient(b, c: str, w: float) -> float:
    """Coefficient ``c`` of a support at speed ``w`` (a table evaluated there, no range warning)."""
    return float(getattr(b.at(w) if isinstance(b, BearingTable) else b, c))


def _same(values_a, values_b) -> bool:
    return bool(np.array_equal(np.asarray(values_a), np.asarray(values_b)))


def ucs_map(
    rotor: Rotor,
    stiffness,
    n_modes: int = 4,
    nodes=None,
    line_speeds=None,
) -> UCSMap:
    """Undamped critical-speed map (UCS.1) and its crossings (UCS.2) with the actual bearings.

    Parameters
    ----------
    rotor : Rotor
        Its shaft, layers and disks make the map; its bearings (and tables) give the lines.
    stiffness : (n_k,) array
        Spring stiffness grid, N/m (> 0), e.g. ``np.logspace(6, 9, 30)``.
    n_modes : int
        Critical-speed curves (the lowest).
    nodes : sequence of int or str, optional
        Spring nodes; default one per bearing (:func:`bearing_nodes`). ROSS' ``run_ucs`` leaves
        its seals out: give the bearing nodes alone to compare.
    line_speeds : (n,) array, optional
        Speeds (rad/s, >= 0) at which the bearing lines are drawn and (for speed-dependent
        bearings) the crossings searched (bracketed on this grid, then solved exactly).
        Default: a table's own speeds; for constant bearings ten speeds from 0.9 of the lowest
        to 1.1 of the highest critical speed of the map (ROSS' choice).

    Returns
    -------
    UCSMap
        The grid, the curves ``(n_k, n_modes)``, the lines of each bearing's ``kxx`` (and
        ``kyy`` where it differs) and every crossing found. A line where the coefficient is not
        positive has no crossing there (a spring of ``k <= 0`` is no point of the map).
    """
    n_modes = _check_modes(n_modes, rotor)
    nodes = _spring_nodes(rotor, nodes)
    k = _stiffness_grid(stiffness)
    if line_speeds is not None:
        line_speeds = np.asarray(line_speeds, dtype=float).ravel()
        if line_speeds.size < 2 or not np.all(np.isfinite(line_speeds)) or np.any(line_speeds < 0) \
                or np.any(np.diff(line_speeds) <= 0):
            raise ValueError("line_speeds must be >= 2 finite, increasing speeds >= 0 (rad/s)")
    batch = k.size

    def omega_at(ks) -> np.ndarray:
        """omega_i at the stiffnesses ``ks`` (m,), (m, n_modes); batches of the grid's size (one compiled
        program for the grid and every later evaluation)."""
        ks = np.asarray(ks, dtype=float).ravel()
        out = []
        for j in range(0, ks.size, batch):
            chunk = ks[j:j + batch]
            pad = np.concatenate([chunk, np.full(batch - chunk.size, chunk[-1])])
            out.append(np.asarray(ucs_critical_speeds(rotor, pad, n_modes, nodes))[: chunk.size])
        return np.concatenate(out) if out else np.zeros((0, n_modes))

    wn = omega_at(k)
    supports = tuple(rotor.bearings) + tuple(rotor.bearing_tables)
    lines, crossings, seen = [], [], []
    lo, hi = float(np.min(wn)), float(np.max(wn))
    default = np.linspace(lo - 0.1 * lo, hi + 0.1 * lo, 10)
    for i, b in enumerate(supports):
        table = isinstance(b, BearingTable)
        speeds = line_speeds if line_speeds is not None else (np.asarray(b.speeds) if table else default)
        values = {c: np.array([_coefficient(b, c, w) for w in speeds]) for c in ("kxx", "kyy")}
        coeffs = ("kxx",) if _same(values["kxx"], values["kyy"]) else ("kxx", "kyy")
        for c in coeffs:
            lines.append(BearingLine(i, b.name, int(b.node), c, np.asarray(speeds), values[c]))
            key = (table, tuple(speeds), tuple(values[c]))
            if key in seen:  # the same line as an earlier bearing's: the same crossings
                continue
            seen.append(key)
            if not table:
                kb = values[c][0]
                if kb > 0:
                    for m, w in enumerate(omega_at([kb])[0]):
                        crossings.append(UCSIntersection(i, b.name, int(b.node), c, m, float(w), float(kb)))
                continue
            crossings += _table_crossings(b, i, c, np.asarray(speeds, dtype=float), omega_at, n_modes)
    return UCSMap(stiffness=k, critical_speeds=wn, nodes=nodes, lines=tuple(lines), intersections=tuple(crossings))


def _table_crossings(b, i, c, speeds, omega_at, n_modes) -> list:
    """Solutions of (UCS.2) for coefficient ``c`` of table ``b``: sign changes of
    ``g(w) = omega_m(k_b(w)) - w`` on ``speeds`` (where ``k_b > 0`` at both ends), refined together
    by bisection to the float64 resolution of the speed."""
    kv = np.array([_coefficient(b, c, w) for w in speeds])
    g = np.full((speeds.size, n_modes), np.nan)
    pos = kv > 0
    if pos.any():
        g[pos] = omega_at(kv[pos]) - speeds[pos, None]
    brackets = []  # (mode, lo, hi, g(lo))
    for m in range(n_modes):
        for j in range(speeds.size - 1):
            a, z = g[j, m], g[j + 1, m]
            if np.isfinite(a) and np.isfinite(z) and a * z <= 0 and not (z == 0 and j + 1 < speeds.size - 1):
                brackets.append([m, float(speeds[j]), float(speeds[j + 1]), float(a)])
    if not brackets:
        return []
    br = np.array(brackets)
    mode = br[:, 0].astype(int)
    lo, hi, glo = br[:, 1].copy(), br[:, 2].copy(), br[:, 3].copy()
    ok = np.ones(lo.size, bool)
    for _ in range(200):
        if np.all(hi - lo <= 4 * np.finfo(float).eps * np.maximum(np.abs(hi), 1e-300)):
            break
        mid = 0.5 * (lo + hi)
        km = np.array([_coefficient(b, c, w) for w in mid])
        gm = np.full(mid.size, np.nan)
        good = km > 0
        if good.any():
            gm[good] = omega_at(km[good])[np.arange(mid.size)[good], mode[good]] - mid[good]
        ok &= good
        left = np.where(good, np.sign(gm) == np.sign(glo), True)
        lo, glo = np.where(left, mid, lo), np.where(left, gm, glo)
        hi = np.where(left, hi, mid)
    root = 0.5 * (lo + hi)
    return [UCSIntersection(i, b.name, int(b.node), c, int(m), float(w), _coefficient(b, c, w))
            for m, w, fine in zip(mode, root, ok) if fine]
