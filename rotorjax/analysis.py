"""Linear analysis of the non-adaptive closed loop (eigenvalues, onset speeds, SPR/ASPR).

- :func:`eigenvalues` / :func:`max_real_part`: eigenvalues of ``A(Omega) - B K``
  for a batch of speeds, vmapped (one batched LAPACK call).
- :func:`onset_speeds`: speeds where the largest real part crosses zero,
  bracketed on a grid and refined by Brent's method to ``1e-8`` relative.
  For the Jeffcott rotor they equal ``omega_n (1 + ce/ci)`` (Section 5.1).
- A time-periodic plant (:meth:`~rotorjax.AbstractPlant.period` not None, e.g. the
  anisotropic hub) is analysed where it is time-invariant (:func:`stability_method`): in the
  moving frame of :meth:`~rotorjax.AbstractPlant.invariant_frame` where it has one and the loop
  is verified invariant there (the hub whose anisotropy turns with the rotor: the eigenvalues of
  ``A(0) - B K + S``, whose real parts are the Floquet exponents); otherwise
  :func:`growth_rate`, :func:`onset_speeds` and :func:`onset_map` use its largest Floquet
  exponent ``ln max|mu| / T`` (:mod:`rotorjax.floquet`) and the eigenvalue functions refuse it.
- :func:`exact_growth_rate` / :func:`exact_onset_speeds`: the same for a plant whose time-domain
  form approximates another model (:meth:`~rotorjax.AbstractPlant.exact_eigenvalues`, e.g.
  hysteretic damping's complex stiffness); None for the others.
- :func:`spr_check`: the sufficient ASPR conditions of Section 4 (Eq. 4.29,
  4.30 and [74]): ``C B`` positive definite and no zeros of ``(A, B, C)`` in
  the closed right half plane (Eq. 5.20, jeff1_ver.m).
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .loop import ClosedLoop
from .params import set_params
from .plants._capabilities import HasSpeedProfile
from .plants._params import MAX_SPEED


def _check_speeds(omegas):
    w = np.asarray(omegas, dtype=float).reshape(-1)
    if w.size == 0:
        raise ValueError("the speed grid is empty")
    if not np.all(np.isfinite(w)):
        raise ValueError("the speed grid contains NaN or inf")
    if np.any(w < 0):
        raise ValueError(f"speeds must be >= 0 rad/s, got {w.min():g}")
    if np.any(w > MAX_SPEED):
        raise ValueError(f"speeds must be <= {MAX_SPEED:g} rad/s (physical range), got {w.max():g}")
    if w.size > 1 and np.any(np.diff(w) <= 0):
        raise ValueError("the speed grid must be strictly ascending")
    return w


def _at_speed(loop: ClosedLoop, omega):
    if isinstance(loop.plant, HasSpeedProfile):
        raise ValueError(f"{type(loop.plant).__name__}: the speed follows a profile (a run-up); the analyses over "
                         "a grid of constant speeds apply to the plant it wraps")
    return eqx.tree_at(lambda l: l.plant.omega, loop, omega)


FRAME_RTOL = 1e-10
"""Relative tolerance of the check that a loop is time-invariant in its plant's
:meth:`~rotorjax.AbstractPlant.invariant_frame` (:func:`stability_method`)."""
_FRAME_TIMES = (0.1371, 0.3711, 0.6180, 0.8127)
"""Fractions of the period at which :func:`stability_method` checks the frame's invariance."""


def _frame_matrix(loop: ClosedLoop):
    """``A(0) - B K``, plus the generator ``S`` of the plant's invariant frame where it has one
    (the loop matrix in that frame), (n, n), 1/s; traceable."""
    M = loop.linear_matrix()
    S = loop.plant.invariant_frame()
    return M if S is None else M + S


