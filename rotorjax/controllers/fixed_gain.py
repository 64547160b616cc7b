"""Fixed-gain state feedback baselines (jeff_fixed.m, flexhub_fixed.m, FixedGain1.m).

The listings design ``K`` by mirroring the unstable poles of the design model
into the left half plane (``pcon(k) = -pcon(k)`` when ``real(pcon(k)) > 0``,
and tiny real parts set to zero) and placing them with MATLAB's ``place``
(u = -K q, eig(A - B K) = pcon). :func:`mirror_unstable_poles` and
:func:`place_poles` reproduce that; ``place_poles`` implements the robust
eigenvector assignment of Kautsky, Nichols & Van Dooren (1985, method 0),
the algorithm MATLAB's ``place`` documents.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._linalg import mv
from jaxtyping import Array, Float

from .._validate import check_finite
from ._base import AbstractController


class StateFeedback(AbstractController):
    """Static full-state feedback ``u = -K x`` with ``K`` of shape (n_inputs, n_states)."""

    K: Float[Array, "m n"]

    def __check_init__(self):
        if jnp.ndim(self.K) != 2:
            raise ValueError(f"StateFeedback.K must be a 2-d matrix, got shape {jnp.shape(self.K)}")
        check_finite("StateFeedback.K", self.K)

    def init_state(self, plant):
        if jnp.shape(self.K) != (plant.n_inputs, plant.n_states):
            raise ValueError(
                f"StateFeedback.K must have shape ({plant.n_inputs}, {plant.n_states}), got {jnp.shape(self.K)}"
            )
        return jnp.zeros((0,))

    def output(self, t, state, x, plant):
        return -mv(self.K, x)

    def rates(self, t, state, x, plant):
        return jnp.zeros((0,))

    def feedback_matrix(self, plant):
        return self.K


def mirror_unstable_poles(poles, tiny: float = 1e-5) -> np.ndarray:
    """The listings' target poles: ``p -> -p`` where ``Re p > 0``; ``|Re p| < tiny`` -> ``i Im p``.

    Parameters
    ----------
    poles : (n,) complex array (eigenvalues of the design model), 1/s.
    tiny : real parts below this magnitude (1/s) are set to exactly zero, as in jeff_fixed.m.
    """
    p = np.array(poles, dtype=complex)
    p = np.where(p.real > 0, -p, p)
    p = np.where(np.abs(p.real) < tiny, 1j * p.imag, p)
    return p


def _pair_conjugates(poles):
    """Indices of representatives and their conjugate partners (-1 for real poles)."""
    poles = list(poles)
    used = [False] * len(poles)
    reps = []
    for i, p in enumerate(poles):
        if used[i]:
            continue
        used[i] = True
        if abs(p.imag) <= 1e-12 * max(1.0, abs(p)):
            reps.append((i, -1))
            continue
        best, dist = -1, np.inf
        for j in range(len(poles)):
            if not used[j]:
                d = abs(poles[j] - np.conj(p))
                if d < dist:
                    best, dist = j, d
        if best < 0 or dist > 1e-8 * max(1.0, abs(p)):
            raise ValueError(f"complex pole {p} has no conjugate partner; the gain would be complex")
        used[best] = True
        reps.append((i, best))
    return reps


def place_poles(A, B, poles, iterations: int = 40) -> np.ndarray:
    """Gain ``K`` with ``eig(A - B K) = poles`` (robust assignment, KNV method 0).

    Parameters
    ----------
    A : (n, n) real array. B : (n, m) real array of full column rank.
    poles : (n,) desired closed-loop poles (complex ones in conjugate pairs),
        each with multiplicity at most m.
    iterations : sweeps of the eigenvector-conditioning iteration.

    Returns
    -------
    K : (m, n) real numpy array.

    Raises ``ValueError`` when the system is not controllable at a requested
    pole (no admissible eigenvector) or the inputs are malformed.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    poles = np.asarray(poles, dtype=complex).reshape(-1)
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"place_poles: A must be (n, n) and B (n, m), got {A.shape} and {B.shape}")
    if poles.shape[0] != n:
        raise ValueError(f"place_poles: need {n} poles, got {poles.shape[0]}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(poles))):
        raise ValueError("place_poles: A, B and poles must be finite")
    m = B.shape[1]
    Q, R = np.linalg.qr(B, mode="complete")
    if np.linalg.matrix_rank(B) < m:
        raise ValueError("place_poles: B must have full column rank")
    U0, U1, Z = Q[:, :m], Q[:, m:], R[:m, :]
    reps = _pair_conjugates(poles)

    # Admissible eigenvector subspaces S_j = null(U1^T (A - p_j I)).
    bases = []
    for p in poles:
        if m == n:
            bases.append(np.eye(n, dtype=complex))
            continue
        M = U1.conj().T @ (A - p * np.eye(n))
        _, s, vh = np.linalg.svd(M)
        rank = int(np.sum(s > 1e-10 * max(1.0, s[0])))
        S = vh[rank:].conj().T
        if S.shape[1] == 0:
            raise ValueError(f"place_poles: pole {p} cannot be assigned (system not controllable)")
        bases.append(S)

    X = np.zeros((n, n), dtype=complex)
    for i, partner in reps:
        X[:, i] = bases[i][:, 0]
        if partner >= 0:
            X[:, partner] = np.conj(X[:, i])

    for _ in range(iterations):
        for i, partner in reps:
            others = np.delete(X, [i], axis=1)
            q, _ = np.linalg.qr(others, mode="complete")
            y = q[:, -1]
            S = bases[i]
            x = S @ (S.conj().T @ y)
            norm = np.linalg.norm(x)
            if norm < 1e-12:
                continue
            X[:, i] = x / norm
            if partner >= 0:
                X[:, partner] = np.conj(X[:, i])

    if np.linalg.cond(X) > 1e12:
        raise ValueError("place_poles: could not find independent eigenvectors (repeated poles beyond rank B?)")
    Acl = (X @ np.diag(poles) @ np.linalg.inv(X)).real
    F = np.linalg.solve(Z, U0.T @ (Acl - A))  # A + B F = Acl
    return -F


def mirror_design(A, B, tiny: float = 1e-5) -> np.ndarray:
    """``K`` placing the mirrored eigenvalues of ``A`` (the listings' fixed-gain design).

    Parameters
    ----------
    A : (n, n) real array, 1/s. B : (n, m) real array of full column rank.
    tiny : real parts below this magnitude (1/s) are set to zero (:func:`mirror_unstable_poles`).

    Returns ``K`` (m, n) placed by :func:`place_poles` (KNV, as MATLAB's ``place``). With more
    than one input the gain that places a pole set is not unique, and for near-repeated poles
    KNV's answer follows the rounding of the linear algebra; :func:`min_energy_mirror_design`
    places the same mirrored poles with the unique minimum-energy gain.
    """
    A = np.asarray(A, dtype=float)
    return place_poles(A, B, mirror_unstable_poles(np.linalg.eigvals(A), tiny))


def min_energy_mirror_design(A, B, tiny: float = 1e-5) -> np.ndarray:
    """The unique minimum-energy gain that mirrors the unstable eigenvalues of ``A``.

    ``u = -K x`` with ``eig(A - B K)`` = the eigenvalues of ``A`` with ``Re <= tiny`` (kept as
    they are) and ``-p`` for each ``p`` with ``Re p > tiny``: the pole set of the listings'
    mirror design (:func:`mirror_design`, except that real parts within ``tiny`` of zero are
    kept instead of set to zero). It is the limit ``Q -> 0`` of LQR with ``R = I``: in the real
    Schur basis ``A = Z [[A11, A12], [0, A22]] Z^T``, ordered so that ``A22`` holds the
    eigenvalues with ``Re > tiny``, ``B2 = Z2^T B``,

        A22 X + X A22^T = B2 B2^T,    K = B2^T X^{-1} Z2^T,

    and ``(A22 - B2 K2) X = -X A22^T`` gives the mirrored poles. ``X`` is unique and
    positive definite when the unstable part is controllable, so ``K`` is a well-conditioned
    function of ``(A, B)`` (it does not depend on the Schur basis chosen), unlike pole
    placement with several inputs.

    Parameters
    ----------
    A : (n, n) real array, 1/s. B : (n, m) real array.
    tiny : eigenvalues with real part at most this (1/s) are left where they are.

    Returns
    -------
    K : (m, n) real numpy array (zero when no eigenvalue has ``Re > tiny``).

    Raises ``ValueError`` for malformed or non-finite input, or when an unstable mode is not
    controllable from ``B``.
    """
    import scipy.linalg

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0] if A.ndim == 2 else -1
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"min_energy_mirror_design: A must be (n, n) and B (n, m), got {A.shape} and {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("min_energy_mirror_design: A and B must be finite")
    if not (np.isfinite(tiny) and tiny >= 0):
        raise ValueError(f"min_energy_mirror_design: tiny must be finite and >= 0, got {tiny}")
    T, Z, kept = scipy.linalg.schur(A, output="real", sort=lambda re, im: re <= tiny)
    if kept == n:
        return np.zeros((B.shape[1], n))
    A22, Z2 = T[kept:, kept:], Z[:, kept:]
    B2 = Z2.T @ B
    X = scipy.linalg.solve_continuous_lyapunov(A22, B2 @ B2.T)
    X = 0.5 * (X + X.T)
    eig = np.linalg.eigvalsh(X)
    if not eig[0] > 1e-12 * max(eig[-1], np.finfo(float).tiny):
        raise ValueError("min_energy_mirror_design: an unstable mode is not controllable from B")
    return np.linalg.solve(X, B2).T @ Z2.T
