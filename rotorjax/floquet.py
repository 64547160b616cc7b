"""Floquet analysis of the non-adaptive loop of a time-periodic plant (e.g. the anisotropic hub, Eq. 5.32-5.36).

For ``dx/dt = A(t) x`` with ``A(t + T) = A(t)`` (``A(t)`` the loop's
:meth:`~rotorjax.ClosedLoop.linear_matrix` at time ``t``, ``T`` the plant's
:meth:`~rotorjax.AbstractPlant.period`), the monodromy matrix ``Phi(T)`` maps a state to
the state one period later. Its eigenvalues are the Floquet multipliers ``mu``: the loop is
asymptotically stable exactly when every ``|mu| < 1``. The Floquet exponents ``ln|mu| / T``
(1/s) are its growth rates; for a constant ``A`` they are the real parts of its eigenvalues,
so they compare directly with :func:`rotorjax.max_real_part` of a time-invariant loop.

Integration of the fundamental matrix: the sixth-order Magnus integrator with three
Gauss-Legendre nodes per step (the review of Blanes, Casas, Oteo & Ros, Phys. Rep. 470 (2009)
151-238; its order is checked in the tests)::

    a1 = h A(c2),  a2 = (sqrt(15) h / 3) (A(c3) - A(c1)),  a3 = (10 h / 3) (A(c3) - 2 A(c2) + A(c1))
    C1 = [a1, a2],  C2 = -[a1, 2 a3 + C1] / 60
    Omega = a1 + a3 / 12 + [-20 a1 - a3 + C1, a2 + C2] / 240,   Phi <- expm(Omega) Phi

with nodes ``c = t + h (1/2 - sqrt(15)/10, 1/2, 1/2 + sqrt(15)/10)``; it is exact for a constant
``A``. Steps per period: given, or by default the fewest with ``h max|lambda(A(0))| <= 0.2``
at each speed (at least 32, rounded up to 32 times a power of 2: :func:`step_counts`). For the anisotropic
hub (dkH = 300 N/m, dcH = 2 N s/m) against scipy's DOP853 integration of the fundamental matrix
(rtol 1e-13): the error of ``Phi(T)`` falls by 64x per halving of ``h`` (order 6); with the
default steps it is 2e-11 relative (Frobenius) at 40 rad/s (128 steps) and below 1e-10
from 10 to 150 rad/s. Speed batches are padded to a multiple of 16 and grouped by step count, so that repeated
analyses reuse a few compiled programs.

At Omega = 0 a rotor's periodic plant has no period (``T = pi / Omega`` is infinite) and constant
coefficients: there the exponents are the real parts of the eigenvalues of ``A(0) - B K`` (checked
constant in t) and the multipliers and the monodromy matrix are undefined (NaN), so speed grids
may start at 0 rad/s. A plant periodic in the fixed frame but time-invariant in a moving frame
(:meth:`~rotorjax.AbstractPlant.invariant_frame`, the hub whose anisotropy turns with it) is
analysed by the eigenvalues of that frame's matrix in :mod:`rotorjax.analysis`; the functions here
still give its Floquet multipliers (the tests compare the two).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .loop import ClosedLoop

MAGNUS_ORDER = 6
"""Order of the Magnus integrator of the fundamental matrix."""
STEP_SCALE = 0.2
"""Default step: ``h max|lambda(A(0))| <= STEP_SCALE`` (dimensionless)."""
MIN_STEPS = 32
"""Fewest steps per period by default (the coefficients' own variation over one period)."""
STEP_QUANTUM = 32
"""Default step counts are rounded up to a multiple of this (fewer distinct compiled programs)."""
CHUNK = 16
"""Speed batches are padded to a multiple of this (fewer distinct compiled programs)."""
MAX_STEPS = 100_000
"""Most steps per period accepted (a speed so low that the period spans this many of the
loop's fastest time constants is refused rather than run for minutes)."""

_C = math.sqrt(15.0) / 10.0


def _comm(X, Y):
    return X @ Y - Y @ X


def _magnus6_step(A_of_t, t0, h):
    """``expm(Omega)`` of one sixth-order Magnus step of ``dPhi/dt = A(t) Phi`` over ``[t0, t0 + h]``."""
    nodes = t0 + h * jnp.array([0.5 - _C, 0.5, 0.5 + _C])
    A1, A2, A3 = jax.vmap(A_of_t)(nodes)
    a1 = h * A2
    a2 = (math.sqrt(15.0) / 3.0) * h * (A3 - A1)
    a3 = (10.0 / 3.0) * h * (A3 - 2.0 * A2 + A1)
    C1 = _comm(a1, a2)
    C2 = -_comm(a1, 2.0 * a3 + C1) / 60.0
    Om = a1 + a3 / 12.0 + _comm(-20.0 * a1 - a3 + C1, a2 + C2) / 240.0
    return jax.scipy.linalg.expm(Om)


def _require_periodic(loop: ClosedLoop, what: str):
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"{what}: expected a ClosedLoop, got {type(loop).__name__}")
    if loop.plant.period() is None:
        raise ValueError(f"{what}: {type(loop.plant).__name__} is time-invariant (period() is None); its "
                         "stability is the eigenvalues of its loop (rotorjax.eigenvalues)")
    if loop.controller.feedback_matrix(loop.plant) is None:
        raise ValueError(f"{what}: {type(loop.controller).__name__} has no static linear feedback to analyse")


