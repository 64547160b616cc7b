"""A causal constant-loss element: Maxwell arms and a relaxed spring fitted to the loss ``eta kr`` over a band.

Hysteretic (structural) damping adds to an elastic stiffness ``kr`` the loss ``i eta kr sign(w)``:
a loss independent of the frequency ``w``, and no storage. It is not causal, so it has no
time-domain form; what has one is a relaxed spring ``k0`` in parallel with Maxwell arms (a
spring ``k_j`` in series with a dashpot ``k_j tau_j``)::

    K_add(s) = eta kr (g0 + sum_j g_j tau_j s / (1 + tau_j s)),

``s`` the Laplace variable, frequencies and times in units of a reference frequency ``w_ref``.

Relaxation times ``tau_j``: log-spaced, ``1/tau`` from half the band's lower end to twice its
upper end. Weights ``g_j``: least squares of ``Im K_add(i w) = eta kr`` at 200 log-spaced
frequencies of the band (a linear solve independent of ``eta``: the element scales with
``eta kr``). Relaxed spring ``g0``: ``Re K_add(i w_ref) = 0``, so the element adds no storage at
the reference frequency (for the Jeffcott rotor ``omega_n``, the whirl at rest), and ``g0 < 0``.

Kramers-Kronig: a causal loss that is constant over the band has a storage that rises with
frequency, ``Re K_add(i w) ~ (2/pi) eta kr ln(w / w_ref)`` inside the band; this is the part of
the complex modulus ``i eta kr sign(w)`` no causal element can have. Below the band the loss
falls to zero (``K_add(0) = eta kr g0``, real): at zero relative frequency a causal element
has no loss.

Fit error (:func:`fit_error`), 6 arms over ``[0.1, 10]``:
loss within 0.49 % of ``eta kr`` over the band; storage ``|Re K_add| <= 0.067 eta kr`` over
``[0.9, 1.1]``, ``0.44 eta kr`` over ``[0.5, 2]``, ``1.5 eta kr`` over the whole band (the
Kramers-Kronig rise); ``g0 = -2.69``; all ``g_j > 0`` (passive).
"""

from __future__ import annotations

import functools

import numpy as np

SAMPLES = 200
"""Frequencies of the least-squares fit (log-spaced over the band)."""


def branch_roots(roots_of, omega: float, h: float) -> np.ndarray:
    """The eigenvalues (1/s, complex) of a rotor with the loss ``i h sign(w_rel)`` of a rotating
    element, ``w_rel = Im(lambda) - omega`` its whirl relative to the rotation (``omega``, rad/s):
    ``roots_of(s)`` gives the eigenvalues of the branch ``sign(w_rel) = s`` (s = +-1, the loss
    ``i h s`` in place), and a root is kept where its relative whirl has the branch's sign (or is
    zero), with the conjugates (the modes of ``z-bar``). ``h = 0``: one branch holds every root."""
    roots = []
    for s in (1.0, -1.0):
        for lam in roots_of(s):
            rel = lam.imag - omega
            if rel * s > 0 or rel == 0 or h == 0.0:
                roots.append(lam)
        if h == 0.0:
            break
    roots = np.asarray(roots, dtype=complex)
    return np.concatenate([roots, roots.conj()])


def check_arms(model: str, n, band) -> None:
    """ValueError (naming ``model``) unless ``n`` is an integer number of arms in [1, 50] and
    ``band`` a valid band (:func:`relaxation_times`)."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 50:
        raise ValueError(f"{model} maxwell_elements must be an integer in [1, 50], got {n!r}")
    relaxation_times(n, band)


def passive_relaxed_weight(model: str, n: int, band, reference: str) -> float:
    """``g0`` of :func:`fit_weights` after checking that every arm's weight is >= 0 (a passive fit);
    ValueError naming ``model`` and the fit's ``reference`` frequency otherwise."""
    _, g0, g = fit_weights(n, band)
    if np.any(g < 0.0):
        raise ValueError(f"{model}: the Maxwell fit over {band} x {reference} with {n} "
                         "arms has negative arms (not passive); use fewer arms or widen the band")
    return g0


def relaxation_times(n: int, band: tuple[float, float]) -> np.ndarray:
    """``tau_j`` (n,), in units of 1/(reference frequency): ``1/tau`` log-spaced over ``[lo/2, 2 hi]``."""
    lo, hi = (float(b) for b in band)
    if not (n >= 1 and 0.0 < lo < hi and np.isfinite(hi)):
        raise ValueError(f"Maxwell fit: needs n >= 1 arms and a band 0 < lo < hi, got n = {n}, band = {band}")
    return 1.0 / np.geomspace(lo / 2.0, 2.0 * hi, n)


def arm_response(tau, w):
    """``(Re, Im)`` of ``tau s / (1 + tau s)`` at ``s = i w``: arrays ``(len(w), len(tau))`` (numpy)."""
    wt = np.asarray(w, dtype=float)[:, None] * np.asarray(tau, dtype=float)[None, :]
    return wt**2 / (1.0 + wt**2), wt / (1.0 + wt**2)


@functools.lru_cache(maxsize=32)
def fit_weights(n: int, band: tuple[float, float]):
    """``(tau, g0, g)`` of the element per unit ``eta kr`` (numpy): relaxation times ``tau`` (n,) in
    units of 1/(reference frequency), the relaxed spring ``g0`` (float) and the arms' weights ``g``
    (n,), with ``Im K_add = 1`` over ``band`` (least squares) and ``Re K_add = 0`` at the reference
    frequency 1."""
    n, band = int(n), (float(band[0]), float(band[1]))
    tau = relaxation_times(n, band)
    _, I = arm_response(tau, np.geomspace(band[0], band[1], SAMPLES))
    g = np.linalg.lstsq(I, np.ones(SAMPLES), rcond=None)[0]
    R1, _ = arm_response(tau, [1.0])
    g.setflags(write=False)
    tau.setflags(write=False)
    return tau, float(-(R1 @ g)[0]), g


def added_stiffness(g0, g, tau, w) -> np.ndarray:
    """``K_add(i w) / (eta kr) = g0 + sum_j g_j i w tau_j / (1 + i w tau_j)`` (numpy, complex (len(w),));
    ``w`` may be negative (``K_add(-i w)`` is the conjugate)."""
    w = np.asarray(w, dtype=float)
    R, I = arm_response(tau, np.abs(w))
    return g0 + R @ np.asarray(g, dtype=float) + 1j * np.sign(w) * (I @ np.asarray(g, dtype=float))


def fit_error(n: int, band: tuple[float, float], within=None, points: int = 2000) -> tuple[float, float]:
    """``(storage, loss)``: ``max |Re K_add| / (eta kr)`` and ``max |Im K_add / (eta kr) - 1|`` of the
    fit, over ``within`` (default: the band; ``points`` log-spaced frequencies in units of the
    reference frequency), 1."""
    lo, hi = band if within is None else within
    tau, g0, g = fit_weights(n, band)
    K = added_stiffness(g0, g, tau, np.geomspace(lo, hi, points))
    return float(np.max(np.abs(K.real))), float(np.max(np.abs(K.imag - 1.0)))
