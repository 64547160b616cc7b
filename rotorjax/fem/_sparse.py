"""Sparse matrices and the lowest modes by shift-invert Arnoldi (:mod:`scipy.sparse`).

The dense analyses (:func:`rotorjax.fem.complex_modes`) hold ``(4 n)^2`` matrices
and solve all ``8 n`` eigenvalues; their memory grows with the square of the element
count and their time with the cube. Here the matrices are assembled sparse
(``O(n)`` nonzeros, the element matrices are the same
:func:`rotorjax.fem.planar_element_matrices`) and only the eigenvalues nearest a
shift ``sigma`` are computed: with the state ``z = [q, q']`` the equations
``M q'' + D q' + K q = 0`` (``D = C + Omega G``) read ``A z = s B z`` with
``A = [[0, I], [-K, -D]]``, ``B = [[I, 0], [0, M]]``; ARPACK (:func:`scipy.sparse.linalg.eigs`)
iterates on ``(A - sigma B)^-1 B``, whose eigenvalues ``1 / (s - sigma)`` are largest
for the ``s`` nearest ``sigma``. Each application costs one solve with the
sparse LU factors of ``K + sigma D + sigma^2 M`` (banded, ``O(n)``), computed once
per speed; a singular ``M`` (massless DOF) only adds infinite eigenvalues, which
shift-invert never returns.

Isotropic rotors (and free-free ones) are solved in the complex coordinate
``p = p_x + i p_y`` of one plane (``M p'' + (C - i Omega R) p' + K p = 0``, half the
size, see :mod:`rotorjax.fem._modal`), all others in the real lateral coordinates.
"""

from __future__ import annotations

import math
import numpy as np

from ._modal import RIGID_TOL, ComplexModes, _check_gyro_massless, _sorted_modes
from ._rotor import Rotor, RotorMatrices, _element_matrices, _plane_maps, cross_entries

__all__ = ["lowest_modes", "sparse_matrices", "sparse_planar_matrices"]

#: Default shift of the shift-invert solve, rad/s: the eigenvalues nearest it are
#: computed (negative real, so that rigid-body modes, ``s = 0``, keep the factors regular).
DEFAULT_SIGMA = -1.0


def _scipy_sparse():
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    return sp, spla


def _concrete_parameters(rotor: Rotor):
    try:
        sec, disks, static = rotor._assembly_inputs()
        sec = tuple(tuple(float(v) for v in col) for col in sec)
        disks = tuple(tuple(float(v) for v in d) for d in disks)
    except (TypeError, ValueError) as err:  # tracers
        raise ValueError(f"the sparse analyses need concrete (not traced) rotor parameters: {err}") from None
    return sec, disks, static