def monodromy_matrix(loop: ClosedLoop, steps: int):
    """Monodromy matrix ``Phi(T)`` of the non-adaptive loop at its plant's speed, (n_states, n_states).

    ``Phi`` solves ``dPhi/dt = (A(t) - B K) Phi``, ``Phi(0) = I`` over one period ``T`` (s) of
    :meth:`~rotorjax.AbstractPlant.period`, by ``steps`` (a Python int) sixth-order Magnus steps.
    Traceable in the loop's array fields (``jax.vmap``/``jax.grad``); the plant must be periodic.
    """
    _require_periodic(loop, "monodromy_matrix")
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"monodromy_matrix: steps must be >= 1, got {steps}")
    T = loop.plant.period()
    h = T / steps
    n = loop.plant.n_states

    def body(k, Phi):
        return _magnus6_step(loop.linear_matrix, k * h, h) @ Phi

    return jax.lax.fori_loop(0, steps, body, jnp.eye(n, dtype=jnp.result_type(float)))


def floquet_growth(loop: ClosedLoop, steps: int):
    """Largest Floquet exponent ``ln max|mu| / T`` of the loop at its plant's speed, 1/s (traceable).

    At Omega = 0 (no period; the coefficients constant, which the grid functions check) the
    largest real part of the eigenvalues of ``A(0) - B K``."""
    _require_periodic(loop, "floquet_growth")
    om = jnp.asarray(loop.plant.omega, dtype=float)
    moving = om > 0
    safe = _at_speed(loop, jnp.where(moving, om, 1.0))
    Phi = monodromy_matrix(safe, steps)
    g = jnp.log(jnp.max(jnp.abs(jnp.linalg.eigvals(Phi)))) / safe.plant.period()
    g0 = jnp.max(jnp.real(jnp.linalg.eigvals(loop.linear_matrix())))
    return jnp.where(moving, g, g0)


def _at_speed(loop, omega):
    return eqx.tree_at(lambda l: l.plant.omega, loop, omega)


REST_RTOL = 1e-12
"""Relative tolerance of the check that a periodic plant's coefficients are constant at Omega = 0."""


def check_constant_at_rest(loop: ClosedLoop) -> None:
    """ValueError unless the loop matrix ``A(t) - B K`` at Omega = 0 is the same at t = 0, 0.37 and
    1 s (to :data:`REST_RTOL`): where it has no period the analyses use its eigenvalues."""
    at0 = _at_speed(as_arrays(loop), jnp.asarray(0.0))
    M = [np.asarray(at0.linear_matrix(t)) for t in (0.0, 0.37, 1.0)]
    scale = max(np.abs(M[0]).max(), np.finfo(float).tiny)
    if not all(np.abs(m - M[0]).max() <= REST_RTOL * scale for m in M[1:]):
        raise ValueError(f"{type(loop.plant).__name__}: at 0 rad/s its coefficients still vary with time but it "
                         "has no period there; start the speed grid above 0 rad/s")


def _check_grid(loop, omegas, what):
    from .analysis import _check_speeds

    _require_periodic(loop, what)
    w = _check_speeds(omegas)
    if np.any(w == 0):
        check_constant_at_rest(loop)
    return w


