"""Modal analysis: planar real modes, complex (gyroscopic) modes (dense).

Real modes
----------
:func:`planar_modes` solves ``K v = omega^2 M v`` in one bending plane (DOF
``[w_i, theta_i]``, ``theta`` the section rotation, ``dw/dz`` without shear)
by Cholesky reduction and :func:`jax.numpy.linalg.eigh`. Mode shapes are mass-normalised,
``V^T M V = I``. Because the ``x``- and ``y``-plane problems of a rotor without
cross-coupled bearings are independent, the lateral (4 DOF per node) real modes
are the union of the two planar sets; solving per plane avoids the exact double
eigenvalues of the lateral problem (and the undefined eigenvector gradients that
come with them).

Massless DOF
------------
Massless beams with lumped masses (as in the thesis' ANSYS model) give a
singular ``M`` wherever a node carries no mass or no diametral inertia. Such DOF
are removed by exact static condensation, ``K_r = K_mm - K_ms K_ss^-1 K_sm``, and
their mode-shape entries are recovered as ``v_s = -K_ss^-1 K_sm v_m``. This is
exact for free vibration provided no damping or gyroscopic term acts on those
DOF (a disk with ``Ip > 0`` but ``Id = 0`` is rejected in the complex analysis).

Rigid-body modes
----------------
For a free-free plane (no bearing stiffness) the two zero-frequency modes are
returned in a canonical, exactly-zero-frequency form: translation ``w = c1``,
and tilt about the (mass) centre ``w = c2 (z - z_c), theta = c2``, mass
normalised, with ``omega = 0``. Numerically, zero eigenvalues come out of order
``sqrt(eps) * omega_max``; the rule used to *flag* rigid-body modes elsewhere is
``|omega| < rigid_tol * omega_max`` with ``rigid_tol = 1e-6``.

Complex modes and whirl
-----------------------
With spin ``Omega`` the system ``M q'' + (C + Omega G) q' + K q = 0`` is solved
in the basis of the real modes (all of them by default, which is exact). For an
isotropic rotor (``kxx == kyy``, ``cxx == cyy`` at every bearing) the complex
coordinate ``p = p_x + i p_y`` (``p_x = [x, ry]``, ``p_y = [y, -rx]`` per node)
obeys ``M p'' + (C - i Omega R) p' + K p = 0`` exactly; an eigenvalue with
``Im s > 0`` is a forward whirl (orbit turning like the spin, from ``+x`` to
``+y``), ``Im s < 0`` a backward whirl. At ``Omega = 0`` each natural frequency
therefore appears twice, once backward and once forward. For anisotropic
rotors the real lateral state-space problem is solved and the whirl is taken
from the sense of the node orbits, ``sum_i -Im(conj(X_i) Y_i)`` (``X, Y`` the
complex amplitudes of ``x, y``): positive forward, negative backward, zero
(straight-line orbits, e.g. anisotropic rotor at rest) ``"planar"``. Whirl is
relative to a positive spin; for ``Omega < 0`` the labels are swapped.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Optional, Sequence, Union

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import solve_triangular

from ._rotor import Rotor, _is_zero, _plane_maps, cross_entries

__all__ = [
    "ComplexModes",
    "PlanarModes",
    "complex_modes",
    "free_free_modes",
    "generalized_eigh",
    "planar_modes",
    "whirl_ratio",
]

RIGID_TOL = 1e-6


def generalized_eigh(K, M, massless: Optional[Sequence[int]] = None):
    """Symmetric generalized eigenproblem ``K v = lam M v``.

    Parameters
    ----------
    K, M : (n, n) arrays
        Symmetric stiffness (may be singular) and mass matrix, positive
        definite on the DOF not listed in ``massless``.
    massless : sequence of int, optional
        DOF with no mass, removed by static condensation (concrete indices).

    Returns
    -------
    lam : (m,) array
        Eigenvalues (``omega^2``, rad^2/s^2), ascending; ``m = n - len(massless)``.
    V : (n, m) array
        Eigenvectors, mass-normalised ``V^T M V = I`` (full DOF, condensed
        entries recovered statically).
    """
    s = tuple(sorted(int(i) for i in (() if massless is None else massless)))
    lam, V, ok = _geneig(jnp.asarray(K, dtype=float), jnp.asarray(M, dtype=float), s)
    if not isinstance(ok, jax.core.Tracer) and not bool(ok):
        raise ValueError(
            "mass matrix is not positive definite (a DOF without mass or inertia "
            "that could not be condensed?)"
        )
    return lam, V


@functools.partial(jax.jit, static_argnums=2)
def _geneig(K, M, massless):
    n = K.shape[0]
    s = np.asarray(massless, dtype=int)
    m = np.setdiff1d(np.arange(n), s)
    if m.size == 0:
        raise ValueError("the model has no mass")
    if s.size:
        Kss = K[np.ix_(s, s)]
        Ksm = K[np.ix_(s, m)]
        X = jnp.linalg.solve(Kss, Ksm)
        Kr = K[np.ix_(m, m)] - Ksm.T @ X
        Mr = M[np.ix_(m, m)]
    else:
        Kr, Mr = K, M
    Mr = 0.5 * (Mr + Mr.T)
    L = jnp.linalg.cholesky(Mr)
    ok = jnp.all(jnp.isfinite(L))
    Y = solve_triangular(L, Kr, lower=True)
    A = solve_triangular(L, Y.T, lower=True)
    A = 0.5 * (A + A.T)
    lam, U = jnp.linalg.eigh(A)
    Vm = solve_triangular(L.T, U, lower=False)
    if s.size:
        V = jnp.zeros((n, m.size), dtype=Vm.dtype).at[m].set(Vm).at[s].set(-X @ Vm)
    else:
        V = Vm
    return lam, V, ok


def _signed_sqrt(lam):
    """``sign(lam) sqrt(|lam|)`` with a finite gradient at 0."""
    a = jnp.abs(lam)
    safe = jnp.where(a > 0, a, 1.0)
    return jnp.where(a > 0, jnp.sign(lam) * jnp.sqrt(safe), 0.0)


class PlanarModes(eqx.Module):
    """Real (non-rotating) modes of one bending plane, mass-normalised.

    Attributes
    ----------
    omega : (nm,) array
        Natural frequencies, rad/s, ascending (rigid-body modes first, exactly
        0 when free-free). A negative value means ``omega^2 < 0`` (unstable
        static divergence, e.g. negative bearing stiffness): ``-sqrt(|omega^2|)``.
    omega_squared : (nm,) array
        Eigenvalues ``omega^2``, rad^2/s^2.
    phi : (n_nodes, nm) array
        Displacement mode shapes ``phi[node, mode]`` (m per sqrt(kg) modal unit).
    psi : (n_nodes, nm) array
        Rotation mode shapes ``psi[node, mode]`` (cross-section rotation in the
        sense of the slope ``dw/dz``, equal to it without shear; ANSYS ``ROTZ``
        for the thesis shaft), rad per modal unit.
    shapes : (2 n_nodes + ns, nm) array
        Full planar vectors ``[w_0, theta_0, w_1, ...]``, then ``w`` of the ``ns`` support
        nodes (:attr:`Rotor.support_nodes`, only with ``supports``); ``shapes.T @ M @
        shapes = I``. ``phi`` and ``psi`` hold the shaft nodes only.
    gamma : (nm, nm) array
        Modal gyroscopic matrix ``shapes.T @ R @ shapes`` (kg m^2 per modal
        unit^2; for lumped inertias ``psi.T @ diag(Ip) @ psi``). In modal
        coordinates ``q_x, q_y`` (same shapes in both planes) the equations are
        ``q_x'' + Omega gamma q_y' + Lambda q_x = phi^T f_x`` and
        ``q_y'' - Omega gamma q_x' + Lambda q_y = phi^T f_y``.
    n_rigid : int
        Number of rigid-body (``|omega| < 1e-6 omega_max``) modes at the front.
    plane : str
        ``"x"`` or ``"y"``.
    node_names : tuple of str
        Node labels (e.g. ANSYS node numbers).
    """

    omega: jax.Array
    omega_squared: jax.Array
    phi: jax.Array
    psi: jax.Array
    shapes: jax.Array
    gamma: jax.Array
    n_rigid: int = eqx.field(static=True)
    plane: str = eqx.field(static=True)
    node_names: tuple = eqx.field(static=True)

    @property
    def n_modes(self) -> int:
        """Number of modes kept."""
        return int(self.omega.shape[0])

    def _index(self, node: Union[int, str]) -> int:
        if isinstance(node, str):
            if node not in self.node_names:
                raise ValueError(f"no node named {node!r}")
            return self.node_names.index(node)
        if not 0 <= int(node) < len(self.node_names):
            raise ValueError(f"node = {node} is out of range 0..{len(self.node_names) - 1}")
        return int(node)

    def phi_at(self, node: Union[int, str]) -> jax.Array:
        """Displacement mode shapes at a node (index or name), shape ``(nm,)``."""
        return self.phi[self._index(node)]

    def psi_at(self, node: Union[int, str]) -> jax.Array:
        """Rotation (slope) mode shapes at a node (index or name), shape ``(nm,)``."""
        return self.psi[self._index(node)]

    def modal_gyroscopic(self) -> jax.Array:
        """Lateral modal gyroscopic matrix ``[[0, gamma], [-gamma, 0]]``, ``(2nm, 2nm)``.

        For the modal coordinates ``[q_x; q_y]``: ``q'' + Omega G_m q' + diag(
        omega^2, omega^2) q = ...``.
        """
        z = jnp.zeros_like(self.gamma)
        return jnp.block([[z, self.gamma], [-self.gamma, z]])


def _plane_is_free(rotor: Rotor, plane: str, supports: bool) -> bool:
    if not supports:
        return True
    if rotor.support_nodes:  # rigid-body modes found numerically
        return False
    key = "kxx" if plane == "x" else "kyy"
    return all(_is_zero(getattr(b, key)) for b in rotor.bearings)


def planar_modes(
    rotor: Rotor,
    n_modes: Optional[int] = None,
    plane: str = "x",
    supports: bool = True,
    rigid_tol: float = RIGID_TOL,
) -> PlanarModes:
    """Real modes of the rotor in one bending plane.

    Parameters
    ----------
    rotor : Rotor
    n_modes : int, optional
        Keep the lowest ``n_modes`` (rigid-body modes included); default all.
    plane : {"x", "y"}
        Bearing coefficients to use (identical results for isotropic rotors).
    supports : bool
        ``False`` ignores the bearings (free-free modes, as the thesis' modal
        AMB model uses).
    rigid_tol : float
        A mode is rigid when ``|omega| < rigid_tol * max |omega|``.

    Returns
    -------
    PlanarModes
        Differentiable with respect to the rotor's float parameters (except
        through degenerate eigenvalues).
    """
    M, K, C, R = rotor.planar_matrices(plane, supports)
    free = _plane_is_free(rotor, plane, supports)
    massless = tuple(int(i) for i in rotor.massless_dofs(supports))
    lam, omega, V, gamma, ok = _planar_core(M, K, R, rotor.node_positions(), massless, free)
    if not isinstance(ok, jax.core.Tracer) and not bool(ok):
        raise ValueError(
            "mass matrix is not positive definite (a DOF without mass or inertia "
            "that could not be condensed?)"
        )
    if free:
        n_rigid = 2
    else:
        n_rigid = 0
        if not isinstance(omega, jax.core.Tracer):
            om = np.abs(np.asarray(omega))
            n_rigid = int(np.sum(om < rigid_tol * om.max()))
    if n_modes is not None:
        if int(n_modes) < 1:
            raise ValueError(f"n_modes must be >= 1, got {n_modes}")
        lam, V, omega = lam[:n_modes], V[:, :n_modes], omega[:n_modes]
        n_rigid = min(n_rigid, int(n_modes))
        gamma = gamma[:n_modes, :n_modes]
    n = rotor.n_nodes
    return PlanarModes(
        omega=omega,
        omega_squared=lam,
        phi=V[0:2 * n:2],
        psi=V[1:2 * n:2],
        shapes=V,
        gamma=gamma,
        n_rigid=n_rigid,
        plane=plane,
        node_names=rotor.names(),
    )


@functools.partial(jax.jit, static_argnums=(4, 5))
def _planar_core(M, K, R, z, massless, free):
    lam, V, ok = _geneig(K, M, massless)
    n = z.shape[0]
    if free:
        t = jnp.zeros(2 * n).at[0::2].set(1.0)
        r0 = jnp.zeros(2 * n).at[0::2].set(z).at[1::2].set(1.0)
        mt = t @ M @ t
        zc = (t @ M @ r0) / mt
        r = r0 - zc * t
        t = t / jnp.sqrt(mt)
        r = r / jnp.sqrt(r @ M @ r)
        lam = lam.at[:2].set(0.0)
        V = V.at[:, 0].set(t).at[:, 1].set(r)
    # sign: largest-magnitude shaft displacement positive (canonical rigid modes kept)
    w = V[0:2 * n:2]
    pick = jnp.argmax(jnp.abs(w), axis=0)
    sgn = jnp.sign(w[pick, jnp.arange(w.shape[1])])
    sgn = jnp.where(sgn == 0, 1.0, sgn)
    if free:
        sgn = sgn.at[:2].set(1.0)
    V = V * sgn[None, :]
    return lam, _signed_sqrt(lam), V, V.T @ R @ V, ok


def free_free_modes(rotor: Rotor, n_modes: Optional[int] = None) -> PlanarModes:
    """Free-free planar modes (bearings ignored), e.g. for a modal AMB plant.

    Shorthand for ``planar_modes(rotor, n_modes, plane="x", supports=False)``.
    """
    return planar_modes(rotor, n_modes, plane="x", supports=False)


# ------------------------------------------------------------------ complex
def whirl_ratio(X, Y):
    """Signed whirl measure of node orbits, in ``[-1, 1]``.

    Parameters
    ----------
    X, Y : (n_nodes,) complex arrays
        Complex amplitudes of ``x(t) = Re(X e^{i w t})``, ``y(t) = Re(Y e^{i w
        t})`` with ``w > 0``.

    Returns
    -------
    float
        ``sum -Im(conj(X) Y) / sum (|X|^2 + |Y|^2) / 2``: +1 circular forward
        (``+x`` towards ``+y``, the sense of a positive spin), -1 circular
        backward, 0 straight-line orbits.
    """
    X = np.asarray(X)
    Y = np.asarray(Y)
    num = np.sum(-np.imag(np.conj(X) * Y))
    den = 0.5 * np.sum(np.abs(X) ** 2 + np.abs(Y) ** 2)
    return float(num / den) if den > 0 else 0.0


@dataclasses.dataclass(frozen=True)
class ComplexModes:
    """Damped/gyroscopic modes at one spin speed (NumPy arrays).

    Attributes
    ----------
    speed : float
        Spin speed ``Omega``, rad/s.
    eigenvalues : (k,) complex
        ``s = -zeta w + i w_d``; sorted by ``|Im s|`` (frequency).
    frequencies : (k,) float
        Damped natural frequencies ``|Im s|``, rad/s.
    damping_ratios : (k,) float
        ``-Re s / |s|`` (0 for undamped, NaN for ``s = 0``).
    whirl : tuple of str
        ``"forward"``, ``"backward"``, ``"planar"`` or ``"rigid"`` per mode.
    rigid : (k,) bool
        ``|s| < 1e-6 max |s|`` (rigid-body modes, listed but flagged).
    X, Y : (n_nodes, k) complex
        Complex amplitudes of the ``x`` and ``y`` orbits of the shaft nodes at frequency
        ``|Im s|`` (largest magnitude 1); support nodes are not reported (their motion is
        in the eigenvectors only, and the whirl is that of the shaft).
    """

    speed: float
    eigenvalues: np.ndarray
    frequencies: np.ndarray
    damping_ratios: np.ndarray
    whirl: tuple
    rigid: np.ndarray
    X: np.ndarray
    Y: np.ndarray


def _basis(rotor, plane, supports, n_reduce):
    pm = planar_modes(rotor, None, plane=plane, supports=supports)
    lam = np.asarray(pm.omega_squared)
    V = np.asarray(pm.shapes)
    if n_reduce is not None:
        lam, V = lam[:n_reduce], V[:, :n_reduce]
    return lam, V


def _check_gyro_massless(rotor: Rotor):
    """Refuse gyroscopic or damping terms on massless DOF (static condensation would be wrong)."""
    for i, d in enumerate(rotor.disks):
        if _is_zero(d.Id) and not _is_zero(d.Ip):
            sl = rotor.massless_dofs()
            if (2 * d.node + 1) in set(sl.tolist()):
                raise ValueError(
                    f"disk[{i}] has Ip > 0 but no diametral inertia at a node "
                    "without rotary inertia; give it Id > 0"
                )
    sl = set(rotor.massless_dofs().tolist())
    for i, b in enumerate(rotor.bearings):
        for node in (b.node,) if b.link is None else (b.node, b.link):
            if rotor.planar_index(node) in sl and not (_is_zero(b.cxx) and _is_zero(b.cyy)):
                raise ValueError(
                    f"bearing[{i}] has damping at node {node}, which has no mass; "
                    "add a point mass there"
                )


def complex_modes(
    rotor: Rotor,
    speed: float = 0.0,
    n_reduce: Optional[int] = None,
    supports: bool = True,
    rigid_tol: float = RIGID_TOL,
) -> ComplexModes:
    """Eigenvalues and whirl of ``M q'' + (C + Omega G) q' + K q = 0``.

    Parameters
    ----------
    rotor : Rotor
        Speed-dependent bearings (:class:`BearingTable`) are evaluated at ``speed``.
    speed : float
        Spin speed ``Omega``, rad/s.
    n_reduce : int, optional
        Use only the lowest ``n_reduce`` real modes per plane as basis (faster,
        approximate); default all (exact).
    supports : bool
        Include bearings (``False``: free-free).
    rigid_tol : float
        Modes with ``|s| < rigid_tol * max|s|`` are flagged rigid.

    Returns
    -------
    ComplexModes
        ``2 * n`` modes for a basis of ``n`` real modes per plane (the support nodes'
        DOF included; ``X, Y`` at the shaft nodes).
    """
    speed = float(speed)
    if supports:
        rotor = rotor.at_speed(speed)
    _check_gyro_massless(rotor)
    n = rotor.n_nodes
    _, _, Cx, R = (np.asarray(a) for a in rotor.planar_matrices("x", supports))
    if rotor.is_isotropic() or not supports:
        lam, V = _basis(rotor, "x", supports, n_reduce)
        m = lam.size
        D = V.T @ (Cx - 1j * speed * R) @ V
        A = np.block([[np.zeros((m, m)), np.eye(m)], [-np.diag(lam), -D]])
        s, E = np.linalg.eig(A)
        P = (V @ E[:m])[0:2 * n:2]  # complex shaft node displacement x + i y
        fwd = s.imag >= 0
        X = np.where(fwd[None, :], P, np.conj(P))
        Y = np.where(fwd[None, :], -1j * P, 1j * np.conj(P))
    else:
        lx, Vx = _basis(rotor, "x", supports, n_reduce)
        ly, Vy = _basis(rotor, "y", supports, n_reduce)
        ns = rotor.n_support_nodes
        ix, iy, sy = (np.asarray(a) for a in _plane_maps(n, ns))
        mx, my = lx.size, ly.size
        N = 4 * n + 2 * ns
        Phi = np.zeros((N, mx + my))
        Phi[ix, :mx] = Vx
        Phi[iy, mx:] = sy[:, None] * Vy
        lam = np.concatenate([lx, ly])
        mats = rotor.matrices(supports)
        Cl = np.asarray(mats.C) + speed * np.asarray(mats.G)
        m = lam.size
        D = Phi.T @ Cl @ Phi
        Km = np.diag(lam)
        if supports and any(b.is_cross_coupled() for b in rotor.bearings):
            Kc = np.zeros((N, N))
            for f, (p, r) in (("kxy", (0, 1)), ("kyx", (1, 0))):
                rows, cols, sgn, owner = cross_entries(rotor, rotor.bearings, p, r)
                np.add.at(Kc, (rows, cols), sgn * np.asarray([float(getattr(rotor.bearings[o], f)) for o in owner]))
            Km = Km + Phi.T @ Kc @ Phi
        A = np.block([[np.zeros((m, m)), np.eye(m)], [-Km, -D]])
        s, E = np.linalg.eig(A)
        keep = np.argsort(-s.imag, kind="stable")[:m]
        s, E = s[keep], E[:, keep]
        q = Phi @ E[:m]
        X, Y = q[0:4 * n:4], q[1:4 * n:4]
    mag = np.abs(s)
    rigid = mag < rigid_tol * mag.max() if mag.max() > 0 else np.ones(s.shape, bool)
    return _sorted_modes(speed, s, X, Y, rigid)[0]


def _sorted_modes(speed, s, X, Y, rigid):
    """``ComplexModes`` from eigenvalues ``s`` (k,), node orbits ``X, Y`` (n_nodes, k) and the rigid
    flags; also returns the sort order applied (frequency, then backward before forward)."""
    scale = np.maximum(np.abs(X).max(axis=0), np.abs(Y).max(axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    X, Y = X / scale, Y / scale
    mag = np.abs(s)
    flip = -1.0 if speed < 0 else 1.0
    code = np.ones(s.size, dtype=int)  # 0 backward, 1 planar/rigid, 2 forward
    for k in range(s.size):
        if rigid[k] or abs(s[k].imag) <= 1e-9 * mag[k]:
            continue
        r = flip * whirl_ratio(X[:, k], Y[:, k])
        code[k] = 2 if r > 1e-6 else 0 if r < -1e-6 else 1
    # sort by frequency; equal frequencies (whirl pairs at rest): backward first
    f = np.abs(s.imag)
    fbin = np.round(f / (1e-9 * max(f.max(), 1e-300)))
    order = np.lexsort((s.real, code, fbin))
    s, X, Y, code, rigid = s[order], X[:, order], Y[:, order], code[order], rigid[order]
    mag = mag[order]
    names = {0: "backward", 1: "planar", 2: "forward"}
    whirl = ["rigid" if rigid[k] else names[int(code[k])] for k in range(s.size)]
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), np.nan)
    zeta = np.where(np.abs(zeta) < 1e-12, 0.0, zeta)  # round-off of undamped modes
    return ComplexModes(
        speed=speed,
        eigenvalues=s,
        frequencies=np.abs(s.imag),
        damping_ratios=zeta,
        whirl=tuple(whirl),
        rigid=rigid,
        X=X,
        Y=Y,
    ), order
