"""Closed-loop Campbell diagram: the modes of rotor + bearings + controller over spin speed.

For each spin speed ``Omega`` the non-adaptive closed loop is linear and time-invariant,

    x' = M(Omega) x,        M(Omega) = A(Omega) - B (K_c + K_f),

with ``A(Omega)`` the plant's linear part with its own levitation law inside (the Jeffcott rotor's
PD, Eq. 5.10; the flexible shaft's ``KF``), ``K_c`` the added controller's static feedback
(:meth:`~rotorjax.controllers.AbstractController.feedback_matrix`: the fixed gain; zero for ADR
with zero gains) and ``K_f`` an optional extra static feedback: ADR with its gains frozen at
``Gp`` is ``u = Gp CG x + Hp phi_d`` (Eq. 4.20, 5.12), i.e. ``K_f = -Gp CG``
(:func:`frozen_gain_feedback`); ``Hp phi_d`` is an input that does not depend on the state and
moves no eigenvalue. Each eigenvalue ``lambda = sigma + i omega_d`` (1/s) with ``omega_d > 0``
is one mode:

- damped natural frequency ``omega_d = Im lambda``, rad/s (Hz: ``omega_d / 2 pi``);
- damping ratio ``zeta = -Re lambda / |lambda|`` (negative: unstable), log decrement
  ``delta = 2 pi zeta / sqrt(1 - zeta^2)`` (:func:`rotorjax.fem.log_decrement`);
- whirl from the mode's orbits at the plant's ``(x, y)`` stations
  (:meth:`~rotorjax.HasRetainerStations.retainer_pairs`): with ``X, Y`` the complex amplitudes
  of ``x(t) = Re(X e^{i omega_d t})``, ``y(t) = Re(Y e^{i omega_d t})``, the whirl ratio
  ``r = s sum -Im(conj(X) Y) / sum (|X|^2 + |Y|^2) / 2`` (``s`` the plant's
  :meth:`~rotorjax.HasRetainerStations.spin_sense``) is the orbits' angular momentum over their
  size: ``r > 0`` forward (turning like the spin), ``r < 0`` backward, ``|r| <= 1e-6`` planar.
  Where two eigenvalues coincide (an isotropic rotor at rest) their eigenvectors span the
  forward and the backward whirl; the basis is turned into the two of extreme ``r`` (the
  generalized eigenvectors of the angular-momentum and the size forms) before classifying.

Modes are tracked over speed by the modal assurance criterion of the state eigenvectors
(as :func:`rotorjax.fem.campbell`). Critical speeds: the speeds where a tracked forward-whirl
frequency crosses an excitation line ``omega_d = h Omega``, bracketed on the grid, the first
guess interpolated linearly and refined by Brent's method on the closed loop's eigenvalues
(the mode followed by MAC from the bracket).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Sequence

import numpy as np

from .fem._campbell import CampbellDiagram, CriticalSpeed, _check_harmonics, harmonic_brackets
from .fem._modal import whirl_ratio

__all__ = ["CAMPBELL_CASES", "closed_loop_campbell", "frozen_gain_feedback"]

CAMPBELL_CASES = {"closed": "closed loop", "springs": "bearings as springs", "free": "free-free"}
"""The cases of a Campbell diagram, ``{name: words for a title}``: the rotor with its magnetic
bearings and controller in closed loop (:func:`closed_loop_campbell`), the FE rotor on its
bearing elements as springs, and the free-free FE rotor (:func:`rotorjax.fem.campbell`)."""

WHIRL_TOL = 1e-6
"""``|r|`` at or below which a mode is planar (the whirl ratio of the module docstring)."""

MAX_DAMPING_RATIO = 1.0 / np.sqrt(2.0)
"""Default largest damping ratio of a mode on the closed-loop diagram: above ``1/sqrt(2)`` a mode
has no resonant peak (a single mode's response ``|1 / (w_n^2 - w^2 + 2 i zeta w_n w)|`` falls
monotonically), so it is neither drawn nor a critical speed. The loop's filter and amplifier
states give such nearly real modes."""

_DEGENERATE_RTOL = 1e-7
"""Eigenvalues closer than this (relative to ``|lambda|``) are one degenerate pair."""


def frozen_gain_feedback(controller, plant, state):
    """``K`` (n_inputs, n_states) with ``u = -K x`` of ``controller`` whose state is frozen at ``state``.

    ``K = -du/dx`` at ``x = 0``: for ADR (Eq. 4.20, 5.12, ``u = Gp CG x + Hp phi_d``) with its
    weights ``dG = dH = 0`` and the state's gains ``Gp``, ``K = -Gp CG``. ``state``: the
    controller's state pytree (:meth:`~rotorjax.controllers.AbstractController.init_state` with
    the gains replaced). A controller with dynamics of its own driven by the plant state (an
    observer) has no frozen static form: ``ValueError`` where the state's rates depend on ``x`` to
    first order at ``x = 0`` (Hp's law with ``dH > 0`` too; Gp's law, quadratic in ``x``, leaves
    the linearisation about ``x = 0`` unchanged).
    """
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree

    def linear_parts(ctrl, plnt, st):
        x0 = jnp.zeros(plnt.n_states)
        K = -jax.jacfwd(lambda x: ctrl.output(0.0, st, x, plnt))(x0)
        dr = jax.jacfwd(lambda x: ravel_pytree(ctrl.rates(0.0, st, x, plnt))[0])(x0)
        return K, dr

    K, dr = eqx.filter_jit(linear_parts)(controller, plant, state)
    if np.any(np.asarray(dr) != 0.0):
        raise ValueError(f"{type(controller).__name__} has states driven linearly by the plant state (an "
                         "observer, or Hp's adaptation law with dH > 0): its gains cannot be frozen into a "
                         "static feedback")
    K = np.asarray(K, dtype=float)
    if not np.all(np.isfinite(K)):
        raise ValueError("the frozen controller's feedback is not finite")
    return K


@functools.cache
def _compiled_matrices():
    """The compiled ``(loop, speeds) -> M(speeds)`` (made once; cached by the loop's structure)."""
    import equinox as eqx
    import jax

    from .analysis import _matrix_fn

    @eqx.filter_jit
    def batch(loop, speeds):
        return jax.vmap(_matrix_fn(loop))(speeds)

    return batch


def _loop_matrices(loop, w):
    """``M(Omega)`` (ns, n, n) at the speeds ``w`` (ns,), rad/s: vmapped, one compiled call."""
    import jax.numpy as jnp

    return np.asarray(_compiled_matrices()(loop, jnp.asarray(np.atleast_1d(w), dtype=float)))


def _station_matrices(plant):
    """``(Dx, Dy)`` (n_pairs, n_states): the x and y displacement rows of the plant's stations,
    times its spin sense on ``Dy`` (so that a positive whirl ratio is forward)."""
    from .plants._capabilities import HasRetainerStations

    if not isinstance(plant, HasRetainerStations):
        raise ValueError(f"{type(plant).__name__} names no (x, y) stations (HasRetainerStations): the whirl of its "
                         "modes is not defined")
    Cd = np.asarray(plant.displacement_matrix(), dtype=float)
    pairs = plant.retainer_pairs()
    ix = [p[0] for p in pairs]
    iy = [p[1] for p in pairs]
    return Cd[ix], float(plant.spin_sense()) * Cd[iy]


def _circularise(s, V, Dx, Dy):
    """Turn the eigenvectors of each degenerate eigenvalue pair into the pair's forward and
    backward whirls (module docstring); ``V`` (n, k) is changed in place and returned."""
    import scipy.linalg

    k = s.size
    used = np.zeros(k, bool)
    for a in range(k):
        if used[a]:
            continue
        grp = [b for b in range(a, k) if not used[b]
               and abs(s[b] - s[a]) <= _DEGENERATE_RTOL * max(abs(s[a]), 1e-300)]
        for b in grp:
            used[b] = True
        if len(grp) < 2:
            continue
        W = V[:, grp]
        X, Y = Dx @ W, Dy @ W
        H = -(X.conj().T @ Y - Y.conj().T @ X) / 2j
        N = 0.5 * (X.conj().T @ X + Y.conj().T @ Y)
        H, N = 0.5 * (H + H.conj().T), 0.5 * (N + N.conj().T)
        mu = np.linalg.eigvalsh(N)
        if mu.min() <= 1e-12 * max(mu.max(), 1e-300):
            continue  # a direction without displacement: no whirl to separate
        _, c = scipy.linalg.eigh(H, N)
        W = W @ c
        V[:, grp] = W / np.linalg.norm(W, axis=0)
    return V


def _modes(M, Dx, Dy, max_zeta):
    """Oscillating modes of one loop matrix ``M`` (n, n): eigenvalues ``(k,)`` with ``Im > 0`` and
    damping ratio below ``max_zeta``, unit eigenvectors ``(n, k)`` and whirl ratios ``(k,)``,
    sorted by frequency."""
    s, V = np.linalg.eig(M)
    mag = np.maximum(np.abs(s), 1e-300)
    keep = (s.imag > 1e-9 * mag) & (-s.real / mag < max_zeta)
    s, V = s[keep], V[:, keep]
    order = np.argsort(s.imag)
    s, V = s[order], V[:, order]
    V = _circularise(s, V, Dx, Dy)
    r = np.array([whirl_ratio(Dx @ V[:, j], Dy @ V[:, j]) for j in range(s.size)])
    return s, V, r


def _whirl_name(r):
    return "forward" if r > WHIRL_TOL else "backward" if r < -WHIRL_TOL else "planar"


def _mac(U, V):
    """``|U^H V|^2 / (|U|^2 |V|^2)``: (a, b)."""
    nu = np.linalg.norm(U, axis=0)
    nv = np.linalg.norm(V, axis=0)
    return np.abs(U.conj().T @ V) ** 2 / np.maximum(np.outer(nu, nv) ** 2, 1e-300)


def closed_loop_campbell(
    loop,
    omegas,
    n_modes: int = 8,
    harmonics: Sequence[float] = (1.0,),
    feedback=None,
    whirl: str | None = "forward",
    max_damping_ratio: float = MAX_DAMPING_RATIO,
) -> CampbellDiagram:
    """Campbell diagram of the non-adaptive closed loop (module docstring): ``n_modes`` tracked
    modes over the speeds, whirl, damping and critical speeds.

    Parameters
    ----------
    loop : rotorjax.ClosedLoop
        Plant and controller; the controller must have a static linear part
        (:meth:`~rotorjax.controllers.AbstractController.feedback_matrix`), the plant ``(x, y)``
        stations (:class:`rotorjax.HasRetainerStations`) and no time-periodic coefficients.
        ``plant.omega`` is replaced by each speed.
    omegas : (ns,) array_like
        Spin speeds ``Omega``, rad/s, strictly ascending, >= 0.
    n_modes : int
        Modes tracked: the ``n_modes`` lowest-frequency oscillating modes at the first speed
        (fewer where the loop has fewer).
    harmonics : sequence of float
        Orders ``h > 0`` of the excitation lines ``omega_d = h Omega`` whose crossings are the
        critical speeds; ``()`` for none.
    feedback : (n_inputs, n_states) array_like or None
        Extra static feedback ``K_f`` (``u = -K_f x`` added), e.g. ADR frozen at its gains
        (:func:`frozen_gain_feedback`); None: none.
    whirl : ``"forward"``, ``"backward"``, ``"planar"`` or None
        Whirl of the crossings reported as critical speeds (None: every whirl).
    max_damping_ratio : float
        Modes with a damping ratio at or above it are left out (:data:`MAX_DAMPING_RATIO`).

    Returns
    -------
    rotorjax.fem.CampbellDiagram
        ``speeds`` (ns,) rad/s; ``frequencies`` (ns, nm) ``Im lambda``, rad/s; ``whirl``,
        ``damping_ratios``, ``eigenvalues`` (1/s), ``mac`` (ns, nm); ``critical_speeds``.
        NaN where a tracked mode is lost (e.g. turned overdamped).
    """
    import jax.numpy as jnp

    from .analysis import _check_speeds
    from .controllers import Parallel, StateFeedback
    from .loop import ClosedLoop

    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ValueError(f"n_modes must be a positive integer, got {n_modes!r}")
    if not (isinstance(max_damping_ratio, (int, float)) and 0 < max_damping_ratio <= 1):
        raise ValueError(f"max_damping_ratio must be in (0, 1], got {max_damping_ratio!r}")
    if whirl not in (None, "forward", "backward", "planar"):
        raise ValueError(f"whirl must be forward, backward, planar or None, got {whirl!r}")
    w = _check_speeds(omegas)
    harmonics = _check_harmonics(harmonics) if len(tuple(np.atleast_1d(harmonics))) else ()
    if loop.plant.period() is not None:
        raise ValueError(f"{type(loop.plant).__name__} is time-periodic (period() is not None): its modes have no "
                         "single frequency per speed (rotorjax.floquet_multipliers)")
    if loop.controller.feedback_matrix(loop.plant) is None:
        raise ValueError(f"{type(loop.controller).__name__} has no static linear feedback to analyse")
    if feedback is not None:
        K = np.asarray(feedback, dtype=float)
        if K.shape != (loop.plant.n_inputs, loop.plant.n_states) or not np.all(np.isfinite(K)):
            raise ValueError(f"feedback must be a finite ({loop.plant.n_inputs}, {loop.plant.n_states}) matrix, got "
                             f"shape {K.shape}")
        loop = ClosedLoop(loop.plant, Parallel((loop.controller, StateFeedback(jnp.asarray(K)))))
    Dx, Dy = _station_matrices(loop.plant)
    mats = _loop_matrices(loop, w)
    if not np.all(np.isfinite(mats)):
        raise ValueError("the closed-loop matrix is not finite on the speed grid")

    from scipy.optimize import linear_sum_assignment

    ns = w.size
    freq = np.full((ns, n_modes), np.nan)
    zeta = np.full((ns, n_modes), np.nan)
    eig = np.full((ns, n_modes), np.nan + 0j)
    wh = np.full((ns, n_modes), "", dtype=object)
    mac = np.full((ns, n_modes), np.nan)
    vecs = [None] * n_modes
    states = [[None] * n_modes for _ in range(ns)]
    for i in range(ns):
        s, V, r = _modes(mats[i], Dx, Dy, max_damping_ratio)
        if i == 0:
            pick = {t: t for t in range(min(n_modes, s.size))}
            mac_i = {t: 1.0 for t in pick}
        else:
            live = [t for t in range(n_modes) if vecs[t] is not None]
            if not live or s.size == 0:
                pick, mac_i = {}, {}
            else:
                Mab = _mac(np.stack([vecs[t] for t in live], axis=1), V)
                ra, cb = linear_sum_assignment(-Mab)
                pick = {live[a]: b for a, b in zip(ra, cb)}
                mac_i = {live[a]: float(Mab[a, b]) for a, b in zip(ra, cb)}
        for t, j in pick.items():
            freq[i, t] = s[j].imag
            zeta[i, t] = -s[j].real / abs(s[j])
            eig[i, t] = s[j]
            wh[i, t] = _whirl_name(r[j])
            mac[i, t] = mac_i[t]
            vecs[t] = V[:, j]
            states[i][t] = (s[j], V[:, j])
        for t in range(n_modes):
            if t not in pick:
                vecs[t] = None
    keep = ~np.all(np.isnan(freq), axis=0)
    crit = _critical_speeds(loop, w, freq, wh, states, harmonics, whirl, Dx, Dy, max_damping_ratio) if harmonics else ()
    column = np.cumsum(keep) - 1  # the columns left once the modes never found are dropped
    crit = tuple(dataclasses.replace(c, mode=int(column[c.mode])) for c in crit if keep[c.mode])
    return CampbellDiagram(speeds=w, frequencies=freq[:, keep], whirl=wh[:, keep].astype(str),
                           damping_ratios=zeta[:, keep], eigenvalues=eig[:, keep], mac=mac[:, keep],
                           critical_speeds=crit, harmonics=tuple(harmonics))


def _critical_speeds(loop, w, freq, wh, states, harmonics, whirl, Dx, Dy, max_zeta):
    from scipy.optimize import brentq

    out = []
    for h, t, i, g in harmonic_brackets(w, freq, harmonics):
        if whirl is not None and not (wh[i, t] == whirl and wh[i + 1, t] == whirl):
            continue
        wa, wb = w[i], w[i + 1]
        va = states[i][t][1]

        def follow(om):
            s, V, r = _modes(_loop_matrices(loop, om)[0], Dx, Dy, max_zeta)
            j = int(np.argmax(_mac(va[:, None], V)[0]))
            return s[j], V[:, j], r[j]

        def gap(om):
            if om == wa:
                return g[i]
            if om == wb:
                return g[i + 1]
            return follow(om)[0].imag - h * om

        guess = wa + (wb - wa) * g[i] / (g[i] - g[i + 1])  # the linear interpolation
        try:
            wc = brentq(gap, wa, wb, xtol=1e-12 * max(abs(wb), 1.0), rtol=1e-14, maxiter=100)
        except ValueError:
            wc = guess
        sc, vc, rc = follow(wc)
        if _mac(va[:, None], vc[:, None])[0, 0] < 0.5:
            continue  # the mode was not followed into the bracket: refine the speed grid
        name = _whirl_name(rc)
        if whirl is not None and name != whirl:
            continue
        out.append(CriticalSpeed(speed=float(wc), frequency=float(sc.imag), harmonic=h, mode=t, whirl=name,
                                 damping_ratio=float(-sc.real / abs(sc))))
    return tuple(sorted(out, key=lambda c: (c.speed, c.mode)))