@eqx.filter_jit
def _spectral_scale(loop, w):
    """``(T, max|lambda(A(0))|)`` per speed."""
    def one(om):
        lp = _at_speed(loop, om)
        return lp.plant.period(), jnp.max(jnp.abs(jnp.linalg.eigvals(lp.linear_matrix())))

    return jax.vmap(one)(w)


def default_steps(loop: ClosedLoop, omegas) -> int:
    """Magnus steps per period used when none are given: the fewest with ``h max|lambda(A(0))|
    <= STEP_SCALE`` at every speed > 0 of ``omegas`` (rad/s, >= 0; 0 needs none), rounded up to a
    multiple of :data:`STEP_QUANTUM`, at least :data:`MIN_STEPS`.

    ValueError if that exceeds :data:`MAX_STEPS` (speeds so low that one period holds that many
    of the loop's fastest time constants)."""
    w = _check_grid(loop, omegas, "default_steps")
    w = w[w > 0]
    if w.size == 0:
        return MIN_STEPS
    T, rho = (np.asarray(a)[:w.size] for a in _spectral_scale(as_arrays(loop), _padded(w)))
    need = T * rho / STEP_SCALE
    if not np.all(np.isfinite(need)):
        raise ValueError("default_steps: the loop's matrix is not finite at some speed")
    steps = max(MIN_STEPS, STEP_QUANTUM * int(np.ceil(need.max() / STEP_QUANTUM)))
    if steps > MAX_STEPS:
        raise ValueError(f"Floquet analysis at {w[np.argmax(need)]:g} rad/s needs {steps} steps per period "
                         f"(more than {MAX_STEPS}); start the speed grid higher")
    return steps


def step_counts(loop: ClosedLoop, omegas) -> np.ndarray:
    """Magnus steps per period at each speed of ``omegas`` (rad/s, >= 0), ``(len(omegas),)`` ints:
    the fewest with ``h max|lambda(A(0))| <= STEP_SCALE`` at that speed, rounded up to
    :data:`MIN_STEPS` times a power of 2 (a few distinct compiled programs over a wide grid; a
    multiple of :data:`STEP_QUANTUM` near :data:`MAX_STEPS`); :data:`MIN_STEPS` at 0 rad/s (no
    period). The grid functions use them when no ``steps`` are given, so that the low speeds of
    a grid (long periods) do not set the step count of the high ones. ValueError past
    :data:`MAX_STEPS`, as :func:`default_steps`."""
    w = _check_grid(loop, omegas, "step_counts")
    out = np.full(w.size, MIN_STEPS, dtype=int)
    pos = w > 0
    if not np.any(pos):
        return out
    wp = w[pos]
    T, rho = (np.asarray(a)[:wp.size] for a in _spectral_scale(as_arrays(loop), _padded(wp)))
    need = T * rho / STEP_SCALE
    if not np.all(np.isfinite(need)):
        raise ValueError("step_counts: the loop's matrix is not finite at some speed")
    pow2 = MIN_STEPS * 2 ** np.ceil(np.log2(np.maximum(need / MIN_STEPS, 1.0)))
    quantum = STEP_QUANTUM * np.ceil(need / STEP_QUANTUM)
    n = np.where(pow2 <= MAX_STEPS, pow2, quantum).astype(int)
    if n.max() > MAX_STEPS:
        raise ValueError(f"Floquet analysis at {wp[np.argmax(need)]:g} rad/s needs {n.max()} steps per period "
                         f"(more than {MAX_STEPS}); start the speed grid higher")
    out[pos] = np.maximum(n, MIN_STEPS)
    return out


def as_arrays(loop: ClosedLoop) -> ClosedLoop:
    """The loop with its Python-float leaves as 0-d arrays: compiled programs then depend on
    the loop's structure only, not on its values (``eqx.filter_jit`` treats floats as static)."""
    return jax.tree_util.tree_map(lambda v: jnp.asarray(v) if isinstance(v, (float, int)) and
                                  not isinstance(v, bool) else v, loop)


def _padded(w):
    """``w`` padded with its last value to a multiple of :data:`CHUNK` (jax array)."""
    pad = (-w.size) % CHUNK
    return jnp.asarray(np.concatenate([w, np.full(pad, w[-1])]))


@eqx.filter_jit
def _monodromy_batch(loop, w, steps):
    return jax.vmap(lambda om: monodromy_matrix(_at_speed(loop, om), steps))(w)