@eqx.filter_jit
def _frame_defect(loop, w):
    """Per speed: ``max_t |M'(t) + S M(t) - M(t) S| / (max|M| max|S|)`` over :data:`_FRAME_TIMES`
    of the period, ``M(t) = A(t) - B K``. The frame's matrix ``expm(S t) M(t) expm(-S t) + S`` is
    constant exactly where ``M' = M S - S M`` (its derivative is ``expm(S t) (M' + S M - M S)
    expm(-S t)``): 0 where the loop is invariant in the frame."""
    def one(om):
        lp = _at_speed(loop, om)
        S = lp.plant.invariant_frame()
        T = jnp.where(om > 0, lp.plant.period(), 1.0)

        def at(f):
            t = f * T
            M = lp.linear_matrix(t)
            dM = jax.jacfwd(lp.linear_matrix)(t)
            return jnp.max(jnp.abs(dM + S @ M - M @ S)), jnp.max(jnp.abs(M))

        d, m = jax.vmap(at)(jnp.asarray(_FRAME_TIMES))
        scale = jnp.max(m) * jnp.max(jnp.abs(S))
        return jnp.max(d) / jnp.maximum(scale, jnp.finfo(float).tiny)

    return jax.vmap(one)(w)


def stability_method(loop: ClosedLoop, omegas) -> str:
    """How the non-adaptive loop's stability is decided on the speeds ``omegas`` (rad/s):

    - ``"eigenvalues"``: the plant is time-invariant (``period()`` None): eigenvalues of ``A - B K``;
    - ``"frame_eigenvalues"``: periodic in the fixed frame but time-invariant in the plant's
      :meth:`~rotorjax.AbstractPlant.invariant_frame` ``z = expm(S t) x``, checked at every speed
      (``M' = M S - S M`` for ``M(t) = A(t) - B K``, to :data:`FRAME_RTOL` at four times of the
      period): eigenvalues of ``A(0) - B K + S``,
      whose real parts are the Floquet exponents (the frame change is bounded);
    - ``"floquet"``: periodic with no such frame (or a feedback ``K`` that breaks it): the
      Floquet multipliers (:mod:`rotorjax.floquet`).
    """
    if loop.plant.period() is None:
        return "eigenvalues"
    w = _check_speeds(omegas)
    if loop.plant.invariant_frame() is None or loop.controller.feedback_matrix(loop.plant) is None:
        return "floquet"
    from .floquet import as_arrays

    defect = np.asarray(_frame_defect(as_arrays(loop), jnp.asarray(w)))
    return "frame_eigenvalues" if np.all(defect <= FRAME_RTOL) else "floquet"


def _periodic(loop: ClosedLoop, omegas) -> bool:
    """True where the loop's stability is a Floquet problem (:func:`stability_method`)."""
    return stability_method(loop, omegas) == "floquet"


def _time_invariant(loop: ClosedLoop, what: str, omegas) -> None:
    """ValueError for a loop that is time-periodic in every frame known, whose A(0) says nothing
    about its stability."""
    if _periodic(loop, omegas):
        raise ValueError(f"{what}: {type(loop.plant).__name__} is time-periodic (period() is not None): its "
                         "stability is a Floquet problem (rotorjax.floquet_multipliers; growth_rate, onset_speeds "
                         "and onset_map use it)")


def _frequency_response_plant(loop: ClosedLoop, what: str) -> None:
    """ValueError for a loop whose plant is time-periodic in the fixed frame: it has no frequency
    response of one frequency (each harmonic couples to its sidebands), whatever frame it is
    time-invariant in."""
    if loop.plant.period() is not None:
        raise ValueError(f"{what}: {type(loop.plant).__name__} is time-periodic (period() is not None): it has no "
                         "frequency response of one frequency in the fixed frame")


def _matrix_fn(loop):
    def f(omega):
        return _frame_matrix(_at_speed(loop, omega))

    return f


def closed_loop_matrices(loop: ClosedLoop, omegas):
    """``A(Omega) - B K`` for each speed: array ``(len(omegas), n, n)`` (time-invariant plants; in
    the plant's invariant frame ``A(0) - B K + S`` where :func:`stability_method` says so)."""
    w = _check_speeds(omegas)
    _time_invariant(loop, "closed_loop_matrices", w)
    return jax.vmap(_matrix_fn(loop))(jnp.asarray(w))


@eqx.filter_jit
def _eig_batch(loop, w):
    mats = jax.vmap(_matrix_fn(loop))(w)
    return jnp.linalg.eigvals(mats)