def sparse_planar_matrices(rotor: Rotor, plane: str = "x", supports: bool = True):
    """Sparse planar matrices, DOF ``[w_i, theta_i]`` per node.

    The same matrices as :meth:`Rotor.planar_matrices`, as :class:`scipy.sparse.csr_matrix`
    (memory linear in the element count; not differentiable).

    Parameters
    ----------
    rotor : Rotor
        With concrete (not traced) parameters.
    plane : {"x", "y"}
        Which bearing coefficients to use.
    supports : bool
        Include bearing stiffness and damping.

    Returns
    -------
    M, K, C, R : (2 n + ns, 2 n + ns) sparse matrices
        Mass (kg, kg m^2), stiffness, damping and polar rotary inertia, see
        :meth:`Rotor.planar_matrices` (the ``ns`` support nodes' ``w`` last, only with
        ``supports``).
    """
    if plane not in ("x", "y"):
        raise ValueError(f"plane must be 'x' or 'y', got {plane!r}")
    rotor._require_constant_bearings(supports)
    sp, _ = _scipy_sparse()
    sec, disks, static = _concrete_parameters(rotor)
    Ke, Me, Re = (np.asarray(a) for a in _element_matrices(sec, static["repeats"], static["beam"]))
    n_el = Ke.shape[0]
    kc_, dofs, links, masses = rotor._support_inputs(supports, plane)
    N = 2 * rotor.n_nodes + len(masses)
    idx = 2 * np.asarray(static["element_nodes"])[:, None] + np.arange(4)[None, :]
    rows = np.broadcast_to(idx[:, :, None], (n_el, 4, 4)).ravel()
    cols = np.broadcast_to(idx[:, None, :], (n_el, 4, 4)).ravel()
    dn = np.asarray(static["disk_nodes"], dtype=int)
    d = np.asarray(disks, dtype=float).reshape(-1, 3)  # mass, Id, Ip
    bn = np.asarray(dofs, dtype=int)  # planar DOF of the bearings' nodes
    lk = np.asarray(links, dtype=int)  # and of their links (-1: the ground)
    kc = np.asarray(kc_, dtype=float).reshape(-1, 2)
    sn = 2 * rotor.n_nodes + np.arange(len(masses))
    ms = np.asarray(masses, dtype=float)
    on = lk >= 0
    # a linked bearing: +k at both nodes, -k between them
    lr = np.concatenate([lk[on], bn[on], lk[on]])
    lc = np.concatenate([lk[on], lk[on], bn[on]])
    ls = np.concatenate([np.ones(on.sum()), -np.ones(on.sum()), -np.ones(on.sum())])
    lv = np.tile(kc[on], (3, 1)) * ls[:, None]

    def build(vals, diag_rows, diag_vals):
        """Element matrices plus lumped diagonal entries (disks, bearings)."""
        v = np.concatenate([vals.ravel(), *diag_vals])
        r = np.concatenate([rows, *diag_rows])
        c = np.concatenate([cols, *diag_rows])
        return sp.csr_matrix((v, (r, c)), shape=(N, N))

    M = build(Me, (2 * dn, 2 * dn + 1), (d[:, 0], d[:, 1]))
    if sn.size:
        M = M + sp.csr_matrix((ms, (sn, sn)), shape=(N, N))
    R = build(Re if static["shaft_gyroscopic"] else np.zeros_like(Re), (2 * dn + 1,), (d[:, 2],))
    K = build(Ke, (bn,), (kc[:, 0],))
    C = sp.csr_matrix((kc[:, 1], (bn, bn)), shape=(N, N))
    if on.any():
        K = K + sp.csr_matrix((lv[:, 0], (lr, lc)), shape=(N, N))
        C = C + sp.csr_matrix((lv[:, 1], (lr, lc)), shape=(N, N))
    return M, K, C, R


