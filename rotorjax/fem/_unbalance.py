"""Steady synchronous unbalance response of an FE rotor on its bearings, batched over speed.

At a constant spin speed ``Omega`` (rad/s) the rotor ``M q'' + (C(Omega) + Omega G) q' + K(Omega) q = f``
(:meth:`rotorjax.fem.Rotor.matrices`; the bearing tables evaluated at ``Omega``, as ROSS'
``run_unbalance_response`` does) is driven by point imbalances ``(node, u, phi)`` (``u`` in kg m,
the mass times its eccentricity; ``phi`` in rad, its angle from ``x`` towards ``y`` at ``t = 0``):
the force at the node is ``u Omega^2 (cos(Omega t + phi), sin(Omega t + phi))`` on ``(x, y)``.
Writing ``f(t) = Re(F e^{i Omega t})``, ``F_x = u Omega^2 e^{i phi}``, ``F_y = -i u Omega^2 e^{i phi}``,
the steady state ``q(t) = Re(Q e^{i Omega t})`` solves

    (K(Omega) - Omega^2 M + i Omega (C(Omega) + Omega G)) Q = F,           (U.1)

one dense complex solve per speed, all speeds in one :func:`jax.vmap`. Each DOF moves as
``|Q_j| cos(Omega t + arg Q_j)``: amplitude ``|Q_j|`` (m, or rad for a rotation) and phase ``arg Q_j``
(rad), the conventions of ROSS (its ``forced_resp``) and of :func:`rotorjax.unbalance_response`.

A steady state exists only where the rotor on its bearings is asymptotically stable;
:func:`rotor_unbalance_response` reports the largest real part of the eigenvalues of
(U.1)'s pencil per speed (``stable``) so that :func:`rotorjax.critical_speeds` reads only the
stable speeds, as it does for the closed loops.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from ._rotor import DOF_NAMES, TABLE_COEFFICIENTS, Rotor

__all__ = ["rotor_unbalance_phasors", "rotor_unbalance_response", "speed_matrices"]


def _check_unbalances(rotor: Rotor, unbalances) -> Tuple[np.ndarray, jax.Array]:
    """``(nodes (p,) int, complex u e^{i phi} (p,))`` of ``unbalances`` = [(node, u, phi), ...]."""
    rows = list(unbalances)
    if not rows:
        raise ValueError("give at least one unbalance (node, magnitude kg m, phase rad)")
    nodes, amps = [], []
    for i, row in enumerate(rows):
        try:
            node, u, phi = row
        except (TypeError, ValueError):
            raise ValueError(f"unbalance {i} must be (node, magnitude, phase), got {row!r}") from None
        node = rotor.node_index(node)
        for what, v in (("magnitude", u), ("phase", phi)):
            if not isinstance(v, jax.core.Tracer) and not np.isfinite(float(v)):
                raise ValueError(f"unbalance {i}: {what} must be finite, got {v!r}")
        if not isinstance(u, jax.core.Tracer) and float(u) < 0:
            raise ValueError(f"unbalance {i}: magnitude must be >= 0 kg m, got {u!r}")
        nodes.append(node)
        amps.append(jnp.asarray(u, dtype=float) * jnp.exp(1j * jnp.asarray(phi, dtype=float)))
    return np.asarray(nodes, dtype=int), jnp.stack(amps)


def _table_placements(rotor: Rotor):
    """Per bearing table ``T`` (2, N): ``+I`` at its node's ``x, y``, ``-I`` at its link's, so that its
    force law adds ``T^T B T`` to ``K`` (``B`` its 2x2 stiffness) and likewise to ``C``."""
    N = rotor.n_dof
    out = []
    for t in rotor.bearing_tables:
        T = np.zeros((2, N))
        a = rotor.lateral_index(t.node)
        T[:, a:a + 2] = np.eye(2)
        if t.link is not None:
            b = rotor.lateral_index(t.link)
            T[:, b:b + 2] = -np.eye(2)
        out.append(T)
    return np.asarray(out).reshape(len(out), 2, N)


def _table_coefficients(rotor: Rotor, speeds: np.ndarray) -> np.ndarray:
    """``(n, tables, 8)`` coefficients of every bearing table at every speed (ROSS' splines)."""
    from scipy.interpolate import splev

    out = np.zeros((speeds.size, len(rotor.bearing_tables), len(TABLE_COEFFICIENTS)))
    for j, t in enumerate(rotor.bearing_tables):
        for c, (kn, co, k) in enumerate(t.splines):
            out[:, j, c] = splev(speeds, (np.asarray(kn), np.asarray(co), k), ext=0)
    return out


def _as_blocks(coef):
    """``(..., 8)`` table coefficients -> stiffness and damping blocks ``(..., 2, 2)`` each."""
    kxx, kyy, kxy, kyx, cxx, cyy, cxy, cyx = (coef[..., i] for i in range(8))
    Kb = jnp.stack([jnp.stack([kxx, kxy], -1), jnp.stack([kyx, kyy], -1)], -2)
    Cb = jnp.stack([jnp.stack([cxx, cxy], -1), jnp.stack([cyx, cyy], -1)], -2)
    return Kb, Cb


def speed_matrices(rotor: Rotor, speeds):
    """``(M, G, K, C)`` of ``rotor`` at each spin speed: ``M, G`` (N, N); ``K, C`` (n, N, N).

    The constant bearings and the shaft come from :meth:`Rotor.matrices`; each bearing table adds
    its coefficients at each speed (ROSS' interpolants, extrapolated beyond the tables with a
    warning). ``speeds`` (n,) rad/s must be concrete where the rotor has tables (the splines are
    evaluated with scipy); without tables ``K, C`` are the same at every speed and the result is
    traceable in the rotor's parameters.
    """
    w = np.asarray(speeds, dtype=float).reshape(-1) if rotor.bearing_tables else None
    if rotor.bearing_tables:
        from ._rotor import warn_if_extrapolated

        warn_if_extrapolated(rotor.bearing_tables, w)
        base = rotor.at_speed(float(w[0]), warn=False)
    else:
        base = rotor
    mats = base.matrices()
    n = jnp.shape(jnp.asarray(speeds).reshape(-1))[0]
    K = jnp.broadcast_to(mats.K, (n,) + mats.K.shape)
    C = jnp.broadcast_to(mats.C, (n,) + mats.C.shape)
    if rotor.bearing_tables:
        coef = _table_coefficients(rotor, w)
        dK, dC = _as_blocks(jnp.asarray(coef - coef[:1]))  # (n, tables, 2, 2)
        T = jnp.asarray(_table_placements(rotor))  # (tables, 2, N)
        K = K + jnp.einsum("jai,njab,jbk->nik", T, dK, T)
        C = C + jnp.einsum("jai,njab,jbk->nik", T, dC, T)
    return mats.M, mats.G, K, C


def _forcing(rotor: Rotor, nodes, amps, speeds):
    """``F`` (n, N) of (U.1): ``u Omega^2 e^{i phi} (1, -i)`` at each unbalance's ``x, y``."""
    N = rotor.n_dof
    base = jnp.zeros((N,), dtype=complex)
    for node, a in zip(nodes, amps):
        i = rotor.lateral_index(int(node))
        base = base.at[i].add(a).at[i + 1].add(-1j * a)
    return (jnp.asarray(speeds, dtype=float) ** 2)[:, None] * base[None, :]


def rotor_unbalance_phasors(rotor: Rotor, speeds, unbalances) -> jax.Array:
    """Complex DOF phasors ``Q`` (n, N) of the steady unbalance response (U.1) at each speed.

    Parameters
    ----------
    rotor : Rotor
        The FE rotor on its bearings (constant :class:`Bearing` entries and/or
        :class:`BearingTable` entries evaluated at each speed).
    speeds : (n,) spin speeds, rad/s (> 0; also the forcing frequency, synchronous).
    unbalances : sequence of ``(node, u, phi)``
        Node (index or name), magnitude ``u`` (kg m) and angle ``phi`` (rad); the responses add.

    Returns
    -------
    (n, N) complex: ``Q[k, rotor.dof(node, which)]`` is the phasor of that DOF at ``speeds[k]``
    (m for ``x, y``, rad for ``rx, ry``; support nodes' ``x, y`` after the shaft's).
    One ``jax.vmap`` of a dense complex solve; ``jax.grad`` of ``|Q|`` goes through it with
    respect to the rotor's float parameters, the unbalances and (for a rotor without bearing
    tables) the speeds. No checks of stability here (:func:`rotor_unbalance_response` does them).
    """
    nodes, amps = _check_unbalances(rotor, unbalances)
    w = jnp.asarray(speeds, dtype=float).reshape(-1)
    M, G, K, C = speed_matrices(rotor, speeds)
    F = _forcing(rotor, nodes, amps, w)

    def one(om, Kw, Cw, f):
        Z = Kw - om**2 * M + 1j * om * (Cw + om * G)
        return jnp.linalg.solve(Z, f)

    return jax.vmap(one)(w, K, C, F)


def _max_real(M, G, K, C, speeds) -> np.ndarray:
    """Largest real part of the finite eigenvalues of ``s^2 M + s (C + Omega G) + K`` per speed."""
    import scipy.linalg

    M, G = np.asarray(M), np.asarray(G)
    N = M.shape[0]
    out = np.empty(len(speeds))
    Z, I = np.zeros((N, N)), np.eye(N)
    B = np.block([[I, Z], [Z, M]])
    for k, om in enumerate(speeds):
        A = np.block([[Z, I], [-np.asarray(K[k]), -(np.asarray(C[k]) + om * G)]])
        lam = scipy.linalg.eigvals(A, B)
        lam = lam[np.isfinite(lam)]
        out[k] = np.max(lam.real) if lam.size else -np.inf
    return out


def rotor_unbalance_response(rotor: Rotor, speeds, unbalances, probes: Optional[Sequence] = None,
                             check_stability: bool = True):
    """Steady unbalance response (U.1) of an FE rotor at chosen DOF, as :class:`rotorjax.response.UnbalanceResponse`.

    Parameters
    ----------
    rotor, unbalances : as :func:`rotor_unbalance_phasors`.
    speeds : (n,) ascending spin speeds, rad/s, each > 0.
    probes : sequence of ``(node, which)``, ``which`` in ``("x", "y", "rx", "ry")``; default
        ``x`` and ``y`` of every shaft node. Labelled ``"NODE.which"`` (the node's name).
    check_stability : bool
        Compute the largest real part of the rotor's eigenvalues at each speed (a dense QZ per
        speed) for ``stable``; False skips it (then ``stable`` is True and ``max_real`` NaN: use it
        only for a rotor known to be stable, e.g. a comparison with a code that does not check).

    Returns
    -------
    :class:`rotorjax.response.UnbalanceResponse` with ``omegas`` = ``frequencies`` = ``speeds``,
    ``phasors`` (n, probes) complex (m or rad), ``stable``, ``max_real`` (1/s); its ``amplitude`` and
    ``phase`` and :func:`rotorjax.critical_speeds` (API 684 peaks, AF, margins) work on it.

    Raises
    ------
    ValueError
        For an empty, non-finite, non-ascending or non-positive speed grid, a bad unbalance or
        probe, or a singular (U.1) at a speed (a pole on the grid).
    """
    from ..analysis import _check_speeds
    from ..response import UnbalanceResponse

    w = _check_speeds(speeds)
    if np.any(w <= 0):
        raise ValueError("rotor_unbalance_response: speeds must be > 0 rad/s (no unbalance force at rest)")
    if probes is None:
        probes = [(i, c) for i in range(rotor.n_nodes) for c in ("x", "y")]
    idx, labels = [], []
    names = rotor.names()
    for p in probes:
        try:
            node, which = p
        except (TypeError, ValueError):
            raise ValueError(f"a probe must be (node, which), got {p!r}") from None
        if which not in DOF_NAMES:
            raise ValueError(f"probe {p!r}: which must be one of {DOF_NAMES}")
        idx.append(rotor.dof(node, which))
        labels.append(f"{names[rotor.node_index(node)]}.{which}")
    Q = np.asarray(rotor_unbalance_phasors(rotor, w, unbalances))
    if not np.all(np.isfinite(Q)):
        raise ValueError("rotor_unbalance_response: the solution is not finite (the dynamic stiffness is singular "
                         "at a speed of the grid)")
    if check_stability:
        M, G, K, C = speed_matrices(rotor, w)
        mr = _max_real(M, G, K, C, w)
    else:
        mr = np.full(w.shape, np.nan)
    stable = mr < 0 if check_stability else np.ones(w.shape, bool)
    return UnbalanceResponse(w, w.copy(), tuple(labels), Q[:, idx], stable, mr)