def eigenvalues(loop: ClosedLoop, omegas):
    """Eigenvalues of the non-adaptive loop per speed, complex array ``(len(omegas), n)`` (1/s).

    One compiled call on the default device (one LAPACK ``geev`` per speed on a CPU).
    Not sharded over devices: with two forced host devices, the 20-state shaft's
    batched ``eig`` on both devices at once hung XLA:CPU in 1 of 2 runs (jax 0.10.2,
    measured; the 4-state Jeffcott did not), while time-domain sweeps did not.
    Time-invariant plants, and periodic ones in their invariant frame (:func:`stability_method`;
    there the imaginary parts are the frame's frequencies); another periodic one:
    :func:`rotorjax.floquet_multipliers`."""
    w = _check_speeds(omegas)
    _time_invariant(loop, "eigenvalues", w)
    return np.asarray(_eig_batch(loop, jnp.asarray(w)))


def max_real_part(loop: ClosedLoop, omegas):
    """Largest real part of the loop's eigenvalues per speed, ``(len(omegas),)`` (1/s)."""
    return eigenvalues(loop, omegas).real.max(axis=1)


def sampled_loop_matrix(loop: ClosedLoop, settings):
    """Transition matrix of the non-adaptive loop run as a sampled-data loop, one sample.

    ``settings`` a :class:`rotorjax.Sampled` (its ``fs``, ``velocity`` and ``delay`` enter;
    quantisation, noise, the current limit and the forcing do not: this is the linear,
    unforced loop). With ``Phi, Gamma`` the zero-order-hold discretisation
    (:func:`rotorjax.sampled.discretise`) and ``u_k = -K xm_k`` (``K`` the controller's
    :meth:`~rotorjax.controllers.AbstractController.feedback_matrix`, ``xm`` the measured
    state), the state ``[x_k; q_{k-1} (finite-difference velocities only); u_{k-d} ..
    u_{k-1} (delay d only)]`` advances by the returned matrix, shape
    ``(n + n_q + d m, n + n_q + d m)``. Traceable in the plant's parameters.
    """
    from .sampled import discretise

    plant = loop.plant
    h = settings.h
    Phi, Gam, _, _ = discretise(plant, h)
    n, m = Gam.shape
    K = loop.controller.feedback_matrix(plant)
    K = jnp.zeros((m, n), dtype=Phi.dtype) if K is None else jnp.asarray(K, dtype=Phi.dtype)
    pos, vel = plant.kinematic_pairs()
    diff = settings.velocity == "difference"
    nq = len(pos) if diff else 0
    d = int(settings.delay)
    N = n + nq + d * m
    Mx = jnp.eye(n, dtype=Phi.dtype)
    Mq = jnp.zeros((n, nq), dtype=Phi.dtype)
    if diff:
        p_idx, v_idx = np.asarray(pos), np.asarray(vel)
        Mx = Mx.at[v_idx, :].set(0.0).at[v_idx, p_idx].set(1.0 / h)
        Mq = Mq.at[v_idx, np.arange(nq)].set(-1.0 / h)
    Ux, Uq = -K @ Mx, -K @ Mq  # u_k = Ux x_k + Uq q_{k-1}
    T = jnp.zeros((N, N), dtype=Phi.dtype)
    T = T.at[:n, :n].set(Phi)
    if d == 0:
        T = T.at[:n, :n].add(Gam @ Ux)
        if nq:
            T = T.at[:n, n:n + nq].set(Gam @ Uq)
    else:
        T = T.at[:n, n + nq:n + nq + m].set(Gam)  # the oldest held command
        b = n + nq
        for j in range(d - 1):  # shift the buffer
            T = T.at[b + j * m:b + (j + 1) * m, b + (j + 1) * m:b + (j + 2) * m].set(jnp.eye(m, dtype=Phi.dtype))
        last = b + (d - 1) * m
        T = T.at[last:last + m, :n].set(Ux)
        if nq:
            T = T.at[last:last + m, n:n + nq].set(Uq)
    if nq:
        T = T.at[n:n + nq, np.asarray(pos)].set(jnp.eye(nq, dtype=Phi.dtype))
    return T


@eqx.filter_jit
def _radius_batch(loop, w, settings):
    mats = jax.vmap(lambda om: sampled_loop_matrix(_at_speed(loop, om), settings))(w)
    return jnp.max(jnp.abs(jnp.linalg.eigvals(mats)), axis=-1)