def sparse_matrices(rotor: Rotor, supports: bool = True) -> RotorMatrices:
    """Sparse global lateral matrices ``M, K, C, G``, DOF ``[x, y, rx, ry]`` per node.

    The same matrices as :meth:`Rotor.matrices` (cross-coupled bearing terms
    included, support nodes' ``[x, y]`` last), as :class:`scipy.sparse.csr_matrix` of shape
    ``(4 n + 2 ns, 4 n + 2 ns)``.
    """
    sp, _ = _scipy_sparse()
    Mx, Kx, Cx, R = (a.tocoo() for a in sparse_planar_matrices(rotor, "x", supports))
    _, Ky, Cy, _ = (a.tocoo() for a in sparse_planar_matrices(rotor, "y", supports))
    n = rotor.n_nodes
    ns = rotor.n_support_nodes if supports else 0
    ix, iy, sy = _plane_maps(n, ns)
    N = 4 * n + 2 * ns

    def place(A, B):
        return sp.csr_matrix(
            (
                np.concatenate([A.data, B.data * sy[B.row] * sy[B.col]]),
                (np.concatenate([ix[A.row], iy[B.row]]), np.concatenate([ix[A.col], iy[B.col]])),
            ),
            shape=(N, N),
        )

    Gxy = sp.csr_matrix((R.data * sy[R.col], (ix[R.row], iy[R.col])), shape=(N, N))
    M, K, C = place(Mx, Mx), place(Kx, Ky), place(Cx, Cy)
    cross = [b for b in rotor.bearings if b.is_cross_coupled()] if supports else []
    if cross and all(b.link is None for b in cross):
        i = np.asarray([4 * b.node for b in cross])
        r = np.concatenate([i, i + 1])
        c = np.concatenate([i + 1, i])
        K = K + sp.csr_matrix((np.asarray([float(b.kxy) for b in cross] + [float(b.kyx) for b in cross]), (r, c)),
                              shape=(N, N))
        C = C + sp.csr_matrix((np.asarray([float(b.cxy) for b in cross] + [float(b.cyx) for b in cross]), (r, c)),
                              shape=(N, N))
    elif cross:
        for f, (p, q), name in (("kxy", (0, 1), "K"), ("kyx", (1, 0), "K"), ("cxy", (0, 1), "C"), ("cyx", (1, 0), "C")):
            r, c, sgn, owner = cross_entries(rotor, cross, p, q)
            A = sp.csr_matrix((sgn * np.asarray([float(getattr(cross[o], f)) for o in owner]), (r, c)), shape=(N, N))
            if name == "K":
                K = K + A
            else:
                C = C + A
    return RotorMatrices(M=M, K=K, C=C, G=(Gxy - Gxy.T).tocsr())


