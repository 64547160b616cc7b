"""Campbell diagram: tracked modes versus spin speed, whirl, damping, critical speeds.

Method
------
1. One reduced basis for all speeds: the lowest undamped modes of the rotor
   (sparse shift-invert Lanczos) augmented by their static responses to the
   damping, gyroscopic and cross-coupled stiffness matrices (modal truncation
   augmentation, :meth:`_ShiftInvert.reduced_basis`).
2. All speeds at once: the reduced first-order matrices of every speed are stacked
   and solved by one batched :func:`numpy.linalg.eig`.
3. Tracking: the modes at each speed are assigned to those of the previous speed by
   the modal assurance criterion ``MAC = |u^H v|^2 / (|u|^2 |v|^2)`` of their orbit
   vectors ``[x-plane; y-plane]`` (a forward and a backward whirl of the same shape
   have ``MAC = 0``), maximised over the assignment (:func:`scipy.optimize.linear_sum_assignment`).
   Column ``i`` is the same mode at every speed: the ``i``-th lowest non-rigid mode
   at the first speed.
4. Exact values: each tracked eigenpair is polished on the full sparse model by
   nonlinear inverse iteration (quadratic convergence, ~1e-12 relative), so the
   reduction only decides *which* mode is which, never the numbers.
5. Critical speeds: where a tracked frequency crosses an excitation line
   ``omega = h Omega`` (``h = 1`` synchronous), bracketed on the grid and solved by
   Brent's method on the full model (the mode followed from the bracket by MAC).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ._modal import RIGID_TOL, _sorted_modes
from ._rotor import Rotor, warn_if_extrapolated
from ._sparse import DEFAULT_SIGMA, _ShiftInvert

__all__ = ["CampbellDiagram", "CriticalSpeed", "campbell", "log_decrement"]


def log_decrement(damping_ratio):
    """Logarithmic decrement ``delta = 2 pi zeta / sqrt(1 - zeta^2)`` (``zeta`` array-like, 1).

    NaN for ``|zeta| >= 1`` (no oscillation)."""
    z = np.asarray(damping_ratio, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = 2.0 * np.pi * z / np.sqrt(1.0 - z * z)
    return np.where(np.abs(z) < 1.0, out, np.nan)


@dataclasses.dataclass(frozen=True)
class CriticalSpeed:
    """A crossing of a tracked mode with the excitation line ``omega = harmonic * Omega``.

    Attributes
    ----------
    speed : float
        Spin speed ``Omega`` at the crossing, rad/s.
    frequency : float
        Damped natural frequency there (``= harmonic * speed``), rad/s.
    harmonic : float
        Order ``h`` of the excitation line (1: synchronous, e.g. imbalance).
    mode : int
        Column of the tracked mode in :class:`CampbellDiagram`.
    whirl : str
        ``"forward"``, ``"backward"`` or ``"planar"`` at the crossing.
    damping_ratio : float
        ``-Re s / |s|`` at the crossing (1).
    """

    speed: float
    frequency: float
    harmonic: float
    mode: int
    whirl: str
    damping_ratio: float

    @property
    def log_decrement(self) -> float:
        """Logarithmic decrement at the crossing (1)."""
        return float(log_decrement(self.damping_ratio))


@dataclasses.dataclass(frozen=True)
class CampbellDiagram:
    """Tracked natural frequencies versus spin speed (NumPy arrays).

    Column ``i`` of every ``(ns, nm)`` array is the same mode at every speed (the
    ``i``-th lowest non-rigid mode at the first speed, followed by MAC); rigid-body
    and overdamped (real-eigenvalue) modes are left out. Missing entries (a mode lost by tracking) are NaN.

    Attributes
    ----------
    speeds : (ns,) float
        Spin speeds, rad/s (increasing).
    frequencies : (ns, nm) float
        Damped natural frequencies ``|Im s|``, rad/s.
    whirl : (ns, nm) str
        ``"forward"``, ``"backward"`` or ``"planar"``.
    damping_ratios : (ns, nm) float
        ``-Re s / |s|`` (negative: unstable).
    eigenvalues : (ns, nm) complex
        ``s``, 1/s.
    mac : (ns, nm) float
        MAC of each mode with itself at the previous speed (1 at the first speed);
        a low value marks a doubtful assignment (refine the speed grid).
    critical_speeds : tuple of CriticalSpeed
        Crossings with the excitation lines ``harmonics``, sorted by speed.
    harmonics : tuple of float
        Orders ``h`` of the excitation lines ``omega = h Omega`` searched.
    """

    speeds: np.ndarray
    frequencies: np.ndarray
    whirl: np.ndarray
    damping_ratios: np.ndarray
    eigenvalues: np.ndarray
    mac: np.ndarray
    critical_speeds: tuple = ()
    harmonics: tuple = (1.0,)

    @property
    def log_decrements(self) -> np.ndarray:
        """Logarithmic decrements ``2 pi zeta / sqrt(1 - zeta^2)``, ``(ns, nm)``."""
        return log_decrement(self.damping_ratios)

    def branch(self, k: int, whirl: str) -> np.ndarray:
        """Frequency of the ``k``-th (0-based) mode of a given whirl at each speed, ``(ns,)``.

        The modes of that whirl are counted in column order (the order at the first speed)."""
        out = np.full(self.speeds.shape, np.nan)
        for i in range(self.speeds.size):
            f = self.frequencies[i][self.whirl[i] == whirl]
            if f.size > k:
                out[i] = f[k]
        return out


def _mac(U, V):
    """``|U^H V|^2`` for unit columns: (a, b) matrix."""
    return np.abs(U.conj().T @ V) ** 2


def _check_speeds(speeds) -> np.ndarray:
    w = np.atleast_1d(np.asarray(speeds, dtype=float))
    if w.ndim != 1 or w.size == 0:
        raise ValueError("speeds must be a non-empty 1-D array")
    if not np.all(np.isfinite(w)):
        raise ValueError("speeds must be finite")
    if w.size > 1 and not np.all(np.diff(w) > 0):
        raise ValueError("speeds must be strictly increasing")
    return w


def _check_harmonics(harmonics) -> tuple:
    h = tuple(float(v) for v in np.atleast_1d(np.asarray(harmonics, dtype=float)))
    for v in h:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"harmonics must be finite and > 0, got {v!r}")
    return h


class _Reduced:
    """The reduced model of :class:`_ShiftInvert` on one basis, solved for many speeds at once."""

    def __init__(self, problem: _ShiftInvert, m: int):
        Q = problem.reduced_basis(m)
        self.problem = problem
        Mr, Kr, Cr, Gr = (Q.T @ np.asarray(X @ Q) for X in (problem.M, problem.K, problem.C, problem.G))
        # directions without mass (massless DOF; no damping or gyroscopics act there, see
        # _check_gyro_massless) are condensed statically, as in generalized_eigh
        mu, U = np.linalg.eigh(0.5 * (Mr + Mr.T))
        keep = mu > 1e-12 * mu.max()
        T = Q @ U
        Kt, Ct, Gt = (U.T @ X @ U for X in (Kr, Cr, Gr))
        if keep.all():
            Kc, self.Q = Kt, T
        else:
            k, z = np.nonzero(keep)[0], np.nonzero(~keep)[0]
            X = np.linalg.solve(Kt[np.ix_(z, z)], Kt[np.ix_(z, k)])
            Kc = Kt[np.ix_(k, k)] - Kt[np.ix_(k, z)] @ X
            self.Q = T[:, k] - T[:, z] @ X
            Ct, Gt, mu = Ct[np.ix_(k, k)], Gt[np.ix_(k, k)], mu[k]
        self.MiK = Kc / mu[:, None]
        self.MiC = Ct / mu[:, None]
        self.MiG = Gt / mu[:, None]

    def eig(self, speeds):
        """Eigenvalues ``(ns, 2 m')`` and full-model displacement vectors ``(ns, N, 2 m')``."""
        m = self.MiK.shape[0]
        ns = len(speeds)
        gyro = (-1j if self.problem.complex_form else 1.0) * np.asarray(speeds, dtype=float)
        A = np.zeros((ns, 2 * m, 2 * m), dtype=complex if self.problem.complex_form else float)
        A[:, :m, m:] = np.eye(m)
        A[:, m:, :m] = -self.MiK
        A[:, m:, m:] = -self.MiC[None] - gyro[:, None, None] * self.MiG[None]
        s, Z = np.linalg.eig(A)
        return s, np.einsum("nk,skj->snj", self.Q, Z[:, :m, :])


def campbell(
    rotor: Rotor,
    speeds,
    n_modes: int = 8,
    supports: bool = True,
    harmonics: Sequence[float] = (1.0,),
    rigid_tol: float = RIGID_TOL,
    sigma: float = DEFAULT_SIGMA,
) -> CampbellDiagram:
    """Campbell diagram: ``n_modes`` tracked modes over the spin speeds, with critical speeds.

    Parameters
    ----------
    rotor : Rotor
        With concrete parameters. Speed-dependent bearings (:class:`BearingTable`) are
        evaluated at every speed (a ``UserWarning`` when ``speeds`` leave a table's range).
    speeds : (ns,) array_like
        Spin speeds ``Omega``, rad/s, strictly increasing.
    n_modes : int
        Modes tracked (each whirl pair counts twice): the lowest non-rigid ones at the
        first speed.
    supports : bool
        Include bearings (``False``: free-free).
    harmonics : sequence of float
        Orders ``h > 0`` of the excitation lines ``omega = h Omega`` whose crossings
        are reported as critical speeds (default: the synchronous line only); ``()``
        for none.
    rigid_tol : float
        Modes with ``|s| < rigid_tol * omega_max`` are rigid-body modes (left out),
        as in :func:`rotorjax.fem.lowest_modes`.
    sigma : float
        Shift of the sparse solves, rad/s (see :func:`rotorjax.fem.lowest_modes`).

    Returns
    -------
    CampbellDiagram
        Frequencies, whirl, damping of the tracked modes (exact to ~1e-10 relative
        against a dense eigen-solve of the full model) and the critical speeds.
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ValueError(f"n_modes must be a positive integer, got {n_modes!r}")
    n_modes = int(n_modes)
    w = _check_speeds(speeds)
    harmonics = _check_harmonics(harmonics) if len(tuple(np.atleast_1d(harmonics))) else ()
    window = n_modes + max(4, n_modes // 2)

    def reduced(problem, bearings):
        planar = window if problem.complex_form else 2 * window
        return _Reduced(problem, planar + 4 + (problem.n_rigid_max() if not supports or not bearings else 0))

    if supports and rotor.bearing_tables:
        # the bearings change with the speed: one model (and reduced basis) per speed
        warn_if_extrapolated(rotor.bearing_tables, w)
        form = rotor.at_speed(w[0], warn=False).is_isotropic() and all(
            t.is_isotropic() for t in rotor.bearing_tables)
        problem_at = _PerSpeed(rotor, supports, sigma, form)
        s_all, x_all = [], []
        for om in w:
            p = problem_at(om)
            s1, x1 = reduced(p, True).eig([om])
            s_all.append(s1[0])
            x_all.append(x1[0])
    else:
        problem = _ShiftInvert(rotor, supports, sigma)

        def problem_at(om):
            return problem

        s_all, x_all = reduced(problem, rotor.bearings).eig(w)

    ns = w.size
    freq = np.full((ns, n_modes), np.nan)
    zeta = np.full((ns, n_modes), np.nan)
    eig = np.full((ns, n_modes), np.nan + 0j)
    wh = np.full((ns, n_modes), "", dtype=object)
    mac = np.full((ns, n_modes), np.nan)
    vecs = [None] * n_modes  # unit planar orbit vectors of the tracked modes at the previous speed
    states = [[None] * n_modes for _ in range(ns)]  # (s, x) per speed and mode, for the critical speeds

    from scipy.optimize import linear_sum_assignment

    for i, om in enumerate(w):
        problem = problem_at(om)
        s, X, Y, V = problem.orbits(s_all[i], x_all[i])
        x = _displacements(problem, s_all[i], x_all[i])
        rigid = problem.rigid(s, rigid_tol)
        cm, order = _sorted_modes(om, s, X, Y, rigid)
        # oscillating modes only: real (overdamped) eigenvalues have no frequency on the diagram
        cand = [j for j in order if not rigid[j] and abs(s[j].imag) > 1e-9 * abs(s[j])][:window]
        if i == 0:
            pick = {t: cand[t] for t in range(min(n_modes, len(cand)))}
            mac_i = {t: 1.0 for t in pick}
        else:
            live = [t for t in range(n_modes) if vecs[t] is not None]
            if live and cand:
                U = np.stack([vecs[t] for t in live], axis=1)
                Mab = _mac(U, V[:, cand])
                r, c = linear_sum_assignment(-Mab)
                pick = {live[a]: cand[b] for a, b in zip(r, c)}
                mac_i = {live[a]: float(Mab[a, b]) for a, b in zip(r, c)}
            else:  # no mode left to follow (e.g. a free-free rigid rotor: rigid-body modes only)
                pick, mac_i = {}, {}
        D = problem.damping(om)
        for t, j in pick.items():
            sp_, xp = problem.polish(om, s[j], x[:, j], D)
            s1, X1, Y1, V1 = problem.orbits(np.array([sp_]), xp[:, None])
            if s1.size == 0:  # polished onto the conjugate (real form): keep the reduced value
                s1, X1, Y1, V1 = s[j:j + 1], X[:, j:j + 1], Y[:, j:j + 1], V[:, j:j + 1]
                xp = x[:, j]
            one, _ = _sorted_modes(om, s1, X1, Y1, np.zeros(1, bool))
            freq[i, t] = one.frequencies[0]
            zeta[i, t] = one.damping_ratios[0]
            eig[i, t] = one.eigenvalues[0]
            wh[i, t] = one.whirl[0]
            mac[i, t] = mac_i[t] if i == 0 else float(_mac(vecs[t][:, None], V1)[0, 0])
            vecs[t] = V1[:, 0]
            states[i][t] = (s1[0], xp)
        for t in range(n_modes):
            if t not in pick:
                vecs[t] = None
    crit = _critical_speeds(problem_at, w, freq, states, harmonics) if harmonics else ()
    return CampbellDiagram(
        speeds=w,
        frequencies=freq,
        whirl=wh.astype(str),
        damping_ratios=zeta,
        eigenvalues=eig,
        mac=mac,
        critical_speeds=crit,
        harmonics=tuple(harmonics),
    )


def _displacements(problem: _ShiftInvert, s, x):
    """The displacement vectors matching :meth:`_ShiftInvert.orbits`' selection of ``s``."""
    if problem.complex_form:
        return x
    keep = s.imag >= -1e-9 * np.maximum(np.abs(s), 1.0)
    return x[:, keep]


class _PerSpeed:
    """The :class:`_ShiftInvert` problem of a rotor with speed-dependent bearings at a speed (cached)."""

    def __init__(self, rotor: Rotor, supports: bool, sigma: float, complex_form: bool):
        self.rotor, self.supports, self.sigma, self.complex_form = rotor, supports, sigma, complex_form
        self._cache = {}

    def __call__(self, speed: float) -> _ShiftInvert:
        key = float(speed)
        if key not in self._cache:
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = _ShiftInvert(self.rotor.at_speed(key, warn=False), self.supports, self.sigma,
                                            self.complex_form)
        return self._cache[key]


def harmonic_brackets(w, freq, harmonics):
    """The speed intervals where a mode's frequency crosses a harmonic line: yields ``(h, t, i, g)`` for
    each harmonic ``h``, mode (column) ``t`` of ``freq`` (n_speeds, n_modes), rad/s, and grid index ``i``
    with ``g = freq[:, t] - h * w`` (rad/s) finite at ``w[i]`` and ``w[i + 1]`` and changing sign
    between them (``g[i] == 0`` excluded: the previous interval's end). Shared by the FE and the
    closed-loop Campbell diagrams, which follow the mode into the bracket each in its own way."""
    for h in harmonics:
        for t in range(freq.shape[1]):
            g = freq[:, t] - h * w
            for i in range(w.size - 1):
                if not (np.isfinite(g[i]) and np.isfinite(g[i + 1])) or g[i] * g[i + 1] > 0 or g[i] == 0:
                    continue
                yield h, t, i, g


def _critical_speeds(problem_at, w, freq, states, harmonics):
    from scipy.optimize import brentq

    out = []
    for h, t, i, g in harmonic_brackets(w, freq, harmonics):
        (sa, xa), (sb, _) = states[i][t], states[i + 1][t]
        wa, wb = w[i], w[i + 1]
        _, _, _, Va = problem_at(wa).orbits(np.array([sa]), xa[:, None])

        def follow(om):
            s0 = sa + (sb - sa) * (om - wa) / (wb - wa)
            s1, x1 = problem_at(om).polish(om, s0, xa)
            return s1, x1

        def gap(om):
            if om == wa:
                return g[i]
            if om == wb:
                return g[i + 1]
            return abs(follow(om)[0].imag) - h * om

        wc = brentq(gap, wa, wb, xtol=1e-12 * max(abs(wb), 1.0), rtol=1e-15, maxiter=100)
        s1, x1 = follow(wc)
        s2, X2, Y2, V2 = problem_at(wc).orbits(np.array([s1]), x1[:, None])
        if s2.size == 0 or _mac(Va, V2)[0, 0] < 0.5:
            continue  # could not follow the mode into the bracket; the grid is too coarse
        one, _ = _sorted_modes(wc, s2, X2, Y2, np.zeros(1, bool))
        out.append(CriticalSpeed(speed=float(wc), frequency=float(one.frequencies[0]), harmonic=h,
                                 mode=t, whirl=one.whirl[0], damping_ratio=float(one.damping_ratios[0])))
    return tuple(sorted(out, key=lambda c: (c.speed, c.mode)))