def spectral_radius(loop: ClosedLoop, omegas, settings):
    """Largest eigenvalue modulus ``max |z|`` of the sampled non-adaptive loop per speed
    (:func:`sampled_loop_matrix`), ``(len(omegas),)``, dimensionless: stable below 1."""
    if loop.plant.period() is not None:
        raise ValueError(f"spectral_radius (sampled loop): {type(loop.plant).__name__} is time-periodic (period() "
                         "is not None): its sampled loop is not time-invariant")
    w = _check_speeds(omegas)
    return np.asarray(_radius_batch(loop, jnp.asarray(w), settings))


def growth_rate(loop: ClosedLoop, omegas, settings=None):
    """The loop's exponential growth rate per speed, ``(len(omegas),)``, 1/s: the largest real
    part of the eigenvalues (continuous loop, ``settings`` None) or ``fs ln max|z|`` (sampled
    loop, ``settings`` a :class:`rotorjax.Sampled`; positive exactly where ``max|z| > 1``).
    For a time-periodic plant: the largest real part in its invariant frame, or the largest
    Floquet exponent ``ln max|mu| / T`` (:func:`stability_method`;
    :func:`rotorjax.floquet_growth_rate`, default steps; continuous loop only)."""
    if settings is None and _periodic(loop, omegas):
        from .floquet import floquet_growth_rate

        return floquet_growth_rate(loop, omegas)
    if settings is None:
        return max_real_part(loop, omegas)
    return float(settings.fs) * np.log(spectral_radius(loop, omegas, settings))


def _brent(f, a, b, fa, fb, rtol, max_evals):
    """Brent's root finder on [a, b] with f(a) f(b) < 0. Returns (root, evaluations)."""
    evals = 0
    c, fc = a, fa
    d = e = b - a
    for _ in range(max_evals):
        if fb * fc > 0:
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * np.finfo(float).eps * abs(b) + 0.5 * rtol * abs(b)
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b, evals
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:
                p, q = 2.0 * m * s, 1.0 - s
            else:
                q, r = fa / fc, fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0:
                q = -q
            p = abs(p)
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q
            else:
                d = e = m
        else:
            d = e = m
        a, fa = b, fb
        b = b + (d if abs(d) > tol else (tol if m > 0 else -tol))
        fb = f(b)
        evals += 1
    return b, evals


@dataclass(frozen=True)
class OnsetResult:
    """Onset speeds and how they were found.

    ``speeds``: ascending speeds (rad/s) where max real part crosses zero;
    ``directions``: +1 where the loop becomes unstable with rising speed, -1 where it
    recovers; ``evaluations``: eigen-evaluations spent in refinement, per crossing.
    """

    speeds: tuple[float, ...]
    directions: tuple[int, ...]
    evaluations: tuple[int, ...]


def onset_speeds(loop: ClosedLoop, omegas, rtol: float = 1e-8, max_evals: int = 100,
                 settings=None) -> OnsetResult:
    """Speeds where the non-adaptive loop changes stability, refined to ``rtol`` relative.

    Parameters
    ----------
    loop : the loop to analyse (its ``plant.omega`` is replaced by each speed).
    omegas : ascending speed grid used to bracket the crossings, rad/s.
    rtol : relative tolerance on each speed.
    max_evals : eigen-evaluations allowed per crossing.
    settings : None (the continuous loop: max real part crosses 0) or a
        :class:`rotorjax.Sampled` (the sampled loop: ``max |z|`` crosses 1,
        :func:`growth_rate`).

    A time-periodic plant is analysed as :func:`stability_method` says: the largest real part
    in its invariant frame, or the largest Floquet exponent, which crosses 0 where
    ``max |mu| = 1`` (:mod:`rotorjax.floquet`; the Magnus steps of :func:`rotorjax.floquet.step_counts` at each
    speed evaluated). A crossing between two grid points is found; two crossings between the same pair
    of grid points are not (use a finer grid). An unstable band ``(a, b)`` is the pair of
    speeds ``a`` (direction +1) and ``b`` (-1).
    """
    w = _check_speeds(omegas)
    g = growth_rate(loop, w, settings)
    if settings is None and _periodic(loop, w):
        from .floquet import floquet_growth_rate, step_counts

        def f_one(l, om):  # the batched programs of the grid (floquet.CHUNK speeds, per step count)
            om = float(om)
            return floquet_growth_rate(l, [om], int(step_counts(l, [om])[0]))[0]
    elif settings is None:
        f_one = eqx.filter_jit(lambda l, om: jnp.max(jnp.real(jnp.linalg.eigvals(_frame_matrix(_at_speed(l, om))))))
    else:
        fs = float(settings.fs)
        f_one = eqx.filter_jit(lambda l, om: fs * jnp.log(jnp.max(jnp.abs(jnp.linalg.eigvals(
            sampled_loop_matrix(_at_speed(l, om), settings))))))

    def f(om):
        return float(f_one(loop, jnp.asarray(om, dtype=float)))

    return _sign_changes(f, w, g, rtol, max_evals)