def _largest_frequency(K, M, massless) -> float:
    """Largest natural frequency ``sqrt(|lambda_max|)`` of ``K v = lambda M v``, rad/s (to ~1e-3)."""
    sp, spla = _scipy_sparse()
    N = K.shape[0]
    s = np.asarray(massless, dtype=int)
    m = np.setdiff1d(np.arange(N), s)
    K = K.tocsc()
    M = M.tocsc()
    Kmm, Mmm = K[m][:, m], M[m][:, m]
    if s.size:
        Kss, Ksm = K[s][:, s], K[s][:, m]
        lu_s = spla.splu(Kss.tocsc())

        def kr(x):
            return Kmm @ x - Ksm.T @ lu_s.solve(Ksm @ x)

        A = spla.LinearOperator(Kmm.shape, matvec=kr, dtype=float)
    else:
        A = Kmm
    if m.size <= 3:
        dense = np.asarray(A @ np.eye(m.size)) if s.size else Kmm.toarray()
        import scipy.linalg as la

        return float(math.sqrt(np.max(np.abs(la.eigvalsh(dense, Mmm.toarray())))))
    lu_m = spla.splu(Mmm.tocsc())
    Minv = spla.LinearOperator(Mmm.shape, matvec=lu_m.solve, dtype=float)
    zigzag = np.tile([1.0, 1.0, -1.0, -1.0], m.size // 4 + 1)[: m.size]  # near the highest (zig-zag) mode
    try:
        lam = spla.eigsh(A, k=1, M=Mmm, Minv=Minv, which="LM", tol=1e-3, return_eigenvectors=False,
                         v0=zigzag, ncv=min(m.size, 40))
        return float(math.sqrt(abs(lam[0])))
    except spla.ArpackNoConvergence as err:  # pragma: no cover - a threshold only needs the order
        if len(err.eigenvalues):
            return float(math.sqrt(abs(err.eigenvalues[0])))
        d = Kmm.diagonal() / Mmm.diagonal()
        return float(math.sqrt(np.max(np.abs(d))))


class _ShiftInvert:
    """The sparse first-order problem of a rotor, solved near ``sigma`` at any spin speed.

    Built once per rotor (sparse matrices, the largest natural frequency for the
    rigid-body threshold); :meth:`solve` factors and iterates per speed.
    """

    def __init__(self, rotor: Rotor, supports: bool, sigma: float, complex_form=None):
        sp, spla = _scipy_sparse()
        _check_gyro_massless(rotor)
        self.n_nodes = rotor.n_nodes
        n_support = rotor.n_support_nodes if supports else 0
        self.sigma = float(sigma)
        # complex_form=False forces the real lateral form (a rotor isotropic at one speed only)
        self.complex_form = (not supports or rotor.is_isotropic()) if complex_form is None else (
            bool(complex_form) and (not supports or rotor.is_isotropic()))
        self._massless = rotor.massless_dofs(supports)
        Mx, Kx, Cx, R = sparse_planar_matrices(rotor, "x", supports)
        self._planes = [(Kx, Mx)]
        if self.complex_form:
            # D = C - i Omega R in the complex coordinate
            self.M, self.K, self.C, self.G = Mx.tocsc(), Kx.tocsc(), Cx.tocsc(), R.tocsc()
        else:
            My, Ky, _, _ = sparse_planar_matrices(rotor, "y", supports)
            self._planes.append((Ky, My))
            mats = sparse_matrices(rotor, supports)
            self.M, self.K, self.C, self.G = (a.tocsc() for a in (mats.M, mats.K, mats.C, mats.G))
        # Rayleigh quotients of unit vectors: a lower bound of omega_max^2
        lb = 0.0
        for Kp, Mp in self._planes:
            dm = Mp.diagonal()
            ok = dm > 0
            lb = max(lb, float(np.max(np.abs(Kp.diagonal()[ok]) / dm[ok])) if ok.any() else 0.0)
        self._omega_lower = math.sqrt(lb)
        self._omega_max = None
        self.size = 2 * self.K.shape[0]
        ix, iy, sy = _plane_maps(self.n_nodes, n_support)
        self._maps = (ix, iy, sy)

    def rigid(self, s, rigid_tol: float) -> np.ndarray:
        """``|s| < rigid_tol * omega_max`` (``omega_max`` computed only when some ``|s|`` is within
        1000 times the bound of the cheap lower estimate of it)."""
        mag = np.abs(np.asarray(s))
        if mag.size == 0 or mag.min() >= 1e3 * rigid_tol * self._omega_lower:
            return np.zeros(mag.shape, bool)
        return mag < rigid_tol * self.omega_max

    @property
    def omega_max(self) -> float:
        """Largest natural frequency of the non-rotating rotor (Lanczos, ~1e-3), rad/s."""
        if self._omega_max is None:
            self._omega_max = max(_largest_frequency(Kp, Mp, self._massless) for Kp, Mp in self._planes)
        return self._omega_max

    def n_rigid_max(self) -> int:
        """Most rigid-body eigenvalues the state-space problem can have."""
        return 4 if self.complex_form else 8

    def solve(self, speed: float, k: int):
        """The ``k`` eigenvalues nearest ``sigma`` at ``speed`` (rad/s).

        Returns ``s`` (m,), shaft node orbits ``X, Y`` (n_nodes, m) and the planar orbit
        vectors ``V`` (4 n + 2 ns, m) = ``[x-plane (w, theta, support w); y-plane (...)]`` used
        for mode tracking; one eigenvalue per mode (``Im s >= 0`` in the real form).
        """
        sp, spla = _scipy_sparse()
        N = self.K.shape[0]
        sig = self.sigma
        gyro = -1j * speed if self.complex_form else speed
        dtype = complex if (self.complex_form and speed != 0.0) else float
        D = self.C + gyro * self.G if speed != 0.0 else self.C
        P = sp.csc_matrix(self.K + sig * D + (sig * sig) * self.M, dtype=dtype)
        D = sp.csr_matrix(D, dtype=dtype)
        k = int(min(k, self.size - 2))
        if self.size <= 64 or k >= self.size - 2:
            s, Z = self._dense(D)
        else:
            lu = spla.splu(P)
            M = self.M.tocsr()

            def matvec(y):
                y = np.asarray(y).ravel()
                y1, y2 = y[:N], y[N:]
                x1 = lu.solve(np.asarray(-(M @ y2) - D @ y1 - sig * (M @ y1), dtype=lu_dtype))
                return np.concatenate([x1, y1 + sig * x1])

            lu_dtype = complex if dtype is complex else float
            op = spla.LinearOperator((2 * N, 2 * N), matvec=matvec, dtype=lu_dtype)
            nu, Z = spla.eigs(op, k=k, which="LM", v0=np.ones(2 * N, dtype=lu_dtype), tol=0.0,
                              ncv=min(2 * N, max(2 * k + 1, 20)))
            s = sig + 1.0 / nu
        return self.orbits(s, Z[:N])

    def orbits(self, s, q):
        """Keep one eigenvalue per mode (``Im s >= 0`` in the real form) and return
        ``s, X, Y, V``: node orbits and unit planar orbit vectors (see :meth:`solve`)."""
        if self.complex_form:
            fwd = s.imag >= 0
            qx = np.where(fwd[None, :], q, np.conj(q))
            qy = np.where(fwd[None, :], -1j * q, 1j * np.conj(q))
            n2 = 2 * self.n_nodes
            X, Y = qx[0:n2:2], qy[0:n2:2]
        else:
            keep = s.imag >= -1e-9 * np.maximum(np.abs(s), 1.0)
            s, q = s[keep], q[:, keep]
            ix, iy, sy = self._maps
            qx, qy = q[ix], sy[:, None] * q[iy]
            n4 = 4 * self.n_nodes
            X, Y = q[0:n4:4], q[1:n4:4]
        V = np.concatenate([qx, qy], axis=0)
        V = V / np.maximum(np.linalg.norm(V, axis=0), 1e-300)
        return s, X, Y, V

    def damping(self, speed: float):
        """``D = C + Omega G`` (real form) or ``C - i Omega R`` (complex form), sparse CSR."""
        sp, _ = _scipy_sparse()
        if speed == 0.0:
            return self.C.tocsr()
        gyro = -1j * speed if self.complex_form else speed
        return sp.csr_matrix(self.C + gyro * self.G)

    def reduced_basis(self, m: int):
        """Orthonormal basis ``Q`` (N, m') of the ``m`` lowest undamped modes of the symmetric
        part ``(K + K^T)/2, M``, augmented by their static responses ``(K + sigma^2 M)^-1 X Phi``
        to ``X = C, G`` and the skew part of ``K`` (modal truncation augmentation)."""
        sp, spla = _scipy_sparse()
        N = self.K.shape[0]
        if N <= max(64, 3 * m):  # small model: the full space is the basis
            return np.eye(N)
        Ks = (0.5 * (self.K + self.K.T)).tocsc()
        shift = self.sigma * self.sigma
        lu = spla.splu(sp.csc_matrix(Ks + shift * self.M))
        op = spla.LinearOperator((N, N), matvec=lu.solve, dtype=float)
        _, Phi = spla.eigsh(Ks, k=m, M=self.M, sigma=-shift, OPinv=op, which="LM", v0=np.ones(N))
        blocks = [Phi]
        for X in (self.C + (self.K - Ks), self.G):
            if X.nnz and abs(X).max() > 0:
                blocks.append(lu.solve(np.asarray(X @ Phi)))
        Q, r = np.linalg.qr(np.concatenate(blocks, axis=1))
        d = np.abs(np.diag(r))
        return Q[:, d > 1e-12 * d.max()]

    def polish(self, speed: float, s: complex, x: np.ndarray, D=None, iterations: int = 4):
        """Nonlinear inverse iteration (Ruhe) on ``(s^2 M + s D + K) x = 0`` from ``(s, x)``.

        Converges quadratically to the eigenpair nearest the start; returns ``(s, x)``."""
        sp, spla = _scipy_sparse()
        if D is None:
            D = self.damping(speed)
        x = np.asarray(x, dtype=complex)
        x = x / np.linalg.norm(x)
        K, M = self.K, self.M
        for _ in range(iterations):
            P = sp.csc_matrix(K + s * D + (s * s) * M, dtype=complex)
            try:
                u = spla.splu(P).solve(np.asarray(D @ x + 2.0 * s * (M @ x), dtype=complex))
            except RuntimeError:  # exactly singular: s is an eigenvalue already
                break
            c = np.vdot(x, u)
            if c == 0 or not np.isfinite(c):
                break
            step = 1.0 / c
            s = s - step
            x = u / np.linalg.norm(u)
            if abs(step) <= 1e-14 * max(abs(s), 1.0):
                break
        return s, x

    def _dense(self, D):
        import scipy.linalg as la

        N = self.K.shape[0]
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-self.K.toarray(), -D.toarray()]])
        B = np.block([[np.eye(N), np.zeros((N, N))], [np.zeros((N, N)), self.M.toarray()]])
        s, Z = la.eig(A, B)
        ok = np.isfinite(s)
        return s[ok], Z[:, ok]


