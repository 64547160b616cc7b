"""Steady-state unbalance response of the non-adaptive loop against speed, API 684 style.

At each constant speed ``Omega`` the linear loop ``dx/dt = A(Omega) x + f(t)``
(:meth:`rotorjax.ClosedLoop.linear_matrix`, the plant's forcing :meth:`~rotorjax.AbstractPlant.forcing`)
is driven by the imbalance at the synchronous frequency ``w = plant.synchronous_frequency``. Writing
the forcing as ``f(t) = Re(F e^{i w t})``, the steady state is ``x(t) = Re(X e^{i w t})`` with

    (i w I - A(Omega)) X = F,        D = Cd X,

``Cd`` the displacement matrix (:meth:`~rotorjax.AbstractPlant.displacement_matrix`). Each
displacement signal is then ``|D_k| cos(w t + arg D_k)``: ``amplitude = |D_k|`` (m) and
``phase = arg D_k`` (rad), referred to the forcing's own time origin (the imbalance at its
``phase`` parameter at ``t = 0``). The phasor ``F`` is read from the plant's forcing at two times,
``F = f(0) - i f(pi / (2 w))``, and checked at two more: a forcing that is not one sinusoid at
``w`` is refused.

A steady state exists only where the loop is asymptotically stable (largest real part of the
eigenvalues of ``A(Omega)`` < 0). Elsewhere :func:`unbalance_response` still returns the phasor
solution (it is the particular solution of the linear ODE) with ``stable`` False; the command
line writes ``null`` there, the figure leaves it out, and the peak search does not use it.

:func:`critical_speeds` reads the amplitude curve the way API 684 does: each resonance peak
``N_c``, its half-power speeds ``N_1 < N_c < N_2`` (amplitude ``peak / sqrt 2``), the
amplification factor ``AF = N_c / (N_2 - N_1)`` and, against an operating range
``[N_min, N_max]``, the required separation margin (API 617/684: none for ``AF < 2.5``;
``min(16, 17 (1 - 1 / (AF - 1.5)))`` % below the range; ``min(26, 10 + 17 (1 - 1 / (AF - 1.5)))`` %
above it) and the actual one (``100 (N_min - N_c) / N_min`` below, ``100 (N_c - N_max) / N_max``
above; negative inside the range).
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .analysis import _at_speed, _check_speeds, _frequency_response_plant
from .loop import ClosedLoop

_CHECK_ANGLES = (1.0, 2.5)  # rad: where the forcing is compared with its phasor
_FORCING_RTOL = 1e-9


def _phasor_at(loop: ClosedLoop, omega):
    """``(D, F-residual, |F|, A)`` of the loop at one speed (traceable)."""
    lp = _at_speed(loop, omega)
    plant = lp.plant
    w = plant.synchronous_frequency
    F = plant.forcing(0.0) - 1j * plant.forcing(0.5 * jnp.pi / w)
    resid = jnp.asarray(0.0)
    for a in _CHECK_ANGLES:
        t = a / w
        resid = jnp.maximum(resid, jnp.max(jnp.abs(plant.forcing(t) - jnp.real(F * jnp.exp(1j * a)))))
    A = lp.linear_matrix()
    n = A.shape[0]
    X = jnp.linalg.solve(1j * w * jnp.eye(n) - A, F)
    D = plant.displacement_matrix() @ X
    return D, resid, jnp.max(jnp.abs(F)), A


def unbalance_phasors(loop: ClosedLoop, omegas):
    """Complex displacement phasors ``D`` (len(omegas), k), m, of the steady synchronous response
    (module docstring: ``(i w I - A) X = F``, ``D = Cd X``), one ``jax.vmap`` over the speeds
    ``omegas`` (rad/s, a jnp array). Traceable and differentiable in the loop's parameters and the
    speeds (``jax.grad`` of ``|D|``); no check of the speeds or of stability here
    (:func:`unbalance_response` does both)."""
    return jax.vmap(lambda om: _phasor_at(loop, om)[0])(jnp.asarray(omegas, dtype=float))


@eqx.filter_jit
def _batch(loop, w):
    def one(om):
        D, resid, fmax, A = _phasor_at(loop, om)
        return D, resid, fmax, jnp.max(jnp.real(jnp.linalg.eigvals(A)))

    return jax.vmap(one)(w)


@dataclass(frozen=True)
class UnbalanceResponse:
    """The steady synchronous response per speed (:func:`unbalance_response`).

    ``omegas`` (n,) rad/s; ``frequencies`` (n,) rad/s, the forcing's (``synchronous_frequency``);
    ``labels`` the k displacement signals; ``phasors`` (n, k) complex, m (each signal is
    ``|D| cos(w t + arg D)``); ``stable`` (n,) bool, whether a steady state exists (largest real
    part ``max_real`` (n,), 1/s, < 0).
    """

    omegas: np.ndarray
    frequencies: np.ndarray
    labels: tuple
    phasors: np.ndarray
    stable: np.ndarray
    max_real: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        """``|D|`` (n, k), m (the phasor solution also where ``stable`` is False)."""
        return np.abs(self.phasors)

    @property
    def phase(self) -> np.ndarray:
        """``arg D`` (n, k), rad in (-pi, pi]."""
        return np.angle(self.phasors)


def unbalance_response(loop: ClosedLoop, omegas) -> UnbalanceResponse:
    """Steady-state synchronous unbalance response of the non-adaptive loop at each speed.

    Parameters
    ----------
    loop : the loop (its controller's static feedback included, :meth:`ClosedLoop.linear_matrix`;
        a nonlinear plant is linearised at the origin). Its ``plant.omega`` is replaced by each speed.
    omegas : (n,) ascending speeds, rad/s, each > 0.

    Returns
    -------
    :class:`UnbalanceResponse`. One compiled, vmapped evaluation of all speeds. Time-periodic
    plants and speed profiles are refused (no single-frequency steady state); a forcing that is
    not one sinusoid at the synchronous frequency, or is zero at every speed (no imbalance), is
    refused with ``ValueError``.
    """
    _frequency_response_plant(loop, "unbalance_response")
    w = _check_speeds(omegas)
    if np.any(w <= 0):
        raise ValueError("unbalance_response: speeds must be > 0 rad/s (no imbalance forcing at rest)")
    D, resid, fmax, mr = (np.asarray(a) for a in _batch(loop, jnp.asarray(w)))
    if not np.all(np.isfinite(D)):
        raise ValueError("unbalance_response: the phasor solution is not finite (i w I - A singular at a speed)")
    if np.all(fmax == 0.0):
        raise ValueError("unbalance_response: the plant's imbalance forcing is zero at every speed; set its "
                         "imbalance (the CLI's --imbalance)")
    bad = resid > _FORCING_RTOL * np.maximum(fmax, np.finfo(float).tiny)
    if np.any(bad):
        raise ValueError(f"unbalance_response: the plant's forcing is not one sinusoid at the synchronous "
                         f"frequency (at {w[bad][0]:g} rad/s)")
    freqs = np.asarray(jax.vmap(lambda om: _at_speed(loop, om).plant.synchronous_frequency)(jnp.asarray(w)))
    return UnbalanceResponse(w, np.broadcast_to(freqs, w.shape).copy(), tuple(loop.plant.displacement_labels),
                             D, mr < 0.0, mr)


@dataclass(frozen=True)
class CriticalSpeed:
    """One resonance peak of one displacement signal, API 684 style (:func:`critical_speeds`).

    ``signal`` the displacement signal's label; ``speed`` N_c, rad/s, and ``amplitude`` the peak, m
    (a parabola through the grid's largest point and its neighbours); ``n1``, ``n2`` the half-power
    speeds, rad/s (linear interpolation; None where the curve leaves the grid or the stable speeds
    first); ``amplification_factor`` ``N_c / (N_2 - N_1)`` (None without both); with an operating
    range: ``margin_required`` and ``margin_actual`` in % and ``meets`` (None without a range or
    without AF; a peak inside the range has a negative actual margin).
    """

    signal: str
    speed: float
    amplitude: float
    n1: float | None
    n2: float | None
    amplification_factor: float | None
    margin_required: float | None = None
    margin_actual: float | None = None
    meets: bool | None = None

    def as_dict(self) -> dict:
        """The fields as a plain dict (JSON)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def required_separation_margin(af: float, below: bool) -> float:
    """API 617/684 required separation margin, %, for amplification factor ``af``: 0 for
    ``af < 2.5`` (critically damped); else ``min(16, 17 (1 - 1/(af - 1.5)))`` for a critical speed
    below the operating range (``below`` True), ``min(26, 10 + 17 (1 - 1/(af - 1.5)))`` above it."""
    if af < 2.5:
        return 0.0
    s = 17.0 * (1.0 - 1.0 / (af - 1.5))
    return min(16.0, s) if below else min(26.0, 10.0 + s)


def _half_power(w, a, i, level, stable, step):
    """Speed where ``a`` falls to ``level`` walking from ``i`` by ``step`` (+-1), or None."""
    j = i
    while 0 <= j + step < len(w) and stable[j + step]:
        k = j + step
        if a[k] <= level:
            return float(w[j] + (level - a[j]) * (w[k] - w[j]) / (a[k] - a[j]))
        j = k
    return None


def critical_speeds(response: UnbalanceResponse, operating=None) -> list[CriticalSpeed]:
    """The resonance peaks of every displacement signal's amplitude over the stable speeds.

    A peak is a grid point whose amplitude exceeds its left and is at least its right neighbour,
    all three stable. ``operating``: ``(N_min, N_max)`` rad/s (or None) for the separation margins
    (module docstring; ``meets`` is True where no margin is required). Returns the peaks signal by signal, ascending in speed.
    """
    if operating is not None:
        lo, hi = (float(v) for v in operating)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
            raise ValueError(f"operating range must be 0 < LO <= HI rad/s, got {lo:g}:{hi:g}")
    w = np.asarray(response.omegas)
    st = np.asarray(response.stable)
    out = []
    for s, label in enumerate(response.labels):
        a = np.asarray(response.amplitude[:, s])
        for i in range(1, len(w) - 1):
            if not (st[i - 1] and st[i] and st[i + 1]) or not (a[i] > a[i - 1] and a[i] >= a[i + 1]):
                continue
            x0, x1, x2 = w[i - 1:i + 2]
            y0, y1, y2 = a[i - 1:i + 2]
            # the parabola through the three points: vertex speed and value
            d1, d2 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
            c2 = (d2 - d1) / (x2 - x0)
            nc, peak = (x1, y1) if c2 >= 0 else (0.5 * (x0 + x1) - d1 / (2 * c2), None)
            if peak is None:
                peak = y0 + d1 * (nc - x0) + c2 * (nc - x0) * (nc - x1)
            level = peak / np.sqrt(2.0)
            n1 = _half_power(w, a, i, level, st, -1)
            n2 = _half_power(w, a, i, level, st, +1)
            af = float(nc / (n2 - n1)) if n1 is not None and n2 is not None else None
            req = act = meets = None
            if operating is not None and af is not None:
                # below the range, or inside it and nearer its lower end: the lower end's margin
                below = nc < lo or (nc <= hi and (nc - lo) / max(lo, np.finfo(float).tiny) <= (hi - nc) / hi)
                req = required_separation_margin(af, below)
                act = float(100.0 * (lo - nc) / lo if below else 100.0 * (nc - hi) / hi)
                meets = bool(act >= req) if req > 0 else True  # AF < 2.5: no margin required
            out.append(CriticalSpeed(label, float(nc), float(peak), n1, n2, af, req, act, meets))
    return out