def _steps(loop, w, steps):
    if steps is None:
        return default_steps(loop, w)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 1 <= steps <= MAX_STEPS:
        raise ValueError(f"steps must be an integer in [1, {MAX_STEPS}], got {steps!r}")
    return int(steps)


def monodromy_matrices(loop: ClosedLoop, omegas, steps: int | None = None) -> np.ndarray:
    """Monodromy matrices of the non-adaptive loop, one per speed: ``(len(omegas), n, n)``.

    Parameters
    ----------
    loop : a loop whose plant is time-periodic (:meth:`~rotorjax.AbstractPlant.period` not
        None) and whose controller has a static linear feedback; ``plant.omega`` is replaced
        by each speed.
    omegas : ascending speeds, rad/s, >= 0; at 0 (no period) the matrix is NaN.
    steps : Magnus steps per period (None: :func:`step_counts` per speed).

    One compiled, vmapped program over the speeds (per distinct step count).
    """
    w = _check_grid(loop, omegas, "monodromy_matrices")
    out = np.full((w.size, loop.plant.n_states, loop.plant.n_states), np.nan)
    pos = w > 0
    if not np.any(pos):
        return out
    counts = np.full(w.size, _steps(loop, w[pos], steps)) if steps is not None else step_counts(loop, w)
    arrays = as_arrays(loop)
    for n in np.unique(counts[pos]):
        idx = np.nonzero(pos & (counts == n))[0]
        out[idx] = np.asarray(_monodromy_batch(arrays, _padded(w[idx]), int(n)))[:idx.size]
    return out


@eqx.filter_jit
def _rest_eigenvalues(loop):
    return jnp.linalg.eigvals(_at_speed(loop, jnp.asarray(0.0)).linear_matrix())


def periods(loop: ClosedLoop, omegas) -> np.ndarray:
    """The plant's period ``T`` (s) at each speed of ``omegas`` (rad/s, >= 0), ``(len(omegas),)``;
    ``inf`` at 0 rad/s (no period)."""
    w = _check_grid(loop, omegas, "periods")
    T = np.asarray(jax.vmap(lambda om: _at_speed(loop, om).plant.period())(jnp.asarray(w, dtype=float)))
    return np.where(w > 0, T, np.inf)


def floquet_multipliers(loop: ClosedLoop, omegas, steps: int | None = None) -> np.ndarray:
    """Floquet multipliers (eigenvalues of the monodromy matrix) per speed, complex
    ``(len(omegas), n)``, dimensionless, each row by decreasing modulus. Stable where all
    ``|mu| < 1``; NaN at 0 rad/s (no period: :func:`floquet_exponents` are defined there).
    Arguments as :func:`monodromy_matrices`."""
    Phi = monodromy_matrices(loop, omegas, steps)
    mu = np.full(Phi.shape[:2], np.nan + 0j)
    ok = np.all(np.isfinite(Phi), axis=(1, 2))
    if np.any(ok):
        mu[ok] = np.linalg.eigvals(Phi[ok])
    order = np.argsort(-np.abs(mu), axis=1, kind="stable")
    return np.take_along_axis(mu, order, axis=1)


def floquet_exponents(loop: ClosedLoop, omegas, steps: int | None = None) -> np.ndarray:
    """Floquet exponents ``ln|mu| / T`` per speed, ``(len(omegas), n)``, 1/s, each row decreasing
    (``-inf`` for a multiplier that underflows to 0). The first column is the loop's growth
    rate, comparable with the largest real part of a time-invariant loop's eigenvalues. At
    0 rad/s (constant coefficients, no period) the real parts of the eigenvalues of
    ``A(0) - B K``. Arguments as :func:`monodromy_matrices`."""
    mu = floquet_multipliers(loop, omegas, steps)
    T = periods(loop, omegas)
    with np.errstate(divide="ignore", invalid="ignore"):
        ex = np.log(np.abs(mu)) / T[:, None]
    rest = np.asarray(omegas, dtype=float).reshape(-1) == 0
    if np.any(rest):
        ex[rest] = -np.sort(-np.asarray(_rest_eigenvalues(as_arrays(loop))).real)
    return ex


def floquet_growth_rate(loop: ClosedLoop, omegas, steps: int | None = None) -> np.ndarray:
    """Largest Floquet exponent per speed, ``(len(omegas),)``, 1/s: positive exactly where
    ``max |mu| > 1``. Arguments as :func:`monodromy_matrices`."""
    return floquet_exponents(loop, omegas, steps)[:, 0]