def _modes_at(problem: _ShiftInvert, speed: float, n_modes: int, rigid_tol: float):
    """Rigid-body modes plus the lowest ``n_modes`` others at ``speed``: (ComplexModes, V sorted)."""
    margin = max(4, n_modes // 2)
    k = 2 * (n_modes + margin) + problem.n_rigid_max() if not problem.complex_form else n_modes + margin + 4
    s, X, Y, V = problem.solve(speed, k)
    rigid = problem.rigid(s, rigid_tol)
    cm, order = _sorted_modes(speed, s, X, Y, rigid)
    return cm, V[:, order]


def lowest_modes(
    rotor: Rotor,
    speed: float = 0.0,
    n_modes: int = 8,
    supports: bool = True,
    rigid_tol: float = RIGID_TOL,
    sigma: float = DEFAULT_SIGMA,
) -> ComplexModes:
    """The lowest natural frequencies at one spin speed, by a sparse shift-invert solve.

    The same eigenvalues as :func:`rotorjax.fem.complex_modes` (to solver
    precision, ~1e-10 relative), but only those nearest ``sigma``: time and memory
    grow linearly with the element count (5,000 elements: seconds).

    Parameters
    ----------
    rotor : Rotor
        With concrete parameters (the result is not differentiable); speed-dependent
        bearings (:class:`BearingTable`) are evaluated at ``speed``.
    speed : float
        Spin speed ``Omega``, rad/s.
    n_modes : int
        Number of non-rigid modes wanted (each whirl pair counts twice); a few
        more may be returned (those computed beyond ``n_modes`` are kept, sorted).
    supports : bool
        Include bearings (``False``: free-free).
    rigid_tol : float
        Modes with ``|s| < rigid_tol * omega_max`` are flagged rigid, ``omega_max``
        the largest natural frequency of the non-rotating rotor (computed by
        Lanczos, as the dense analysis' largest ``|s|``).
    sigma : float
        Shift, rad/s (real): the modes with ``s`` nearest it are computed, which for
        lightly damped modes are the lowest frequencies.

    Returns
    -------
    ComplexModes
        Rigid-body modes found plus at least ``n_modes`` others (fewer only for a model
        with fewer modes), sorted by frequency.
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ValueError(f"n_modes must be a positive integer, got {n_modes!r}")
    speed = float(speed)
    if not math.isfinite(speed):
        raise ValueError(f"speed must be finite, got {speed!r}")
    sigma = float(sigma)
    if not math.isfinite(sigma):
        raise ValueError(f"sigma must be finite, got {sigma!r}")
    problem = _ShiftInvert(rotor.at_speed(speed) if supports else rotor, supports, sigma)
    return _modes_at(problem, speed, int(n_modes), rigid_tol)[0]