def _sign_changes(f, w, g, rtol: float, max_evals: int) -> "OnsetResult":
    """The speeds where the growth rate ``g`` (on the ascending grid ``w``) changes sign, each
    bracketed by the grid and refined by Brent's method on ``f(omega)`` to ``rtol``."""
    speeds, dirs, evals = [], [], []
    for i in range(len(w) - 1):
        if g[i] == 0.0:
            speeds.append(float(w[i]))
            dirs.append(int(np.sign(g[i + 1])) or 1)
            evals.append(0)
        elif g[i] * g[i + 1] < 0:
            root, k = _brent(f, w[i], w[i + 1], g[i], g[i + 1], rtol, max_evals)
            speeds.append(float(root))
            dirs.append(1 if g[i + 1] > 0 else -1)
            evals.append(k)
    return OnsetResult(tuple(speeds), tuple(dirs), tuple(evals))


def _exact_at(loop: ClosedLoop, omega: float):
    return _at_speed(loop, jnp.asarray(omega, dtype=float)).plant.exact_eigenvalues()


def exact_growth_rate(loop: ClosedLoop, omegas):
    """Largest real part per speed (1/s, ``(len(omegas),)``) of the plant's exact spectrum
    (:meth:`rotorjax.AbstractPlant.exact_eigenvalues`: the model its time-domain form approximates,
    e.g. hysteretic damping's complex stiffness), or None where the plant has none (its linear
    part is exact) or the loop's controller feeds back (the exact spectrum is the plant's alone)."""
    w = _check_speeds(omegas)
    if loop.plant.period() is not None or _exact_at(loop, float(w[0])) is None:
        return None
    K = loop.controller.feedback_matrix(loop.plant)
    if K is None or np.any(np.asarray(K) != 0.0):
        return None
    return np.array([np.max(_exact_at(loop, float(om)).real) for om in w])


def exact_onset_speeds(loop: ClosedLoop, omegas, rtol: float = 1e-10, max_evals: int = 200):
    """Speeds (rad/s) where :func:`exact_growth_rate` changes sign, bracketed on the ascending grid
    ``omegas`` and refined by Brent's method to ``rtol`` (a jump of the growth rate, as where a
    frequency-dependent element's branch changes, is located like a zero crossing); an
    :class:`OnsetResult`, or None where :func:`exact_growth_rate` is None."""
    w = _check_speeds(omegas)
    g = exact_growth_rate(loop, w)
    if g is None:
        return None

    def f(om):
        return float(np.max(_exact_at(loop, om).real))

    return _sign_changes(f, w, g, rtol, max_evals)


@dataclass(frozen=True)
class OnsetMap:
    """A stability map and its onset curve (:func:`onset_map`).

    ``omegas`` (n,) rad/s; ``values`` (M,) of the varied parameter; ``max_real`` (n, M) 1/s,
    the growth rate (the largest real part, ``fs ln max|z|`` for a sampled loop, the largest
    Floquet exponent ``ln max|mu| / T`` for a time-periodic plant);
    ``onsets``: per value, the ascending speeds (rad/s) where it changes sign, refined to ``rtol``; ``directions``: +1 (becomes unstable with rising speed) or -1;
    ``method``: :func:`stability_method` of the loop.
    """

    name: str
    omegas: np.ndarray
    values: np.ndarray
    max_real: np.ndarray
    onsets: tuple
    directions: tuple
    method: str = "eigenvalues"


def _map_fn(loop, name, settings=None, steps=None):
    def g(omega, value):
        lp = set_params(_at_speed(loop, omega), {name: value}, validate=False)
        if steps is not None:  # a time-periodic plant: the largest Floquet exponent
            from .floquet import floquet_growth

            return floquet_growth(lp, steps)
        if settings is None:
            return jnp.max(jnp.real(jnp.linalg.eigvals(_frame_matrix(lp))))
        return float(settings.fs) * jnp.log(jnp.max(jnp.abs(jnp.linalg.eigvals(sampled_loop_matrix(lp, settings)))))

    return g


@eqx.filter_jit
def _grid_growth(loop, name, omegas, values, settings=None, steps=None):
    g = _map_fn(loop, name, settings, steps)
    return jax.vmap(lambda v: jax.vmap(lambda w: g(w, v))(omegas))(values)  # (M, n)


@eqx.filter_jit
def _bisect(loop, name, lo, hi, glo, vals, iterations, settings=None, steps=None):
    """All brackets at once: ``iterations`` bisection steps of every ``[lo, hi]`` (K,)."""
    g = jax.vmap(_map_fn(loop, name, settings, steps))

    def body(_, carry):
        lo, hi, glo = carry
        mid = 0.5 * (lo + hi)
        gm = g(mid, vals)
        same = jnp.sign(gm) == jnp.sign(glo)  # the root is in [mid, hi]
        return jnp.where(same, mid, lo), jnp.where(same, hi, mid), jnp.where(same, gm, glo)

    lo, hi, _ = jax.lax.fori_loop(0, iterations, body, (lo, hi, glo))
    return 0.5 * (lo + hi)


def onset_map(loop: ClosedLoop, name: str, values, omegas, rtol: float = 1e-8, chunk: int = 200_000,
              settings=None) -> OnsetMap:
    """Growth rate of the non-adaptive loop over speed x one parameter, and every onset.

    Parameters
    ----------
    loop : the loop (``plant.omega`` and the parameter ``name`` are replaced).
    name : a plant parameter (:func:`rotorjax.set_params` name), not ``omega``.
    values : (M,) values of ``name``, in its unit. omegas : (n,) ascending speeds, rad/s.
    rtol : relative tolerance of each onset speed (absolute ``rtol * max(omegas)`` near 0).
    chunk : matrices per compiled evaluation of the grid (memory bound).
    settings : None (the continuous loop: the largest real part, 1/s) or a
        :class:`rotorjax.Sampled` (the sampled loop: ``fs ln max|z|``, 1/s, :func:`growth_rate`).

    A time-periodic plant's map is the largest real part in its invariant frame or its largest
    Floquet exponent (1/s; onsets where ``max |mu| = 1``; :func:`stability_method`, checked at
    every value of ``name`` at the grid's first, middle and last speed), with the Magnus steps of
    :func:`rotorjax.floquet.step_counts` per speed taken as the most any value of ``name`` needs (a crossing between 0 and the next grid speed
    is refined by :func:`onset_speeds`). The grid is evaluated in compiled batches; every sign change of every row is then
    bracketed by its two grid speeds and all brackets are refined at once by bisection in
    one compiled program (``ceil(log2(width / tol))`` steps, each one batched eigenvalue
    evaluation of all brackets). A crossing between two grid points is found; two
    crossings between the same pair of grid points are not (use a finer grid).
    """
    w = _check_speeds(omegas)
    vals = np.asarray(values, dtype=float).reshape(-1)
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ValueError(f"onset_map: values of {name} must be a non-empty finite grid")
    if name == "omega":
        raise ValueError("onset_map: vary a parameter other than omega (the speed axis)")
    steps = None
    method = "eigenvalues"
    if loop.plant.period() is not None:
        if settings is not None:
            raise ValueError(f"onset_map of the sampled loop: {type(loop.plant).__name__} is time-periodic "
                             "(period() is not None): its sampled loop is not time-invariant")
        from .floquet import as_arrays

        probe = np.unique([w.min(), w[w.size // 2], w.max()])  # the frame's check: three speeds per value
        methods = {stability_method(set_params(loop, {name: v}), probe) for v in vals}
        method = "floquet" if "floquet" in methods else "frame_eigenvalues"
        if method == "floquet":  # steps per speed: the most any value needs
            from .floquet import step_counts

            steps = np.max([step_counts(set_params(loop, {name: v}), w) for v in vals], axis=0)
        loop = as_arrays(loop)  # one compiled program per loop structure
    per = max(1, int(chunk) // max(1, w.size))
    groups = [(np.arange(w.size), None)] if steps is None else \
        [(np.nonzero(steps == n)[0], int(n)) for n in np.unique(steps)]  # speeds by Magnus step count
    g = np.empty((w.size, vals.size))
    for cols, n in groups:
        rows = [np.asarray(_grid_growth(loop, name, jnp.asarray(w[cols]), jnp.asarray(vals[i:i + per]), settings, n))
                for i in range(0, vals.size, per)]
        g[cols] = np.concatenate(rows, axis=0).T  # (n, M)
    s = np.sign(g)
    cross = (s[:-1] * s[1:] < 0)  # (n - 1, M)
    i_idx, j_idx = np.nonzero(cross)
    exact_i, exact_j = np.nonzero(g[:-1] == 0.0)
    onsets = [[] for _ in range(vals.size)]
    dirs = [[] for _ in range(vals.size)]
    for i, j in zip(exact_i, exact_j):
        onsets[j].append(float(w[i]))
        dirs[j].append(int(np.sign(g[i + 1, j])) or 1)
    if i_idx.size and steps is not None and w[0] == 0.0:  # Floquet: more steps below the grid's lowest speed > 0
        for i, j in zip(i_idx[i_idx == 0], j_idx[i_idx == 0]):
            first = onset_speeds(set_params(loop, {name: vals[j]}), w[:2], rtol=rtol)
            onsets[j].extend(first.speeds)
            dirs[j].extend(first.directions)
        keep = i_idx > 0
        i_idx, j_idx = i_idx[keep], j_idx[keep]
    if i_idx.size:
        lo, hi = w[i_idx], w[i_idx + 1]
        tol = np.where(lo > 0, rtol * lo, rtol * hi)  # relative to the smallest speed the root can be
        iterations = int(np.ceil(np.log2(np.max((hi - lo) / tol)))) + 1
        per_bracket = np.zeros(i_idx.size, dtype=int) if steps is None else np.maximum(steps[i_idx], steps[i_idx + 1])
        roots = np.empty(i_idx.size)
        for n in np.unique(per_bracket):
            k = per_bracket == n
            roots[k] = np.asarray(_bisect(loop, name, jnp.asarray(lo[k]), jnp.asarray(hi[k]),
                                          jnp.asarray(g[i_idx[k], j_idx[k]]), jnp.asarray(vals[j_idx[k]]), iterations,
                                          settings, None if steps is None else int(n)))
        for r, i, j in zip(roots, i_idx, j_idx):
            onsets[j].append(float(r))
            dirs[j].append(1 if g[i + 1, j] > 0 else -1)
    order = [np.argsort(o) for o in onsets]
    onsets = tuple(tuple(np.asarray(o)[k].tolist()) for o, k in zip(onsets, order))
    dirs = tuple(tuple(np.asarray(d, dtype=int)[k].tolist()) for d, k in zip(dirs, order))
    return OnsetMap(name, w, vals, g, onsets, dirs, method)


@dataclass(frozen=True)
class SPRReport:
    """Sufficient ASPR conditions for the triple (A, B, C) (Section 4, [74]).

    ``CB``: the product C B; ``CB_positive_definite``: its symmetric part is
    positive definite; ``zeros``: transmission zeros of (A, B, C, 0);
    ``minimum_phase``: all zeros have negative real part; ``aspr``: both hold.
    """

    CB: np.ndarray
    CB_positive_definite: bool
    zeros: np.ndarray
    minimum_phase: bool

    @property
    def aspr(self) -> bool:
        return self.CB_positive_definite and self.minimum_phase


def transmission_zeros(A, B, C) -> np.ndarray:
    """Transmission zeros of the square system ``(A, B, C, 0)``.

    With ``C B`` invertible they are the eigenvalues of the zero dynamics
    ``N^T (I - B (CB)^-1 C) A N``, ``N`` an orthonormal basis of ``ker C``
    (n - m zeros, numpy only). With ``C B`` singular (relative degree > 1, e.g.
    the shaft's Eq. 5.102 CG) they are the finite generalized eigenvalues of the
    Rosenbrock pencil (scipy).
    """
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    CB = C @ B
    if CB.shape[0] != CB.shape[1]:
        raise ValueError(f"transmission_zeros needs a square system, C B has shape {CB.shape}")
    if np.linalg.matrix_rank(CB) < CB.shape[0]:
        return _pencil_zeros(A, B, C)
    _, s, vh = np.linalg.svd(C)
    N = vh[len(s[s > 1e-12 * s[0]]) :].T
    P = np.eye(A.shape[0]) - B @ np.linalg.solve(CB, C)
    return np.linalg.eigvals(N.T @ P @ A @ N)


def _pencil_zeros(A, B, C) -> np.ndarray:
    """Finite generalized eigenvalues of the Rosenbrock pencil ``[[A, B], [C, 0]] - s [[I, 0], [0, 0]]``
    (any relative degree). Needs scipy (the ``test``/``bench`` extras); without it a
    ValueError says so."""
    try:
        import scipy.linalg
    except ImportError:  # pragma: no cover - scipy is in the test extra
        raise ValueError("transmission_zeros: C B is singular; the pencil form needs scipy (pip install scipy)") from None
    n, m = A.shape[0], B.shape[1]
    P = np.block([[A, B], [C, np.zeros((C.shape[0], m))]])
    Q = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((C.shape[0], n + m))]])
    w = scipy.linalg.eigvals(P, Q)
    finite = np.isfinite(w) & (np.abs(w) < 1e12)
    return np.sort_complex(w[finite])


def spr_check(A, B, C) -> SPRReport:
    """Check ``C B > 0`` and the zeros of ``(A, B, C)`` (Eq. 5.20; jeff1_ver.m)."""
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    CB = C @ B
    sym = 0.5 * (CB + CB.T)
    pd = bool(CB.shape[0] == CB.shape[1] and np.all(np.linalg.eigvalsh(sym) > 0))
    try:
        z = transmission_zeros(A, B, C)
    except ValueError:
        z = np.array([], dtype=complex)
        return SPRReport(CB, pd, z, False)
    return SPRReport(CB, pd, z, bool(np.all(z.real < 0)))


def _critical_eig(A):
    """Eigenvalue with the largest real part and its right/left eigenvectors (numpy)."""
    lam, V = np.linalg.eig(A)
    i = int(np.argmax(lam.real))
    lamT, W = np.linalg.eig(A.conj().T)
    j = int(np.argmin(np.abs(lamT.conj() - lam[i])))
    return lam[i], V[:, i], W[:, j]


def eigenvalue_derivative(loop: ClosedLoop, name: str, omega: float) -> complex:
    """d(lambda_max)/d(parameter ``name``) of the non-adaptive loop at speed ``omega``.

    First-order perturbation of a simple eigenvalue: ``dlambda = w^H (dA) v / (w^H v)``
    with ``v``, ``w`` its right and left eigenvectors and ``dA`` the exact derivative
    of ``A - B K`` (``jax.jacfwd`` through the plant). ``name``: ``"omega"`` or any
    plant parameter of :func:`rotorjax.parameter_names`. Units: 1/s per unit of ``name``.
    """
    from .params import get_param, set_params

    _time_invariant(loop, "eigenvalue_derivative", [float(omega)])
    base = _at_speed(loop, jnp.asarray(float(omega)))
    p0 = jnp.asarray(get_param(base, name), dtype=float)
    A = np.asarray(_frame_matrix(base))
    lam, v, w = _critical_eig(A)
    dA = np.asarray(jax.jacfwd(lambda p: _frame_matrix(set_params(base, {name: p})))(p0))
    return complex(w.conj() @ dA @ v / (w.conj() @ v))


def onset_sensitivity(loop: ClosedLoop, name: str, onset_speed: float) -> float:
    """d(onset speed)/d(parameter ``name``) by the implicit function theorem, rad/s per unit.

    At the onset ``sigma(Omega*, p) = Re lambda_max = 0``, so
    ``dOmega*/dp = -(d sigma/dp) / (d sigma/dOmega)`` with both derivatives from
    :func:`eigenvalue_derivative`. Raises if ``name`` is ``omega`` or the crossing is
    tangential (``d sigma/dOmega = 0``).
    """
    if name == "omega":
        raise ValueError("onset_sensitivity: the parameter must not be omega itself")
    ds_dp = eigenvalue_derivative(loop, name, onset_speed).real
    ds_dw = eigenvalue_derivative(loop, "omega", onset_speed).real
    if ds_dw == 0.0:
        raise ValueError(f"onset at {onset_speed} rad/s is tangential (d sigma/d Omega = 0)")
    return -ds_dp / ds_dw
